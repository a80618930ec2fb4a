"""The stage functions compiled to machine code once, cached on disk, loaded on later uses.

CasADi evaluates its functions in a virtual machine; generated as C and compiled they run
several times faster (``omnijump bench to`` records by how much). The library is keyed by a
hash of the functions themselves (CasADi's exact serialisation: any change to the robot,
the configuration or the physics gives a new key), the compiler command and CasADi's
version, and lives in ``$OMNIJUMP_CACHE_DIR`` (default ``~/.cache/omnijump``). The first use
builds it (a line on stderr says so, it takes tens of seconds); where no C compiler exists,
or the build fails, a warning says so and the virtual machine is used.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca

from omnijump.files import atomic_write
from omnijump.jump.config import JumpConfig

CFLAGS = ("-O1", "-fPIC")
_CACHE_ENV = "OMNIJUMP_CACHE_DIR"


class CompilerWarning(UserWarning):
    """The stage functions run in CasADi's virtual machine: no compiler, or its build failed."""


@dataclass
class StageEvaluation:
    """How the stage functions are evaluated: compiled (with the library) or interpreted."""

    mode: str  # "compiled" or "interpreted"
    library: Path | None = None
    build_time_s: float = 0.0  # compiling, on a cache miss; 0 when loaded from the cache
    reason: str = ""  # why interpreted, where compiled was asked for
    _compiled: dict[str, ca.Function] = field(default_factory=dict)

    @property
    def implementation(self) -> Callable[[ca.Function], ca.Function]:
        return lambda f: self._compiled.get(f.name(), f)


def cache_dir() -> Path:
    env = os.environ.get(_CACHE_ENV)
    return Path(env) if env else Path.home() / ".cache" / "omnijump"


def compiler() -> str | None:
    """The C compiler: ``$CC`` or the system's ``cc``/``gcc``/``clang``, if one exists."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def function_key(functions: list[ca.Function], cc: str) -> str:
    h = hashlib.sha256()
    h.update(str(ca.CasadiMeta.version()).encode())
    h.update(" ".join((cc, *CFLAGS)).encode())
    for f in functions:
        h.update(f.serialize().encode())
    return h.hexdigest()[:24]


def stage_evaluation(config: JumpConfig, functions: list[ca.Function]) -> StageEvaluation:
    """Compiled twins of ``functions`` (the config's ``evaluation`` is "compiled"), from the
    disk cache or built now; interpreted with a `CompilerWarning` where that cannot be done."""
    if config.evaluation == "interpreted":
        return StageEvaluation("interpreted")
    cc = compiler()
    if cc is None:
        return _interpreted("no C compiler found (set CC, or install gcc)")
    key = function_key(functions, cc)
    library = cache_dir() / f"jump-{key}.so"
    t0 = time.perf_counter()
    built = 0.0
    try:
        if not library.exists():
            print(
                "omnijump: compiling the jump optimisation's functions for this robot and "
                f"configuration (once; cached in {library.parent}) ...",
                file=sys.stderr,
                flush=True,
            )
            _build(functions, library, cc)
            built = time.perf_counter() - t0
            print(f"omnijump: compiled in {built:.0f} s", file=sys.stderr, flush=True)
        compiled = {f.name(): ca.external(f.name(), str(library)) for f in functions}
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        return _interpreted(f"building or loading {library} failed: {exc}")
    return StageEvaluation("compiled", library, built, "", compiled)


def _interpreted(reason: str) -> StageEvaluation:
    warnings.warn(
        f"jump optimisation: {reason}; its functions run in CasADi's virtual machine "
        "(several times slower)",
        CompilerWarning,
        stacklevel=3,
    )
    return StageEvaluation("interpreted", reason=reason)


def _build(functions: list[ca.Function], library: Path, cc: str) -> None:
    """Generate C for ``functions`` and compile it into ``library`` (atomically).

    One translation unit per group of four (a stage kind's), compiled in parallel: the
    compiler's time grows faster than linearly with a file's size.
    """
    groups = [functions[i : i + 4] for i in range(0, len(functions), 4)]
    with tempfile.TemporaryDirectory(prefix="omnijump-cc-") as tmp:
        objects: list[Path] = []
        for i, group in enumerate(groups):
            gen = ca.CodeGenerator(f"stages{i}.c", {"with_header": False})
            for f in group:
                gen.add(f)
            gen.generate(str(Path(tmp)) + os.sep)
            objects.append(Path(tmp) / f"stages{i}.o")
        workers = max(1, min(len(groups), os.cpu_count() or 1))
        with ThreadPoolExecutor(workers) as pool:
            list(
                pool.map(
                    lambda o: _run([cc, *CFLAGS, "-c", str(o.with_suffix(".c")), "-o", str(o)]),
                    objects,
                )
            )
        atomic_write(
            library,
            lambda out: _run([cc, "-shared", *(str(o) for o in objects), "-o", str(out), "-lm"]),
        )


def _run(command: list[str]) -> None:
    done = subprocess.run(command, capture_output=True, text=True, timeout=1800, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{command[0]} exited {done.returncode}: {done.stderr[-2000:]}")
