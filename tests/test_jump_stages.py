"""The jump optimisation in stage form: both solvers, compiled functions, layouts, fallbacks."""

import itertools
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from omnijump.errors import InvalidInputError
from omnijump.jump import REFERENCE_JUMPS, JumpConfig, JumpParams, JumpProblem, JumpTrajectory
from omnijump.jump import compiled as compiled_mod
from omnijump.jump.layout import STAGE_NX, StageLayout
from omnijump.jump.stages import StageBuilder, StageKind
from omnijump.robot import Robot

TOL = 1e-6


# The jumps up: FATROP, the optional solver, stops short on two of the nine jumps down (0.30 m
# forward and turning) that IPOPT, the default, solves (docs/BENCHMARKS.md).
UPWARD = {name: p for name, p in REFERENCE_JUMPS.items() if p.h_obs_m >= 0}


@pytest.fixture(scope="module")
def problem(robot: Robot) -> JumpProblem:
    return JumpProblem(robot)


@pytest.fixture(scope="module")
def both(problem: JumpProblem) -> dict[str, dict[str, JumpTrajectory]]:
    return {
        solver: {name: problem.solve(p, solver=solver) for name, p in UPWARD.items()}
        for solver in ("ipopt", "fatrop")
    }


@pytest.mark.parametrize("name", list(UPWARD))
def test_fatrop_and_ipopt_find_the_same_optimum(
    name: str, both: dict[str, dict[str, JumpTrajectory]], problem: JumpProblem, robot: Robot
) -> None:
    ipopt, fatrop = both["ipopt"][name], both["fatrop"][name]
    assert ipopt.optimal, ipopt.info.reason
    assert fatrop.optimal and fatrop.info.solver == "fatrop", fatrop.info.reason
    assert fatrop.info.cost == pytest.approx(ipopt.info.cost, rel=1e-4)
    for traj in (ipopt, fatrop):
        assert traj.check(robot, problem.config).worst() < TOL
        assert traj.q.shape == (problem.config.n_knots, 18)  # the trajectory's users see knots


def test_stage_layout_round_trips_the_decision_values(
    both: dict[str, dict[str, JumpTrajectory]], problem: JumpProblem
) -> None:
    traj = both["ipopt"]["forward"]
    assert traj.solution_x is not None
    values = problem.layout.unpack(traj.solution_x)
    stages = problem.stages
    x = stages.pack(values)
    assert x.size == stages.size == problem.n_variables
    back = stages.unpack(x, values.foot_pos_m)
    for field in ("q", "v", "com_pos_m", "com_vel_mps", "ang_mom", "grf_bw", "foot_pos_m"):
        np.testing.assert_array_equal(getattr(back, field), getattr(values, field))
    assert back.flight_time_s == values.flight_time_s
    entries = stages.entries
    assert entries[0].start == 0
    assert all(a.stop == b.start for a, b in itertools.pairwise(entries))
    # Each stage begins with its state; the last has no control.
    last = [e for e in entries if e.stage == stages.n_knots - 1]
    assert sum(e.stop - e.start for e in last) == STAGE_NX
    with pytest.raises(ValueError, match="stage vector"):
        stages.unpack(x[:-1], values.foot_pos_m)


def test_constraint_jacobian_is_in_the_block_form_fatrop_reads(problem: JumpProblem) -> None:
    # Step rows: -dF/dw_k then +I on x_{k+1}, row j ending in x_{k+1}[j]; stage rows depend
    # on their own stage only. FATROP's structure detection found every stage.
    solver = problem._solver("fatrop", "cold", False)
    problem.solve(REFERENCE_JUMPS["low"], solver="fatrop")
    stats = solver.stats()
    assert stats["N"] == problem.config.n_knots - 1
    assert list(stats["nx"]) == [STAGE_NX] * problem.config.n_knots
    expected_nu = [StageKind.of(problem.config, k).n_control for k in range(problem.config.n_knots)]
    assert list(stats["nu"]) == expected_nu


