"""Rows chosen where the classifier is least certain: active sampling near its boundary.

Beyond the paper (issue 24): after the uniform dataset, more rows are spent where the
classifier trained on it decides with least margin, so that the boundary, which is all
that the robust selection reads (docs/ROBUST.md), is learned from more samples than a
uniform draw puts there. Row ``j`` of a round draws ``candidates`` uniform parameter sets
from its own stream, ``SeedSequence([seed, BOUNDARY_STREAM, round, j])``, and keeps the one
whose decision value lies nearest the model's operating threshold. So the rows depend only
on (the dataset's seed, the round, j, the model file), a resumed run chooses exactly the
same rows, and the rows of one round are spread over the boundary rather than piled at its
single least certain point.

The rows are added as a batch of the dataset (`omnijump.dataset.extend`); the manifest
records the model file's hash, the round and the candidates, so which rows are uniform and
which were chosen, and by what, is read from the dataset itself.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from omnijump.dataset import MAX_SAMPLES, batches, read_manifest
from omnijump.errors import InvalidInputError, check_count
from omnijump.jump.params import PARAM_NAMES
from omnijump.learn.jfc import JFC

# A stream of SeedSequence entropy apart from the uniform rows' [seed, index]: its first
# words are never an index pair of those (three words, not two, after the seed).
BOUNDARY_STREAM = 0xB0B
DEFAULT_CANDIDATES = 64
MAX_CANDIDATES = 4096  # per row; more only sharpens the choice past the model's own error
_BLOCK = 1024  # rows whose candidates are judged at once


@dataclass(frozen=True)
class BoundaryBatch:
    """The parameter rows a round chooses and what the manifest says of them."""

    params: np.ndarray  # (n, 5), PARAM_NAMES order
    about: dict[str, Any]
    decision: np.ndarray  # (n,) the model's decision value at each chosen row

    def __post_init__(self) -> None:
        if self.params.shape != (len(self.decision), len(PARAM_NAMES)):
            raise ValueError(f"params {self.params.shape} for {len(self.decision)} decisions")


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def choose_boundary(
    out: str | Path,
    model_path: str | Path,
    samples: int,
    candidates: int = DEFAULT_CANDIDATES,
) -> BoundaryBatch:
    """The next boundary round of dataset ``out`` (or the unfinished one of this model)."""
    check_count("samples", samples, 1, MAX_SAMPLES)
    check_count("candidates", candidates, 1, MAX_CANDIDATES)
    manifest = read_manifest(Path(out)) if Path(out).is_dir() else None
    if manifest is None:
        raise InvalidInputError("DIR", str(out), "a dataset directory (with manifest.json)")
    model = JFC.load(model_path)
    sha = file_sha256(model_path)
    rounds = [b for b in batches(manifest) if b.get("kind") == "boundary"]
    same = [
        b
        for b in rounds
        if b.get("model_sha256") == sha
        and b.get("candidates_per_row") == candidates
        and b.get("samples") == samples
    ]
    round_ = int(same[0]["round"]) if same else len(rounds)
    ranges = {n: tuple(manifest["param_ranges"][n]) for n in PARAM_NAMES}
    params, decision = boundary_params(
        model, int(manifest["seed"]), round_, samples, candidates, ranges
    )
    about = {
        "kind": "boundary",
        "round": round_,
        "seed": int(manifest["seed"]),
        "candidates_per_row": candidates,
        "model_sha256": sha,
        "model_data_sha256": model.metadata.get("data_sha256"),
        "model_threshold": model.threshold,
        "chosen_by": "of candidates_per_row uniform draws from SeedSequence([seed, "
        f"{BOUNDARY_STREAM}, round, j]), the nearest the model's threshold in decision value",
    }
    return BoundaryBatch(params=params, about=about, decision=decision)


def boundary_params(
    model: JFC,
    seed: int,
    round_: int,
    samples: int,
    candidates: int,
    ranges: dict[str, tuple[float, ...]],
) -> tuple[np.ndarray, np.ndarray]:
    """Rows (samples, 5) and their decision values: module doc."""
    lo = np.array([ranges[n][0] for n in PARAM_NAMES], dtype=float)
    hi = np.array([ranges[n][1] for n in PARAM_NAMES], dtype=float)
    rows = np.empty((samples, len(PARAM_NAMES)))
    chosen = np.empty(samples)
    # In blocks of rows, so that memory stays bounded however many rows are asked for.
    for start in range(0, samples, _BLOCK):
        js = range(start, min(start + _BLOCK, samples))
        pool = np.stack(
            [
                np.random.default_rng(
                    np.random.SeedSequence([seed, BOUNDARY_STREAM, round_, j])
                ).uniform(lo, hi, size=(candidates, len(PARAM_NAMES)))
                for j in js
            ]
        )
        # float64: the choice must not depend on the rounding of the fast float32 kernel.
        dec = model.decision(pool.reshape(-1, len(PARAM_NAMES))).reshape(len(js), candidates)
        pick = np.argmin(np.abs(dec - model.threshold), axis=1)
        at = np.arange(len(js))
        rows[start : start + len(js)] = pool[at, pick]
        chosen[start : start + len(js)] = dec[at, pick]
    return rows, chosen
