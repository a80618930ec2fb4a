"""``omnijump bench to``: solve time and success of the jump optimisation.

N jumps drawn uniformly from the core region plus the five reference jumps, each solved from
a cold start (the heuristic initial guess) on a problem built once.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from omnijump.bench.common import Progress, benchmark_jumps, machine_info
from omnijump.jump import REFERENCE_JUMPS, JumpConfig, JumpProblem


def bench_to(
    samples: int = 50, seed: int = 0, progress: bool = True, config: JumpConfig | None = None
) -> dict[str, Any]:
    config = config if config is not None else JumpConfig()
    problem = JumpProblem(config=config)
    jumps = benchmark_jumps(samples, seed)
    bar = Progress(len(jumps), "jumps", progress)
    rows = []
    for done, (name, params) in enumerate(jumps, start=1):
        traj = problem.solve(params)
        rows.append(
            {
                "name": name,
                "status": traj.status,
                "solve_time_s": traj.info.solve_time_s,
                "iterations": traj.info.iterations,
                "params": params.as_dict(),
            }
        )
        bar.step(done)
    bar.close()
    # A stance with a foot past the edge never reaches the solver: it has no solve time,
    # and no optimiser could start there; count it apart instead of as a 0 s solve.
    solved = [r for r in rows if r["status"] != "invalid_initial_state"]
    times = np.array([r["solve_time_s"] for r in solved])
    iters = np.array([r["iterations"] for r in solved])
    optimal = np.array([r["status"] == "optimal" for r in rows])
    ref = rows[: len(REFERENCE_JUMPS)]
    core_rows = rows[len(REFERENCE_JUMPS) :]
    core = optimal[len(REFERENCE_JUMPS) :]
    core_valid = [
        r["status"] == "optimal" for r in core_rows if r["status"] != "invalid_initial_state"
    ]
    return {
        "machine": machine_info(),
        "samples": samples,
        "seed": seed,
        "config": {
            "n_takeoff": config.n_takeoff,
            "n_flight": config.n_flight,
            "mu_strategy": config.mu_strategy,
            "hessian_approximation": config.hessian_approximation,
            "torque_limit_fraction": config.torque_limit_fraction,
        },
        "build_time_s": problem.build_time_s,
        "solved": len(solved),
        "solve_time_median_s": float(np.median(times)),
        "solve_time_p95_s": float(np.percentile(times, 95)),
        "iterations_median": float(np.median(iters)),
        "iterations_p95": float(np.percentile(iters, 95)),
        "optimal_fraction": float(optimal.mean()),
        "core_optimal_fraction": float(core.mean()) if core.size else float("nan"),
        "core_invalid_stance": len(core_rows) - len(core_valid),
        "core_valid_optimal_fraction": float(np.mean(core_valid)) if core_valid else float("nan"),
        "reference": {
            r["name"]: {k: r[k] for k in ("status", "solve_time_s", "iterations")} for r in ref
        },
        "failures": [r for r in rows if r["status"] != "optimal"],
    }


def format_to(r: dict[str, Any]) -> str:
    lines = [
        f"jump optimisation: {len(r['reference'])} reference jumps + {r['samples']} core-region "
        f"samples (seed {r['seed']}), cold starts, problem built once in {r['build_time_s']:.1f} s",
        "  config         " + ", ".join(f"{k} {v}" for k, v in r["config"].items()),
        f"  solve time     (over {r['solved']} solves) median {r['solve_time_median_s']:.3f} s, "
        f"p95 {r['solve_time_p95_s']:.3f} s",
        f"  iterations     median {r['iterations_median']:.0f}, p95 {r['iterations_p95']:.0f}",
        f"  optimal        {100 * r['optimal_fraction']:.1f} % of all, "
        f"{100 * r['core_optimal_fraction']:.1f} % of the core region; "
        f"{100 * r['core_valid_optimal_fraction']:.1f} % of the core samples whose stance is clear "
        f"of the edge ({r['core_invalid_stance']} have a foot within the stance margin or past it)",
    ]
    for name, ref in r["reference"].items():
        lines.append(
            f"  {name:<11} {ref['status']}, {ref['solve_time_s']:.3f} s, {ref['iterations']} it"
        )
    for f in r["failures"][:10]:
        lines.append(f"  failed: {f['name']} {f['status']} {f['params']}")
    m = r["machine"]
    lines.append(
        f"  machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['date_utc']}"
    )
    return "\n".join(lines)
