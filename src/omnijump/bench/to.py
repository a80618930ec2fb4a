"""``omnijump bench to``: solve time and success of the jump optimisation.

N jumps drawn uniformly from the core region plus the reference jumps (the figures are over
the jumps up; the nine jumps down are reported apart), each solved from a cold start (the
heuristic initial guess) on a problem built once. With ``warm_start="learned"`` every jump
is also solved from the learned warm start (``omnijump.learn.warmstart``), right after its
cold solve on the same problem, so the two are compared on the same jumps, machine and load.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import replace
from typing import Any

import numpy as np

from omnijump.bench.common import benchmark_jumps, is_jump_down, machine_info
from omnijump.errors import InvalidInputError, check_seed
from omnijump.jump import JumpConfig, JumpProblem
from omnijump.jump.problem import SOLVERS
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
    solvers: tuple[str, ...] | None = None,
    reoptimise: bool = False,
) -> dict[str, Any]:
    """Solve the jumps with each of ``solvers`` in turn (default: the config's), on one
    problem, so that they are compared on the same jumps, machine and load. The top-level
    figures are the first solver's; ``solvers`` holds each one's.

    ``reoptimise``: each optimal jump is also solved again as the executor does at take-off,
    from a robot standing a little off its planned stance (seeded: 2 cm and 3 deg standard
    deviation, a drift of 0.05 m/s) with the planned jump as the warm start."""
    check_seed(seed)  # before the problem is built
    if warm_start not in WARM_STARTS:
        raise InvalidInputError("warm_start", warm_start, f"one of {WARM_STARTS}")
    config = config if config is not None else JumpConfig()
    solvers = solvers if solvers is not None else (config.solver,)
    if not solvers or any(s not in SOLVERS for s in solvers) or len(set(solvers)) < len(solvers):
        raise InvalidInputError("solvers", ",".join(solvers), f"distinct names of {SOLVERS}")
    problem = JumpProblem(config=replace(config, fallback_to_ipopt=False))
    model = None
    if warm_start == "learned":
        model = WarmStartModel.load(warm_model_path)
        model.check_problem(problem)
    jumps = benchmark_jumps(samples, seed)
    bar = Progress(len(jumps) * len(solvers), "solves", progress)
    rows: dict[str, list[dict[str, Any]]] = {s: [] for s in solvers}
    done = 0
    for j, (name, params) in enumerate(jumps):
        guess = None
        predict_s = 0.0
        if model is not None:
            t0 = time.perf_counter()
            guess = model.guess(params)
            predict_s = time.perf_counter() - t0
        for solver in solvers:
            # The same displaced stance for every solver on this jump.
            rng = np.random.default_rng([seed, j]) if reoptimise else None
            rows[solver].append(_solve_row(problem, name, params, solver, guess, predict_s, rng))
            done += 1
            bar.step(done)
    bar.close()
    per_solver = {
        s: _figures(rows[s], model is not None) | _reopt_figures(rows[s]) for s in solvers
    }
    first = per_solver[solvers[0]]
    out: dict[str, Any] = {
        "machine": machine_info(),
        "samples": samples,
        "seed": seed,
        "solver": solvers[0],
        "config": {
            "n_takeoff": config.n_takeoff,
            "n_flight": config.n_flight,
            "mu_strategy": config.mu_strategy,
            "hessian_approximation": config.hessian_approximation,
            "torque_limit_fraction": config.torque_limit_fraction,
        },
        "evaluation": problem.evaluation.mode,
        "compile_time_s": problem.evaluation.build_time_s,
        "build_time_s": problem.build_time_s,
        "n_variables": problem.n_variables,
        "n_constraints": problem.n_constraints,
        **{k: v for k, v in first.items() if k != "warm"},
        "warm_start": warm_start,
        "solvers": per_solver,
    }
    if reoptimise:
        for key in (
            "reoptimise_time_median_s",
            "reoptimise_time_p95_s",
            "reoptimise_optimal_fraction",
        ):
            out[key] = first[key]
    if model is not None:
        out["warm"] = first["warm"]
        out["warm_solve_time_median_s"] = first["warm"]["solve_time_median_s"]
        out["warm_solve_time_p95_s"] = first["warm"]["solve_time_p95_s"]
    if len(solvers) > 1:
        out["cost_agreement"] = _cost_agreement(rows, solvers)
    return out


def _solve_row(
    problem: JumpProblem,
    name: str,
    params: Any,
    solver: str,
    guess: Any,
    predict_s: float,
    reoptimise: np.random.Generator | None = None,
) -> dict[str, Any]:
    traj = problem.solve(params, solver=solver)
    timing = problem.last_timing() if traj.info.iterations > 0 else None
    row: dict[str, Any] = {
        "name": name,
        "status": traj.status,
        "solve_time_s": traj.info.solve_time_s,
        "iterations": traj.info.iterations,
        "cost": traj.info.cost,
        "evaluation_s": timing.evaluation_s if timing else 0.0,
        "search_direction_s": timing.search_direction_s if timing else float("nan"),
        "params": params.to_dict(),
    }
    if reoptimise is not None and traj.optimal:
        row |= _reoptimise(problem, params, traj, solver, reoptimise)
    if guess is not None:
        warm = problem.solve(params, initial_guess_x=guess, solver=solver)
        row |= {
            "warm_status": warm.status,
            "warm_solve_time_s": warm.info.solve_time_s,
            "warm_iterations": warm.info.iterations,
            "warm_predict_time_s": predict_s,
        }
    return row


def _reoptimise(
    problem: JumpProblem, params: Any, planned: Any, solver: str, rng: np.random.Generator
) -> dict[str, Any]:
    """The take-off re-optimisation from a state a little off the plan's, warm-started."""
    dx, dy = rng.normal(0.0, 0.02, 2)
    dyaw = rng.normal(0.0, math.radians(3.0))
    actual = replace(params, d_i_m=params.d_i_m - dx, psi_i_rad=params.psi_i_rad + dyaw)
    q0, v0 = problem.initial_state(actual)
    q0 = q0.copy()
    v0 = v0.copy()
    q0[1] += dy
    v0[:2] = rng.normal(0.0, 0.05, 2)
    traj = problem.solve(actual, initial_state=(q0, v0), warm_start=planned, solver=solver)
    return {
        "reoptimise_status": traj.status,
        "reoptimise_time_s": traj.info.solve_time_s,
        "reoptimise_iterations": traj.info.iterations,
    }


def _reopt_figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    done = [r for r in rows if "reoptimise_status" in r and not _down(r)]
    if not done:
        return {}
    times = np.array([r["reoptimise_time_s"] for r in done])
    return {
        "reoptimise_time_median_s": float(np.median(times)),
        "reoptimise_time_p95_s": float(np.percentile(times, 95)),
        "reoptimise_iterations_median": float(
            np.median([r["reoptimise_iterations"] for r in done])
        ),
        "reoptimise_optimal_fraction": float(
            np.mean([r["reoptimise_status"] == "optimal" for r in done])
        ),
        "reoptimised": len(done),
        "reoptimise_statuses": dict(Counter(r["reoptimise_status"] for r in done)),
    }


def _down(row: dict[str, Any]) -> bool:
    return is_jump_down(row["params"]["h_obs_m"])


def _core(row: dict[str, Any]) -> bool:
    return str(row["name"]).startswith("core_")


def _figures(all_rows: list[dict[str, Any]], warm: bool) -> dict[str, Any]:
    """One solver's figures over the jumps up, the jumps down's apart."""
    rows = [r for r in all_rows if not _down(r)]
    # A stance with a foot past the edge never reaches the solver: it has no solve time,
    # and no optimiser could start there; count it apart instead of as a 0 s solve.
    solved = [r for r in rows if r["status"] != "invalid_initial_state"]
    times = np.array([r["solve_time_s"] for r in solved])
    iters = np.array([r["iterations"] for r in solved])
    evals = np.array([r["evaluation_s"] for r in solved])
    directions = np.array([r["search_direction_s"] for r in solved])
    optimal = np.array([r["status"] == "optimal" for r in rows])
    ref = [r for r in all_rows if not _core(r)]
    core_rows = [r for r in rows if _core(r)]
    core = np.array([r["status"] == "optimal" for r in core_rows])
    core_valid = [
        r["status"] == "optimal" for r in core_rows if r["status"] != "invalid_initial_state"
    ]
    total_iters = max(int(iters.sum()), 1)
    out: dict[str, Any] = {
        "solved": len(solved),
        "solve_time_median_s": float(np.median(times)),
        "solve_time_p95_s": float(np.percentile(times, 95)),
        "iterations_median": float(np.median(iters)),
        "iterations_p95": float(np.percentile(iters, 95)),
        # Per iteration, over all solves: evaluating the NLP's functions against the rest
        # (linear algebra, line search, bookkeeping); FATROP's search direction apart.
        "ms_per_iteration": 1e3 * float(times.sum()) / total_iters,
        "evaluation_ms_per_iteration": 1e3 * float(evals.sum()) / total_iters,
        "solver_ms_per_iteration": 1e3 * float((times - evals).sum()) / total_iters,
        "search_direction_ms_per_iteration": 1e3 * float(np.nansum(directions)) / total_iters
        if np.any(np.isfinite(directions))
        else None,
        "optimal_fraction": float(optimal.mean()),
        "core_optimal_fraction": float(core.mean()) if core.size else float("nan"),
        "core_invalid_stance": len(core_rows) - len(core_valid),
        "core_valid_optimal_fraction": float(np.mean(core_valid)) if core_valid else float("nan"),
        "reference": {
            r["name"]: {k: r[k] for k in ("status", "solve_time_s", "iterations", "cost")}
            for r in ref
        },
        "failures": [r for r in rows if r["status"] != "optimal"],
        "down": _down_figures([r for r in all_rows if _down(r)]),
    }
    if warm:
        out["warm"] = _warm_figures(rows, solved, ref)
    return out


def _down_figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The reference jumps down: how many are optimal, and how long they take."""
    if not rows:
        return {}
    solved = [r for r in rows if r["status"] != "invalid_initial_state"]
    return {
        "jumps": len(rows),
        "optimal": sum(r["status"] == "optimal" for r in rows),
        "solve_time_median_s": float(np.median([r["solve_time_s"] for r in solved]))
        if solved
        else None,
        "iterations_median": float(np.median([r["iterations"] for r in solved]))
        if solved
        else None,
    }


def _cost_agreement(
    rows: dict[str, list[dict[str, Any]]], solvers: tuple[str, ...]
) -> dict[str, Any]:
    """How far the other solvers' optima are from the first's, where both are optimal (the
    jumps up, as the other figures)."""
    base = rows[solvers[0]]
    out: dict[str, Any] = {}
    for other in solvers[1:]:
        rel = [
            abs(a["cost"] - b["cost"]) / max(abs(a["cost"]), 1e-12)
            for a, b in zip(base, rows[other], strict=True)
            if a["status"] == b["status"] == "optimal" and not _down(a)
        ]
        out[other] = {
            "both_optimal": len(rel),
            "max_relative_cost_difference": max(rel) if rel else None,
            "over_1e-4": int(sum(v > 1e-4 for v in rel)),
        }
    return out


def _warm_figures(
    rows: list[dict[str, Any]], solved: list[dict[str, Any]], ref: list[dict[str, Any]]
) -> dict[str, Any]:
    """The learned warm start's figures over the same jumps (and solves) as the cold ones."""
    times = np.array([r["warm_solve_time_s"] for r in solved])
    iters = np.array([r["warm_iterations"] for r in solved])
    core = [r for r in rows if _core(r)]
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
        "core_optimal_fraction": float(np.mean([r["warm_status"] == "optimal" for r in core]))
        if core
        else None,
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
            for r in ref
        },
    }


