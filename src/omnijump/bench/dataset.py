"""``omnijump bench dataset``: dataset generation throughput, local processes and Dask.

The same N samples (seed 0) are generated twice into fresh temporary directories: once with
local worker processes (all cores) and once through a ``dask.distributed.LocalCluster`` with
one single-threaded worker process per core. ``samples_per_s`` is N over the wall time of
``generate`` and so includes starting the workers and building one JumpProblem in each (a few
seconds); ``steady_samples_per_s`` is workers over the mean optimise + simulate time per
sample, what a long run such as 12,000 samples approaches.
"""

from __future__ import annotations

import os
import tempfile
import time
from typing import Any

from omnijump.bench.common import machine_info
from omnijump.dataset import generate
from omnijump.errors import InvalidInputError


def _figures(result: Any) -> dict[str, Any]:
    per_sample_s = result.compute_time_s / max(result.computed, 1)
    return {
        "samples_per_s": result.samples_per_s,
        "wall_time_s": result.wall_time_s,
        "workers": result.workers,
        "mean_sample_time_s": per_sample_s,
        "steady_samples_per_s": result.workers / per_sample_s if per_sample_s > 0 else None,
        "feasible": result.feasible,
        "optimal": result.optimal,
    }


def bench_dataset(samples: int = 100, seed: int = 0, progress: bool = True) -> dict[str, Any]:
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InvalidInputError("samples", samples, "an integer >= 1")
    from distributed import LocalCluster

    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory(prefix="omnijump-bench-dataset-") as tmp:
        local = generate(f"{tmp}/local", samples, seed, workers=cores, progress=progress)
        t0 = time.perf_counter()
        with LocalCluster(
            n_workers=cores, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster:
            cluster_start_s = time.perf_counter() - t0
            dask = generate(
                f"{tmp}/dask", samples, seed, scheduler=cluster.scheduler_address, progress=progress
            )
    return {
        "samples": samples,
        "seed": seed,
        "local": _figures(local),
        "dask": {**_figures(dask), "cluster_start_s": cluster_start_s},
        "samples_per_s": local.samples_per_s,
        "dask_samples_per_s": dask.samples_per_s,
        "machine": machine_info(),
    }


def format_dataset(r: dict[str, Any]) -> str:
    lines = [f"dataset generation, {r['samples']} samples (seed {r['seed']})"]
    for name in ("local", "dask"):
        f = r[name]
        extra = f", cluster start {f['cluster_start_s']:.1f} s" if "cluster_start_s" in f else ""
        lines.append(
            f"  {name:<6} {f['workers']} workers: {f['samples_per_s']:.2f} samples/s "
            f"({f['wall_time_s']:.1f} s wall{extra}); mean {f['mean_sample_time_s']:.2f} s a "
            f"sample, steady {f['steady_samples_per_s']:.2f} samples/s; "
            f"feasible {f['feasible']}, optimal {f['optimal']}"
        )
    steady = r["local"]["steady_samples_per_s"]
    if steady:
        lines.append(f"  12,000 samples at the local steady rate: {12000 / steady / 60:.0f} min")
    m = r["machine"]
    lines.append(f"  machine: {m['cpu']}, {m['cores']} cores, {m['date_utc']} UTC")
    return "\n".join(lines)