def test_warm_start_from_the_planned_jump_converges_faster(
    problem: JumpProblem, both: dict[str, dict[str, JumpTrajectory]]
) -> None:
    base = both["ipopt"]["forward"]
    near = JumpParams(0.21, 0.30, 0.05, 0.25, 0.05)
    for solver in ("ipopt", "fatrop"):
        cold = problem.solve(near, solver=solver)
        warm = problem.solve(near, warm_start=base, solver=solver)
        assert cold.optimal and warm.optimal and warm.info.warm_started
        assert warm.info.iterations < cold.info.iterations, solver
        assert warm.info.cost == pytest.approx(cold.info.cost, rel=0.05)


def test_timing_splits_evaluation_from_the_solver(problem: JumpProblem) -> None:
    traj = problem.solve(REFERENCE_JUMPS["low"], solver="fatrop")
    t = problem.last_timing()
    assert t.solver == "fatrop" and t.iterations == traj.info.iterations
    assert 0 < t.evaluation_s < t.total_s and 0 < t.search_direction_s < t.total_s
    problem.solve(REFERENCE_JUMPS["low"], solver="ipopt")
    t = problem.last_timing()
    assert t.solver == "ipopt" and np.isnan(t.search_direction_s) and t.solver_s > 0


def test_unknown_solver_is_refused(problem: JumpProblem) -> None:
    with pytest.raises(InvalidInputError, match="solver"):
        problem.solve(REFERENCE_JUMPS["low"], solver="knitro")
    with pytest.raises(InvalidInputError, match=r"config\.solver"):
        JumpConfig(solver="snopt")
    with pytest.raises(InvalidInputError, match=r"config\.evaluation"):
        JumpConfig(evaluation="jit")


def test_fatrop_short_of_optimal_falls_back_to_ipopt(robot: Robot) -> None:
    pb = JumpProblem(robot, JumpConfig(solver="fatrop", max_iter=3))
    traj = pb.solve(REFERENCE_JUMPS["low"])
    assert traj.info.solver == "fatrop+ipopt"
    assert traj.info.iterations > 3  # both solvers' iterations
    assert traj.status == "max_iterations"
    alone = JumpProblem(robot, JumpConfig(solver="fatrop", max_iter=3, fallback_to_ipopt=False))
    assert alone.solve(REFERENCE_JUMPS["low"]).info.solver == "fatrop"


def test_compiled_and_interpreted_functions_agree(problem: JumpProblem, robot: Robot) -> None:
    assert problem.evaluation.mode == "compiled", problem.evaluation.reason
    interpreted = JumpProblem(robot, JumpConfig(evaluation="interpreted"))
    assert interpreted.evaluation.mode == "interpreted"
    rng = np.random.default_rng(3)
    x = rng.normal(0.0, 0.3, problem.n_variables)
    x[[e.start for e in problem.stages.entries if e.field == "flight_time_s"]] = 0.4
    p = rng.normal(0.0, 0.3, problem._nlps[False].nlp["p"].numel())
    for down, solver in itertools.product((False, True), ("ipopt", "fatrop")):
        lam_g = rng.normal(0.0, 1.0, problem.n_constraints_down if down else problem.n_constraints)
        for name, fast in problem._nlps[down].functions[solver].items():
            slow = interpreted._nlps[down].functions[solver][name]
            args = [x, p] if fast.n_in() == 2 else [x, p, 0.7, lam_g]
            outs = [f.call(args) for f in (fast, slow)]
            for a, b in zip(*outs, strict=True):
                np.testing.assert_allclose(
                    np.array(ca.DM(a).full()), np.array(ca.DM(b).full()), rtol=1e-9, atol=1e-9
                )


