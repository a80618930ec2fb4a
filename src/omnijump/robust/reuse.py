"""What one plan computed that the next plan, on a map that changed elsewhere, can reuse.

A robot that replans from a map it keeps extending asks again for most of what it asked
before: the clearance maps of surfaces it has not seen change, J_T at crossings whose
surroundings are as they were, the jump selected there. `PlanCache` keeps those results
keyed by a digest of **everything they depend on** (the cells they were computed from, as
masks, where they lie, and every parameter), never by surface ids or edge indices, which a
new segmentation renumbers. A result is reused only where its inputs are the same to the
bit, so a plan made with a cache is the plan made without one; a region that changed
changes the digests of what depends on it, and those are computed afresh.

Kinds of entries (the planner's and the selector's):

- ``surface_clearance``: a surface's clearance window (`plan.coarse.TerrainIndex`);
- ``walk_map``: the clearance of the cells a walk may use (`plan.plan.walk_map`);
- ``terrain_set``: J_T at a crossing (`robust.select.JumpSelector.terrain_set`);
- ``selection``: the jump a method picked at a crossing (`JumpSelector.select`).

Each kind keeps at most ``max_entries`` results, the least recently used dropped first.
"""

from __future__ import annotations

import hashlib
from collections import Counter, OrderedDict
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from omnijump.errors import check_count

T = TypeVar("T")

DEFAULT_MAX_ENTRIES = 512


def digest(*parts: Any) -> bytes:
    """A digest of arrays (dtype, shape and bytes), numbers, strings and tuples of them."""
    h = hashlib.blake2b(digest_size=20)
    _feed(h, parts)
    return h.digest()


def _feed(h: Any, part: Any) -> None:
    if isinstance(part, np.ndarray):
        a = np.ascontiguousarray(part)
        h.update(f"a{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    elif isinstance(part, tuple | list):
        h.update(f"t{len(part)}(".encode())
        for p in part:
            _feed(h, p)
        h.update(b")")
    elif isinstance(part, bytes):
        h.update(b"b" + part)
    elif isinstance(part, bool | int | float | str | np.number) or part is None:
        # repr: floats to the bit, and 1 apart from 1.0 apart from True.
        h.update(f"{type(part).__name__}:{part!r};".encode())
    else:
        raise TypeError(f"cannot digest a {type(part).__name__}")


class PlanCache:
    """Results keyed by digests of their inputs (see the module docstring), with counts of
    hits and misses per kind. Pass one to `plan_scene` / `make_plan` for every plan of a
    run: each reuses what the earlier ones computed from the same cells."""

    def __init__(self, max_entries: int = DEFAULT_MAX_ENTRIES) -> None:
        self.max_entries = check_count("max_entries", max_entries, 1, 10_000_000)
        self._store: dict[str, OrderedDict[bytes, Any]] = {}
        self.hits: Counter[str] = Counter()
        self.misses: Counter[str] = Counter()

    def get(self, kind: str, key: bytes) -> Any | None:
        """The result stored under ``key`` (counted as a hit), or None (not counted)."""
        store = self._store.get(kind)
        if store is None or key not in store:
            return None
        store.move_to_end(key)
        self.hits[kind] += 1
        return store[key]

    def put(self, kind: str, key: bytes, value: Any) -> None:
        """Store a result just computed (counted as a miss)."""
        store = self._store.setdefault(kind, OrderedDict())
        store[key] = value
        store.move_to_end(key)
        self.misses[kind] += 1
        while len(store) > self.max_entries:
            store.popitem(last=False)

    def get_or_make(self, kind: str, key: bytes, make: Callable[[], T]) -> T:
        """The stored result, or ``make()`` stored and returned."""
        found = self.get(kind, key)
        if found is not None:
            return found  # type: ignore[no-any-return]
        value = make()
        self.put(kind, key, value)
        return value

    def size(self, kind: str | None = None) -> int:
        """How many results are kept (of one kind, or of all)."""
        if kind is not None:
            return len(self._store.get(kind, ()))
        return sum(len(s) for s in self._store.values())

    def stats(self) -> dict[str, dict[str, int]]:
        """Per kind: hits, misses and results kept."""
        kinds = sorted(set(self.hits) | set(self.misses) | set(self._store))
        return {
            k: {"hits": self.hits[k], "misses": self.misses[k], "kept": self.size(k)} for k in kinds
        }
