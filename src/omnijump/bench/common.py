"""Shared benchmark helpers: the machine's description and robust timing."""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

import numpy as np

from omnijump.errors import check_count, check_seed
from omnijump.jump import CORE_REGION, REFERENCE_JUMPS, sample_uniform


def machine_info() -> dict[str, Any]:
    """What a benchmark figure needs beside it to be comparable."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "date_utc": datetime.now(UTC).strftime("%Y-%m-%d %H:%M"),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def median_time_s(fn: Callable[[], object], repeats: int, warmup: int = 3) -> float:
    """Median wall time of ``fn()`` over ``repeats`` calls, after ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def benchmark_jumps(samples: int, seed: int) -> list[tuple[str, Any]]:
    """The reference jumps up, ``samples`` core-region draws named ``core_<i>``, then the
    reference jumps down.

    The same list for ``bench to`` and ``bench sim``: sample i depends on (seed, i) only, and
    a draw's noise and take-off offsets depend on its place in the list, so the jumps down
    come last, where they leave every earlier jump's draws as they were.
    """
    # 100,000 jumps are a day of solving on this machine, far beyond any benchmark.
    check_count("samples", samples, 0, 100_000)
    core = sample_uniform(np.random.default_rng(check_seed(seed)), samples, CORE_REGION)
    up = [(n, p) for n, p in REFERENCE_JUMPS.items() if not is_jump_down(p.h_obs_m)]
    down = [(n, p) for n, p in REFERENCE_JUMPS.items() if is_jump_down(p.h_obs_m)]
    return [*up, *((f"core_{i}", p) for i, p in enumerate(core)), *down]


def is_jump_down(h_obs_m: float) -> bool:
    """A jump onto a lower surface. The benchmarks' figures are over the jumps up (the core
    region's and the references'), as they always were; the jumps down are reported apart."""
    return h_obs_m < 0


def failure_kind(reason: str) -> str:
    """A failed run's or jump's kind, for counting: the known words its reason (the
    executor's, a plan's) contains, else the reason's first 40 characters."""
    for kind in (
        "no plan",
        "re-optimisation",
        "trunk touched",
        "not upright",
        "CoM not over",
        "CoM at",
        "not on the landing surface",
        "rest off the plan",
        "fell",
        "did not reach",
        "from the goal",
    ):
        if kind in reason:
            return kind
    return reason[:40]
