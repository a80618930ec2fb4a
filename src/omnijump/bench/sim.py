"""``omnijump bench sim``: how many optimal jumps the simulated robot lands, and at what cost.

The five reference jumps plus N jumps drawn uniformly from the core region are optimised
(cold starts, one problem) and every optimal one is executed in MuJoCo from its nominal start
and, with ``noise``, from one perturbed start per jump (seed i for jump i).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from typing import Any

import numpy as np

from omnijump.bench.common import benchmark_jumps, machine_info
from omnijump.errors import check_seed
from omnijump.jump import REFERENCE_JUMPS, JumpProblem
from omnijump.progress import Progress
from omnijump.sim import Perturbation, simulate_jump


def _reason_kind(reason: str | None) -> str:
    """The failure reason without its numbers, for counting."""
    if reason is None:
        return "success"
    return reason.split(" (")[0].split(" at ")[0]


def bench_sim(
    samples: int = 50, seed: int = 0, noise: Perturbation | None = None, progress: bool = True
) -> dict[str, Any]:
    check_seed(seed)  # before the problem is built
    problem = JumpProblem()
    jumps = benchmark_jumps(samples, seed)
    bar = Progress(len(jumps), "jumps", progress)
    rows: list[dict[str, Any]] = []
    for done, (name, params) in enumerate(jumps, start=1):
        traj = problem.solve(params)
        row: dict[str, Any] = {
            "name": name,
            "params": params.to_dict(),
            "status": traj.status,
            "solve_time_s": traj.info.solve_time_s,
        }
        if traj.optimal:
            result = simulate_jump(problem.robot, traj)
            row.update(
                success=result.success,
                reason=result.failure_reason,
                sim_time_s=result.wall_time_s,
                landing_error=result.landing_pose_error,
                liftoff_vel_error_mps=float(
                    np.linalg.norm(result.liftoff_com_vel_mps - result.planned_liftoff_com_vel_mps)
                ),
            )
            if noise is not None:
                noisy = replace(noise, seed=noise.seed + done - 1)
                perturbed = simulate_jump(problem.robot, traj, perturbation=noisy)
                row.update(noisy_success=perturbed.success, noisy_reason=perturbed.failure_reason)
        rows.append(row)
        bar.step(done)
    bar.close()
    n_ref = len(REFERENCE_JUMPS)
    simulated = [r for r in rows if "success" in r]
    core = [r for r in simulated[:] if r["name"].startswith("core_")]
    sim_times = np.array([r["sim_time_s"] for r in simulated])
    solve_times = np.array([r["solve_time_s"] for r in simulated])
    out: dict[str, Any] = {
        "machine": machine_info(),
        "samples": samples,
        "seed": seed,
        "reference": {
            r["name"]: {
                "status": r["status"],
                "success": r.get("success"),
                "reason": r.get("reason"),
            }
            for r in rows[:n_ref]
        },
        "core_optimal": len(core),
        "core_success_fraction": float(np.mean([r["success"] for r in core])) if core else None,
        "core_failure_kinds": dict(Counter(_reason_kind(r["reason"]) for r in core)),
        "liftoff_vel_error_median_mps": float(
            np.median([r["liftoff_vel_error_mps"] for r in simulated])
        )
        if simulated
        else None,
        "sim_time_median_s": float(np.median(sim_times)) if simulated else None,
        "solve_time_median_s": float(np.median(solve_times)) if simulated else None,
        "rows": rows,
    }
    if noise is not None:
        out["noise"] = {k: v for k, v in noise.__dict__.items() if k != "seed"}
        out["core_noisy_success_fraction"] = (
            float(np.mean([r["noisy_success"] for r in core])) if core else None
        )
    return out


def format_sim(r: dict[str, Any]) -> str:
    def pct(x: float | None) -> str:
        return "n/a" if x is None else f"{100 * x:.1f} %"

    lines = [
        f"jump simulation: {len(r['reference'])} reference jumps + {r['samples']} core-region "
        f"samples (seed {r['seed']}), every optimal jump executed in MuJoCo",
        f"  core region    {r['core_optimal']} optimal, {pct(r['core_success_fraction'])} land "
        f"successfully; outcomes {r['core_failure_kinds']}",
    ]
    if "noise" in r:
        lines.append(
            f"  with noise     {pct(r['core_noisy_success_fraction'])} land "
            f"({', '.join(f'{k} {v:g}' for k, v in r['noise'].items())})"
        )
    if r["sim_time_median_s"] is not None:
        lines.append(
            f"  cost           simulation median {r['sim_time_median_s']:.3f} s per jump, "
            f"optimisation median {r['solve_time_median_s']:.3f} s (same run); lift-off "
            f"velocity error median {r['liftoff_vel_error_median_mps']:.2f} m/s"
        )
    for name, ref in r["reference"].items():
        verdict = "lands" if ref["success"] else f"fails: {ref['reason']}"
        lines.append(f"  {name:<11} {ref['status']}, {verdict}")
    m = r["machine"]
    lines.append(
        f"  machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['date_utc']}"
    )
    return "\n".join(lines)