def format_to(r: dict[str, Any]) -> str:
    lines = [
        f"jump optimisation: {len(r['reference'])} reference jumps + {r['samples']} core-region "
        f"samples (seed {r['seed']}), problem built once in {r['build_time_s']:.1f} s "
        f"({r['n_variables']} variables, {r['n_constraints']} constraints; functions "
        f"{r['evaluation']}"
        + (f", compiled in {r['compile_time_s']:.0f} s" if r["compile_time_s"] else "")
        + ")",
        "  config         " + ", ".join(f"{k} {v}" for k, v in r["config"].items()),
    ]
    for name, f in r["solvers"].items():
        lines += _format_solver(name, f)
    for other, a in r.get("cost_agreement", {}).items():
        worst = a["max_relative_cost_difference"]
        lines.append(
            f"  {other} against {r['solver']}: {a['both_optimal']} jumps optimal for both, "
            f"largest relative cost difference {worst if worst is None else f'{worst:.1e}'}, "
            f"{a['over_1e-4']} over 1e-4"
        )
    m = r["machine"]
    lines.append(
        f"  machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['date_utc']}"
    )
    return "\n".join(lines)


def _format_solver(name: str, r: dict[str, Any]) -> list[str]:
    direction = r["search_direction_ms_per_iteration"]
    lines = [
        f"{name}, cold starts:",
        f"  solve time     (over {r['solved']} solves of jumps up) median "
        f"{r['solve_time_median_s']:.3f} s, "
        f"p95 {r['solve_time_p95_s']:.3f} s",
        f"  iterations     median {r['iterations_median']:.0f}, p95 {r['iterations_p95']:.0f}",
        f"  per iteration  {r['ms_per_iteration']:.1f} ms: functions "
        f"{r['evaluation_ms_per_iteration']:.1f} ms, solver {r['solver_ms_per_iteration']:.1f} ms"
        + (f" (search direction {direction:.1f} ms)" if direction is not None else ""),
        f"  optimal        {100 * r['optimal_fraction']:.1f} % of all, "
        f"{100 * r['core_optimal_fraction']:.1f} % of the core region; "
        f"{100 * r['core_valid_optimal_fraction']:.1f} % of the core samples whose stance is clear "
        f"of the edge ({r['core_invalid_stance']} have a foot within the stance margin or past it)",
    ]
    for ref_name, ref in r["reference"].items():
        lines.append(
            f"  {ref_name:<15} {ref['status']}, {ref['solve_time_s']:.3f} s, "
            f"{ref['iterations']} it, cost {ref['cost']:.6f}"
        )
    down = r.get("down")
    if down:
        lines.append(
            f"  jumps down     {down['optimal']} of {down['jumps']} reference jumps optimal, "
            f"median {down['solve_time_median_s']:.3f} s, {down['iterations_median']:.0f} it "
            "(not in the figures above)"
        )
    if "reoptimise_time_median_s" in r:
        lines.append(
            f"  take-off re-optimisation ({r['reoptimised']} jumps, from a displaced stance, "
            f"warm from the planned jump): median {r['reoptimise_time_median_s']:.3f} s, p95 "
            f"{r['reoptimise_time_p95_s']:.3f} s, iterations median "
            f"{r['reoptimise_iterations_median']:.0f}, optimal "
            f"{100 * r['reoptimise_optimal_fraction']:.1f} % ({r['reoptimise_statuses']})"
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
        for ref_name, ref in w["reference"].items():
            lines.append(
                f"  {ref_name:<15} warm {ref['status']}, {ref['solve_time_s']:.3f} s, "
                f"{ref['iterations']} it"
            )
    for f in r["failures"][:10]:
        lines.append(f"  failed: {f['name']} {f['status']} {f['params']}")
    return lines
