"""``omnijump bench sim``: how many optimal jumps the simulated robot lands, and at what cost.

The reference jumps plus N jumps drawn uniformly from the core region are optimised (cold
starts, one problem) and every optimal one is executed in MuJoCo from its nominal start and,
with ``noise``, from one perturbed start per jump (seed i for jump i). The figures are over
the core draws, the costs over the jumps up; the references are reported one by one.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from typing import Any

import numpy as np

from omnijump.bench.common import benchmark_jumps, is_jump_down, machine_info
from omnijump.errors import check_seed
from omnijump.jump import JumpProblem
from omnijump.progress import Progress
from omnijump.sim import Perturbation, simulate_jump


def _reason_kind(reason: str | None) -> str:
    """The failure reason without its numbers, for counting."""
    if reason is None:
        return "success"
    return reason.split(" (")[0].split(" at ")[0]


def _stat(rows: list[dict[str, Any]], key: str, percentile: float) -> float | None:
    """A percentile of ``key`` over ``rows`` (None when there are none)."""
    values = [r[key] for r in rows]
    return float(np.percentile(values, percentile)) if values else None


def _down_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The reference jumps down: how many are optimal, land, and land with the noise (one
    draw each, as every jump of the run)."""
    simulated = [r for r in rows if "success" in r]
    out: dict[str, Any] = {
        "jumps": len(rows),
        "optimal": len(simulated),
        "land": sum(bool(r["success"]) for r in simulated),
    }
    if any("noisy_success" in r for r in simulated):
        out["land_noise"] = sum(bool(r.get("noisy_success")) for r in simulated)
    return out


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
                liftoff_velocity_error_frac=result.liftoff_velocity_error_frac,
                rest_position_error_m=result.rest_position_error_m,
                rest_yaw_error_rad=result.rest_yaw_error_rad,
            )
            if noise is not None:
                noisy = replace(noise, seed=noise.seed + done - 1)
                perturbed = simulate_jump(problem.robot, traj, perturbation=noisy)
                row.update(
                    noisy_success=perturbed.success,
                    noisy_reason=perturbed.failure_reason,
                    noisy_liftoff_velocity_error_frac=perturbed.liftoff_velocity_error_frac,
                    noisy_rest_position_error_m=perturbed.rest_position_error_m,
                    noisy_rest_yaw_error_rad=perturbed.rest_yaw_error_rad,
                )
        rows.append(row)
        bar.step(done)
    bar.close()
    simulated = [r for r in rows if "success" in r and not is_jump_down(r["params"]["h_obs_m"])]
    core = [r for r in simulated if r["name"].startswith("core_")]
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
                "rest_position_error_m": r.get("rest_position_error_m"),
                "rest_yaw_error_rad": r.get("rest_yaw_error_rad"),
                "liftoff_velocity_error_frac": r.get("liftoff_velocity_error_frac"),
            }
            for r in rows
            if not r["name"].startswith("core_")
        },
        "core_optimal": len(core),
        "core_success_fraction": float(np.mean([r["success"] for r in core])) if core else None,
        "core_failure_kinds": dict(Counter(_reason_kind(r["reason"]) for r in core)),
        "rest_position_error_median_m": _stat(core, "rest_position_error_m", 50),
        "rest_position_error_p95_m": _stat(core, "rest_position_error_m", 95),
        "rest_yaw_error_median_rad": _stat(core, "rest_yaw_error_rad", 50),
        "rest_yaw_error_p95_rad": _stat(core, "rest_yaw_error_rad", 95),
        "liftoff_velocity_error_median_frac": _stat(core, "liftoff_velocity_error_frac", 50),
        "liftoff_vel_error_median_mps": float(
            np.median([r["liftoff_vel_error_mps"] for r in simulated])
        )
        if simulated
        else None,
        "sim_time_median_s": float(np.median(sim_times)) if simulated else None,
        "solve_time_median_s": float(np.median(solve_times)) if simulated else None,
        "rows": rows,
        "down": _down_summary([r for r in rows if is_jump_down(r["params"]["h_obs_m"])]),
    }
    if noise is not None:
        out["noise"] = {k: v for k, v in noise.__dict__.items() if k != "seed"}
        out["core_noisy_success_fraction"] = (
            float(np.mean([r["noisy_success"] for r in core])) if core else None
        )
        out["core_success_fraction_noise"] = out["core_noisy_success_fraction"]
        out["core_noisy_failure_kinds"] = dict(
            Counter(_reason_kind(r["noisy_reason"]) for r in core)
        )
        out["rest_position_error_median_m_noise"] = _stat(core, "noisy_rest_position_error_m", 50)
        out["rest_position_error_p95_m_noise"] = _stat(core, "noisy_rest_position_error_m", 95)
        out["rest_yaw_error_median_rad_noise"] = _stat(core, "noisy_rest_yaw_error_rad", 50)
        out["rest_yaw_error_p95_rad_noise"] = _stat(core, "noisy_rest_yaw_error_rad", 95)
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
    if r["rest_position_error_median_m"] is not None:
        lines.append(
            f"  rest pose      position error median {r['rest_position_error_median_m']:.3f} m, "
            f"p95 {r['rest_position_error_p95_m']:.3f} m; yaw error median "
            f"{r['rest_yaw_error_median_rad']:.3f} rad, p95 {r['rest_yaw_error_p95_rad']:.3f} rad; "
            f"lift-off velocity error median {pct(r['liftoff_velocity_error_median_frac'])}"
        )
    if "noise" in r:
        lines.append(
            f"  with noise     {pct(r['core_success_fraction_noise'])} land "
            f"({', '.join(f'{k} {v:g}' for k, v in r['noise'].items())}); outcomes "
            f"{r['core_noisy_failure_kinds']}"
        )
        if r["rest_position_error_median_m_noise"] is not None:
            lines.append(
                f"                 rest position error median "
                f"{r['rest_position_error_median_m_noise']:.3f} m, p95 "
                f"{r['rest_position_error_p95_m_noise']:.3f} m; yaw error median "
                f"{r['rest_yaw_error_median_rad_noise']:.3f} rad, p95 "
                f"{r['rest_yaw_error_p95_rad_noise']:.3f} rad"
            )
    if r["sim_time_median_s"] is not None:
        lines.append(
            f"  cost           simulation median {r['sim_time_median_s']:.3f} s per jump, "
            f"optimisation median {r['solve_time_median_s']:.3f} s (same run); lift-off "
            f"velocity error median {r['liftoff_vel_error_median_mps']:.2f} m/s"
        )
    down = r.get("down")
    if down and down["jumps"]:
        noisy = f", {down['land_noise']} with the noise" if "land_noise" in down else ""
        lines.append(
            f"  jumps down     {down['optimal']} of {down['jumps']} reference jumps optimal, "
            f"{down['land']} land{noisy} (not in the figures above)"
        )
    for name, ref in r["reference"].items():
        verdict = "lands" if ref["success"] else f"fails: {ref['reason']}"
        if ref.get("rest_position_error_m") is not None:
            verdict += (
                f"; rest error {ref['rest_position_error_m']:.3f} m, "
                f"{ref['rest_yaw_error_rad']:.3f} rad; lift-off velocity error "
                f"{pct(ref['liftoff_velocity_error_frac'])}"
            )
        lines.append(f"  {name:<15} {ref['status']}, {verdict}")
    lines.append("  per jump: name, rest position / yaw error, lift-off velocity error, outcome")
    for row in (row for row in r["rows"] if row["name"].startswith("core_")):
        if "success" not in row:
            lines.append(f"    {row['name']:<9} {row['status']}")
            continue
        outcome = "lands" if row["success"] else _reason_kind(row["reason"])
        if "noisy_success" in row:
            outcome += ", noisy: " + (
                "lands" if row["noisy_success"] else _reason_kind(row["noisy_reason"])
            )
        lines.append(
            f"    {row['name']:<9} {row['rest_position_error_m']:.3f} m "
            f"{row['rest_yaw_error_rad']:.3f} rad {pct(row['liftoff_velocity_error_frac'])}"
            f"  {outcome}"
        )
    m = r["machine"]
    lines.append(
        f"  machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['date_utc']}"
    )
    return "\n".join(lines)
