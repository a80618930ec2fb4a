"""``omnijump bench labels``: today's optimiser's labels against the shipped dataset's, and the
iteration cap.

``rows`` rows of the shipped seed-0 dataset (drawn with ``seed``, without replacement) are
computed again as the dataset computes them (optimised cold, simulated when optimal, judged),
but with the iteration cap raised to ``max_iter``. Interior-point iterates do not depend on
the cap, so one such run tells the label any cap up to ``max_iter`` would give: a solve that
converged at iteration i is optimal under every cap >= i and "max_iterations" under any
smaller one. From this the command reports, per candidate cap, how many labels agree with
the shipped ones and what the cap saves, and, of the rows that stopped at the shipped cap,
how many would have been optimal (and landed) had they run on.
"""

from __future__ import annotations

import math
import os
import time
from collections import Counter
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from omnijump.bench.common import machine_info
from omnijump.dataset import DATASET_MAX_ITER, compute_sample, sample_params
from omnijump.errors import check_count, check_seed
from omnijump.jobs import worker_pool
from omnijump.jump.params import PARAM_RANGES
from omnijump.learn.modelfile import shipped_path
from omnijump.progress import Progress

CAPS = (40, 60, 80, 100, 120, 150, 200, 300, 500, 1000)

_PROBLEM: Any = None


def _init(max_iter: int) -> None:
    global _PROBLEM
    from dataclasses import replace

    from omnijump.dataset import dataset_config
    from omnijump.jump import JumpProblem

    _PROBLEM = JumpProblem(config=replace(dataset_config(), max_iter=max_iter))


def _compute(seed: int, indices: list[int]) -> list[dict[str, Any]]:
    out = []
    for i in indices:
        row, _ = compute_sample(_PROBLEM, i, sample_params(seed, i, PARAM_RANGES))
        out.append(row)
    return out


