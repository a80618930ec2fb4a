"""``omnijump bench to``: solve time and success of the jump optimisation.

N jumps drawn uniformly from the core region plus the five reference jumps, each solved from
a cold start (the heuristic initial guess) on a problem built once. With ``warm_start=
"learned"`` every jump is also solved from the learned warm start (``omnijump.learn.
warmstart``), right after its cold solve on the same problem, so the two are compared on the
same jumps, machine and load.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from omnijump.bench.common import benchmark_jumps, machine_info
from omnijump.errors import InvalidInputError, check_seed
from omnijump.jump import REFERENCE_JUMPS, JumpConfig, JumpProblem
from omnijump.learn.warmstart import WarmStartModel
from omnijump.progress import Progress

WARM_STARTS = ("cold", "learned")


def bench_to(
    samples: int = 50,
    seed: int = 0,
    progress: bool = True,
    config: JumpConfig | None = None,
    warm_start: str = "cold",
    warm_model_path: str | None = None,
) -> dict[str, Any]:

    check_seed(seed)  # before the problem is built
    if warm_start not in WARM_STARTS:
        raise InvalidInputError("warm_start", warm_start, f"one of {WARM_STARTS}")
    config = config if config is not None else JumpConfig()
    problem = JumpProblem(config=config)
    model = None
    if warm_start == "learned":
        model = WarmStartModel.load(warm_model_path)
        model.check_problem(problem)
    jumps = benchmark_jumps(samples, seed)
    bar = Progress(len(jumps), "jumps", progress)
    rows = []
    for done, (name, params) in enumerate(jumps, start=1):
        traj = problem.solve(params)
        row = {
            "name": name,
            "status": traj.status,
            "solve_time_s": traj.info.solve_time_s,
            "iterations": traj.info.iterations,
            "params": params.to_dict(),
        }
        if model is not None:
            t0 = time.perf_counter()
            guess = model.guess(params)
            predict_s = time.perf_counter() - t0
            warm = problem.solve(params, initial_guess_x=guess)
            row |= {
                "warm_status": warm.status,
                "warm_solve_time_s": warm.info.solve_time_s,
                "warm_iterations": warm.info.iterations,
                "warm_predict_time_s": predict_s,
            }
        rows.append(row)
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
        "warm_start": warm_start,
        **({"warm": _warm_figures(rows, solved)} if model is not None else {}),
    }


def _warm_figures(rows: list[dict[str, Any]], solved: list[dict[str, Any]]) -> dict[str, Any]:
    """The learned warm start's figures over the same jumps (and solves) as the cold ones."""
    n_ref = len(REFERENCE_JUMPS)
    times = np.array([r["warm_solve_time_s"] for r in solved])
    iters = np.array([r["warm_iterations"] for r in solved])
    cold_ok = np.array([r["status"] == "optimal" for r in rows])
    warm_ok = np.array([r["warm_status"] == "optimal" for r in rows])
    both = [r for r in rows if r["status"] == "optimal" and r["warm_status"] == "optimal"]
    ratio = [r["solve_time_s"] / r["warm_solve_time_s"] for r in both]
    return {
        "solve_time_median_s": float(np.median(times)),
        "solve_time_p95_s": float(np.percentile(times, 95)),
        "iterations_median": float(np.median(iters)),
        "iterations_p95": float(np.percentile(iters, 95)),
        "optimal_fraction": float(warm_ok.mean()),
        "core_optimal_fraction": float(warm_ok[n_ref:].mean()) if len(rows) > n_ref else None,
        "optimal_cold_not_warm": int(np.sum(cold_ok & ~warm_ok)),
        "optimal_warm_not_cold": int(np.sum(warm_ok & ~cold_ok)),
        "speedup_median": float(np.median(ratio)) if ratio else None,
        "predict_time_median_s": float(np.median([r["warm_predict_time_s"] for r in rows])),
        "reference": {
            r["name"]: {
                "status": r["warm_status"],
                "solve_time_s": r["warm_solve_time_s"],
                "iterations": r["warm_iterations"],
            }
            for r in rows[:n_ref]
        },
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
    w = r.get("warm")
    if w is not None:
        lines += [
            f"  learned warm start (same jumps): median {w['solve_time_median_s']:.3f} s, "
            f"p95 {w['solve_time_p95_s']:.3f} s, iterations median "
            f"{w['iterations_median']:.0f} (p95 {w['iterations_p95']:.0f}), optimal "
            f"{100 * w['optimal_fraction']:.1f} % of all, median speed-up "
            f"{w['speedup_median'] or float('nan'):.2f}x; optimal cold only "
            f"{w['optimal_cold_not_warm']}, warm only {w['optimal_warm_not_cold']}; "
            f"prediction {1e3 * w['predict_time_median_s']:.2f} ms",
        ]
        for name, ref in w["reference"].items():
            lines.append(
                f"  {name:<11} warm {ref['status']}, {ref['solve_time_s']:.3f} s, "
                f"{ref['iterations']} it"
            )
    for f in r["failures"][:10]:
        lines.append(f"  failed: {f['name']} {f['status']} {f['params']}")
    m = r["machine"]
    lines.append(
        f"  machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['date_utc']}"
    )
    return "\n".join(lines)