def test_stage_functions_compile_to_a_cached_library(
    robot: Robot, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Two small functions of the smallest stage kind, compiled into an empty cache: built
    # once, then loaded (the problem's own library is built the same way, in the user cache).
    monkeypatch.setenv("OMNIJUMP_CACHE_DIR", str(tmp_path))
    cfg = JumpConfig()
    from omnijump.robot import SymbolicKinematics

    kind = StageKind.of(cfg, cfg.n_knots - 1)
    fns = StageBuilder(robot, SymbolicKinematics(robot, "euler"), cfg).build(kind)
    small = [fns.eval, fns.grad]
    first = compiled_mod.stage_evaluation(cfg, small)
    assert first.mode == "compiled" and first.build_time_s > 0
    assert first.library is not None and first.library.parent == tmp_path
    again = compiled_mod.stage_evaluation(cfg, small)
    assert again.library == first.library and again.build_time_s == 0.0
    rng = np.random.default_rng(0)
    w, p = rng.normal(size=fns.n_w), rng.normal(size=33)
    fast = again.implementation(fns.eval)
    assert fast is not fns.eval
    for a, b in zip(fast(w, p), fns.eval(w, p), strict=True):
        np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)
    # Any change to the functions is a new key, hence a new library.
    other = StageBuilder(robot, SymbolicKinematics(robot, "euler"), JumpConfig(mu=0.5))
    assert compiled_mod.function_key(small, "cc") != compiled_mod.function_key(
        list(other.build(StageKind.of(JumpConfig(mu=0.5), 1)).functions), "cc"
    )


def test_no_compiler_warns_and_interprets(
    robot: Robot, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("OMNIJUMP_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compiled_mod, "compiler", lambda: None)
    cfg = JumpConfig()
    kind = StageKind.of(cfg, cfg.n_knots - 1)
    from omnijump.robot import SymbolicKinematics

    fns = StageBuilder(robot, SymbolicKinematics(robot, "euler"), cfg).build(kind)
    with pytest.warns(compiled_mod.CompilerWarning, match="no C compiler"):
        ev = compiled_mod.stage_evaluation(cfg, list(fns.functions))
    assert ev.mode == "interpreted" and ev.implementation(fns.eval) is fns.eval
    assert not list(tmp_path.iterdir())


def test_a_failed_build_warns_and_leaves_no_library(
    robot: Robot, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("OMNIJUMP_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compiled_mod, "compiler", lambda: "false")  # a "compiler" that fails
    cfg = JumpConfig()
    kind = StageKind.of(cfg, cfg.n_knots - 1)
    from omnijump.robot import SymbolicKinematics

    fns = StageBuilder(robot, SymbolicKinematics(robot, "euler"), cfg).build(kind)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ev = compiled_mod.stage_evaluation(cfg, list(fns.functions))
    assert ev.mode == "interpreted" and "failed" in ev.reason
    assert any(issubclass(w.category, compiled_mod.CompilerWarning) for w in caught)
    assert not list(tmp_path.glob("*.so"))


def test_stage_kinds_cover_the_knots() -> None:
    cfg = JumpConfig()
    kinds = [StageKind.of(cfg, k) for k in range(cfg.n_knots)]
    assert [k.name for k in kinds[: cfg.n_takeoff]] == (
        ["push_first"] + ["push"] * (cfg.n_takeoff - 2) + ["liftoff"]
    )
    td = cfg.touchdown_index
    assert {k.name for k in kinds[cfg.n_takeoff : td]} == {"flight"}
    assert kinds[td].name == "touchdown" and kinds[td].landing
    assert {k.name for k in kinds[td + 1 : -1]} == {"land"}
    assert kinds[-1].name == "rest" and kinds[-1].n_control == 0
    stages = StageLayout(cfg.n_takeoff, cfg.n_flight, cfg.n_landing)
    assert [stages.n_control(k) for k in range(cfg.n_knots)] == [k.n_control for k in kinds]
    # Without a landing phase the last knot is touchdown, as before issue 21.
    old = JumpConfig(n_landing=0)
    assert StageKind.of(old, old.n_knots - 1).name == "touchdown"
    assert StageKind.of(old, old.n_knots - 1).n_control == 0