def bench_labels(
    rows: int = 500,
    seed: int = 0,
    max_iter: int = 500,
    workers: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    check_seed(seed)
    check_count("rows", rows, 1, 12_000)
    check_count("max_iter", max_iter, DATASET_MAX_ITER, 10_000)
    workers = workers if workers is not None else (os.cpu_count() or 1)
    check_count("workers", workers, 1, 256)
    shipped = pq.read_table(shipped_path("train_rows")).to_pydict()
    n = len(shipped["index"])
    chosen = np.sort(np.random.default_rng(seed).choice(n, size=min(rows, n), replace=False))
    old = {int(shipped["index"][i]): {k: shipped[k][i] for k in shipped} for i in chosen}
    indices = sorted(old)
    chunks = [indices[i : i + 5] for i in range(0, len(indices), 5)]
    bar = Progress(len(indices), "rows", progress)
    new: dict[int, dict[str, Any]] = {}
    t0 = time.perf_counter()
    with worker_pool(workers, _init, (max_iter,)) as pool:
        for got in pool.map(_compute, [0] * len(chunks), chunks):
            for row in got:
                new[int(row["index"])] = row
            bar.step(len(new))
    bar.close()
    wall = time.perf_counter() - t0
    capped = [
        int(old[i]["iterations"]) for i in indices if old[i]["solve_status"] == "max_iterations"
    ]
    return {
        "rows": len(indices),
        "seed": seed,
        "max_iter": max_iter,
        "dataset_cap": DATASET_MAX_ITER,
        # The cap the shipped rows were made with: where the capped ones stopped.
        "shipped_cap": max(capped) if capped else None,
        "workers": workers,
        "wall_time_s": wall,
        **_figures(old, new, max_iter),
        "machine": machine_info(),
    }


def _label_at(row: dict[str, Any], cap: int) -> bool:
    """The label a run with iteration cap ``cap`` would have given this (uncapped) row."""
    return bool(row["label"]) and int(row["iterations"]) <= cap


def _time_at(row: dict[str, Any], cap: int) -> float:
    """The row's optimise + simulate time under ``cap`` (a solve stopped by the cap costs its
    share of the iterations; only optimal solves are simulated)."""
    it = max(int(row["iterations"]), 1)
    solve = float(row["solve_time_s"]) * min(1.0, cap / it)
    sim = float(row["sim_wall_time_s"]) if it <= cap else 0.0
    return solve + sim


def _figures(
    old: dict[int, dict[str, Any]], new: dict[int, dict[str, Any]], top: int
) -> dict[str, Any]:
    keys = sorted(old)
    shipped = np.array([bool(old[i]["label"]) for i in keys])
    caps = [c for c in CAPS if c <= top]
    per_cap = {}
    for cap in caps:
        now = np.array([_label_at(new[i], cap) for i in keys])
        per_cap[str(cap)] = {
            "agreement": float(np.mean(now == shipped)),
            "feasible": int(now.sum()),
            "mean_sample_time_s": float(np.mean([_time_at(new[i], cap) for i in keys])),
        }
    capped = [i for i in keys if old[i]["solve_status"] == "max_iterations"]
    ran_on = [i for i in capped if new[i]["solve_status"] == "optimal"]
    converged_at = [int(new[i]["iterations"]) for i in ran_on]
    optimal_iters = [int(new[i]["iterations"]) for i in keys if new[i]["solve_status"] == "optimal"]
    kinds = Counter(
        _disagreement(old[i], new[i])
        for i in keys
        if bool(old[i]["label"]) != _label_at(new[i], DATASET_MAX_ITER)
    )
    return {
        "agreement": per_cap[str(DATASET_MAX_ITER)]["agreement"]
        if str(DATASET_MAX_ITER) in per_cap
        else math.nan,
        "disagreements": dict(kinds),
        "shipped_feasible": int(shipped.sum()),
        "caps": per_cap,
        "shipped_capped": len(capped),
        "capped_now_optimal": len(ran_on),
        "capped_now_feasible": int(sum(bool(new[i]["label"]) for i in ran_on)),
        "capped_converged_at": sorted(converged_at),
        "status_now": dict(Counter(new[i]["solve_status"] for i in keys)),
        "status_shipped": dict(Counter(old[i]["solve_status"] for i in keys)),
        "optimal_iterations_percentiles": {
            str(q): float(np.percentile(optimal_iters, q)) for q in (50, 90, 95, 99, 100)
        }
        if optimal_iters
        else {},
    }


def _disagreement(old: dict[str, Any], new: dict[str, Any]) -> str:
    was = (
        "feasible" if old["label"] else f"infeasible ({old['failure_kind']}: {old['solve_status']})"
    )
    now_label = _label_at(new, DATASET_MAX_ITER)
    if now_label:
        now = "feasible"
    elif new["solve_status"] == "optimal" and int(new["iterations"]) > DATASET_MAX_ITER:
        now = "infeasible (optimisation: max_iterations)"
    else:
        now = f"infeasible ({new['failure_kind']}: {new['solve_status']})"
    return f"shipped {was}, now {now}"


def format_labels(r: dict[str, Any]) -> str:
    lines = [
        f"labels: {r['rows']} rows of the shipped seed-0 dataset (drawn with seed {r['seed']}) "
        f"computed again with the iteration cap raised to {r['max_iter']} ({r['workers']} "
        f"workers, {r['wall_time_s']:.0f} s)",
        f"  agreement with the shipped labels (made with a cap of {r['shipped_cap']}) at "
        f"today's dataset cap ({r['dataset_cap']}): {100 * r['agreement']:.1f} % "
        f"({r['shipped_feasible']} feasible shipped)",
    ]
    for kind, count in sorted(r["disagreements"].items(), key=lambda kv: -kv[1]):
        lines.append(f"    {count:4d}  {kind}")
    lines.append("  cap   agreement  feasible  mean optimise+simulate per row")
    for cap, c in r["caps"].items():
        lines.append(
            f"  {cap:>4}  {100 * c['agreement']:8.1f} %  {c['feasible']:8d}  "
            f"{c['mean_sample_time_s']:.3f} s"
        )
    lines.append(
        f"  shipped rows stopped at their cap: {r['shipped_capped']}; optimal now within "
        f"{r['max_iter']}: {r['capped_now_optimal']} (of which land: {r['capped_now_feasible']}); "
        f"converged at iterations {r['capped_converged_at']}"
    )
    pct = r["optimal_iterations_percentiles"]
    if pct:
        lines.append(
            "  iterations of the optimal solves: "
            + ", ".join(f"p{q} {v:.0f}" for q, v in pct.items())
        )
    lines.append(f"  status now {r['status_now']}; shipped {r['status_shipped']}")
    m = r["machine"]
    lines.append(
        f"  machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['date_utc']}"
    )
    return "\n".join(lines)
