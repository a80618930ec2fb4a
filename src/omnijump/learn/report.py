"""Classifier quality figures beside its accuracy: query cost and mirror symmetry."""

from __future__ import annotations

import time

import numpy as np

from omnijump.errors import check_seed
from omnijump.learn.jfc import JFC, mirror_params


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
