"""Classifier quality figures beside its accuracy: the fresh rows it is measured on, query
cost and mirror symmetry."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from omnijump.errors import InvalidInputError, check_seed
from omnijump.learn.jfc import JFC, load_labelled, mirror_params
from omnijump.learn.modelfile import shipped_path

# The fresh rows shipped for testing: seeds 1, 2 and 3, 1,000 uniform samples each.
SHIPPED_TEST_ROWS = ("test_rows", "test_rows_seed2", "test_rows_seed3")

TestData = str | Path | Sequence[str | Path] | None
LabelledSet = tuple[np.ndarray, np.ndarray, dict[str, Any]]


def load_test_sets(test_data: TestData, train_seed: Any) -> list[LabelledSet]:
    """The labelled rows of each test dataset (default: the shipped fresh rows of seeds 1,
    2 and 3); refused: the training rows' seed (not fresh) or one seed twice (the same rows
    counted twice)."""
    if test_data is None:
        paths: list[str | Path] = [shipped_path(n) for n in SHIPPED_TEST_ROWS]
    elif isinstance(test_data, str | Path):
        paths = [test_data]
    else:
        paths = list(test_data)
    if not paths:
        raise InvalidInputError("test_data", "[]", "one dataset or more")
    sets = [load_labelled(p) for p in paths]
    seeds = [i.get("seed") for _, _, i in sets]
    for p, seed in zip(paths, seeds, strict=True):
        if seed is not None and seed == train_seed:
            raise InvalidInputError(
                "test_data", str(p), f"a dataset of another seed than the training rows' ({seed})"
            )
    known = [s for s in seeds if s is not None]
    if len(set(known)) < len(known):
        raise InvalidInputError("test_data", seeds, "datasets of different seeds")
    return sets


def train_seed_of(model: JFC) -> Any:
    """The seed of the dataset the model was trained on (None where its file does not say)."""
    return (model.metadata.get("dataset") or {}).get("seed")


def query_time_us(model: JFC, batch: int = 10_000, repeats: int = 5, seed: int = 0) -> float:
    """Median time of one batched query, per point, in microseconds."""
    lo = np.array([r[0] for r in model.param_ranges.values()])
    hi = np.array([r[1] for r in model.param_ranges.values()])
    x = np.random.default_rng(check_seed(seed)).uniform(lo, hi, size=(batch, len(lo)))
    model.decision(x[:100])  # warm-up (allocations, BLAS threads)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.feasible(x)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) / batch * 1e6


def mirror_gap(model: JFC, params: np.ndarray) -> float:
    """Largest |decision(x) - decision(mirror(x))|: 0 for a classifier that respects symmetry."""
    return float(np.max(np.abs(model.decision(params) - model.decision(mirror_params(params)))))
