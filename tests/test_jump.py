"""The jump optimisation: reference jumps, self-checks, files, failures and mirror symmetry."""

import itertools
from pathlib import Path

import casadi as ca
import mujoco
import numpy as np
import pytest

from omnijump.errors import InvalidInputError
from omnijump.jump import (
    PARAM_RANGES,
    REFERENCE_JUMPS,
    JumpParams,
    JumpProblem,
    JumpTrajectory,
    SigmoidTerrain,
    TrajectoryFileError,
)
from omnijump.jump.layout import DecisionLayout
from omnijump.jump.mirror import (
    mirror_euler_state,
    mirror_points,
    mirror_pseudovectors,
    mirror_vectors,
)
from omnijump.robot import FOOT_SITE_NAMES, Robot

TOL = 1e-6


@pytest.fixture(scope="module")
def problem(robot: Robot) -> JumpProblem:
    return JumpProblem(robot)


@pytest.fixture(scope="module")
def solved(problem: JumpProblem) -> dict[str, JumpTrajectory]:
    return {name: problem.solve(p) for name, p in REFERENCE_JUMPS.items()}


@pytest.mark.parametrize("name", list(REFERENCE_JUMPS))
def test_reference_jump_is_optimal_and_checks_itself(
    name: str, solved: dict[str, JumpTrajectory], problem: JumpProblem
) -> None:
    traj = solved[name]
    assert traj.status == "optimal", traj.info.reason
    cfg = problem.config
    check = traj.check(problem.robot, cfg)
    assert check.dynamics < TOL
    assert check.agreement < TOL
    assert check.friction < TOL
    assert check.torque < TOL
    assert check.landing < TOL
    assert check.clearance < TOL
    assert cfg.flight_time_min_s <= traj.flight_time_s <= cfg.flight_time_max_s
    # No force on the flight's intervals (the touchdown knot's is the landing's first).
    assert np.all(traj.grf_n[traj.liftoff_index : traj.touchdown_index] == 0.0)
    # The jump really leaves the ground and lands on the step.
    assert traj.com_pos_m[:, 2].max() > traj.params.h_obs_m + 0.2
    td = traj.touchdown_index
    np.testing.assert_allclose(traj.foot_pos_m[td:, :, 2], traj.params.h_obs_m + 0.019, atol=TOL)
    # Joint limits and torque-speed limits.
    lo, hi = problem.robot.joint_range_rad.T
    assert np.all(traj.q[:, 6:] >= lo - TOL) and np.all(traj.q[:, 6:] <= hi + TOL)
    tau = traj.joint_torque_nm
    assert np.allclose(
        problem.robot.motor.saturate(tau.ravel(), traj.v[:, 6:].ravel()), tau.ravel(), atol=1e-4
    )


def test_rotational_jump_turns_in_the_air(solved: dict[str, JumpTrajectory]) -> None:
    traj = solved["rotational"]
    flight = traj.phase == 1
    yaw_change = traj.q[flight, 5][-1] - traj.q[flight, 5][0]
    assert yaw_change < -np.deg2rad(60)  # the paper's rotational jump turns 60 to 100 deg
    # Angular momentum is conserved in flight.
    h = traj.ang_mom[flight]
    np.testing.assert_allclose(h, np.broadcast_to(h[0], h.shape), atol=TOL)
    assert abs(h[0, 2]) > 0.1


def test_saved_file_reproduces_mujoco_kinematics(
    solved: dict[str, JumpTrajectory], robot: Robot, tmp_path: Path
) -> None:
    path = solved["lateral"].save(tmp_path / "lateral.npz")
    with np.load(path, allow_pickle=False) as z:
        for key in (
            "params",
            "t_s",
            "phase",
            "com_pos_m",
            "com_vel_mps",
            "ang_mom",
            "foot_pos_m",
            "grf_n",
            "qpos",
            "qvel",
            "flight_time_s",
            "meta",
        ):
            assert key in z.files
        assert z["qpos"].shape == (z["t_s"].size, 19) and z["foot_pos_m"].shape[1:] == (4, 3)
    traj = JumpTrajectory.load(path)
    assert traj.status == "optimal" and traj.params == REFERENCE_JUMPS["lateral"]
    data = mujoco.MjData(robot.model)
    sites = [robot.site_id(s) for s in FOOT_SITE_NAMES]
    for k in range(traj.n_knots):
        data.qpos[:] = traj.qpos[k]
        data.qvel[:] = traj.qvel[k]
        mujoco.mj_forward(robot.model, data)
        mujoco.mj_subtreeVel(robot.model, data)
        np.testing.assert_allclose(data.subtree_com[robot.trunk_id], traj.com_pos_m[k], atol=TOL)
        np.testing.assert_allclose(data.site_xpos[sites], traj.foot_pos_m[k], atol=TOL)
        np.testing.assert_allclose(data.subtree_angmom[robot.trunk_id], traj.ang_mom[k], atol=TOL)


def test_impossible_jump_fails_with_a_reason(problem: JumpProblem) -> None:
    # Within the optimiser's quasi-static torque model the Mini Cheetah can reach 0.6 m (see
    # docs/JUMP_OPTIMISATION.md); a metre, over three hip heights, it cannot.
    traj = problem.solve(JumpParams(1.00, 0.30, 0.0, 0.25, 0.0))
    assert traj.status != "optimal"
    assert traj.info.reason


def test_stance_past_the_edge_is_reported(problem: JumpProblem) -> None:
    traj = problem.solve(JumpParams(0.20, 0.10, 0.0, 0.25, 0.0))  # front feet on the step
    assert traj.status == "invalid_initial_state" and "edge" in traj.info.reason


def test_mirror_jump_gives_the_mirrored_trajectory(
    problem: JumpProblem, solved: dict[str, JumpTrajectory]
) -> None:
    traj = solved["twist"]
    mirror = problem.solve(traj.params.mirrored())
    assert mirror.status == "optimal"
    assert mirror.info.cost == pytest.approx(traj.info.cost, rel=1e-5)
    np.testing.assert_allclose(mirror.q, mirror_euler_state(traj.q), atol=1e-4)
    np.testing.assert_allclose(mirror.com_pos_m, mirror_vectors(traj.com_pos_m), atol=1e-4)
    np.testing.assert_allclose(mirror.ang_mom, mirror_pseudovectors(traj.ang_mom), atol=1e-4)
    np.testing.assert_allclose(mirror.grf_n, mirror_points(traj.grf_n), atol=1e-2)
    np.testing.assert_allclose(mirror.foot_pos_m, mirror_points(traj.foot_pos_m), atol=1e-4)


def test_warm_start_from_a_neighbour_converges_faster(
    problem: JumpProblem, solved: dict[str, JumpTrajectory]
) -> None:
    base = solved["forward"]
    near = JumpParams(0.21, 0.30, 0.05, 0.25, 0.05)
    cold = problem.solve(near)
    warm = problem.solve(near, warm_start=base)
    assert cold.optimal and warm.optimal and warm.info.warm_started
    assert warm.info.iterations < cold.info.iterations
    # The problem is not convex: the warm start may settle in a neighbouring local optimum
    # (here a slightly better one), but not in a far worse one.
    assert warm.info.cost == pytest.approx(cold.info.cost, rel=0.05)


def test_reference_jumps_lie_inside_the_documented_space() -> None:
    for params in REFERENCE_JUMPS.values():
        for name, value in params.to_dict().items():
            lo, hi = PARAM_RANGES[name]
            # The deepest jump down is the space's own end (issue 22 asks for 0.30 m down).
            on_end = name == "h_obs_m" and value == lo
            assert lo < value < hi or (name == "psi_i_rad" and value == 0.0) or on_end


def test_reference_jumps_go_up_and_down() -> None:
    heights = sorted({p.h_obs_m for n, p in REFERENCE_JUMPS.items() if "_down_" in n})
    assert heights == [-0.30, -0.20, -0.10]
    for drop in (10, 20, 30):
        kinds = {n.split("_")[0] for n in REFERENCE_JUMPS if n.endswith(f"_down_{drop}")}
        assert kinds == {"forward", "lateral", "turning"}


def test_params_validation() -> None:
    with pytest.raises(InvalidInputError, match="d_i_m"):
        JumpParams(0.2, float("nan"), 0.0, 0.2, 0.0)
    with pytest.raises(InvalidInputError, match="h_obs_m"):
        JumpParams(0.5, 0.3, 0.0, 0.2, 0.0).check_in_range()
    p = JumpParams(0.2, 0.3, 0.4, 0.2, -0.5)
    assert JumpParams.from_array(p.to_array()) == p
    assert p.mirrored().mirrored() == p


def test_sigmoid_terrain() -> None:
    t = SigmoidTerrain.canonical(0.2)
    assert t.height_m(-0.2, 0.0) == pytest.approx(0.0, abs=1e-6)
    assert t.height_m(0.2, 0.0) == pytest.approx(0.2, abs=1e-6)
    assert t.height_m(0.0, 0.0) == pytest.approx(0.1)
    skew = SigmoidTerrain(0.2, b_m=0.1, d=0.5)
    assert skew.height_m(0.1 + 0.5 * 0.4, 0.4) == pytest.approx(0.1)
    with pytest.raises(InvalidInputError, match="gamma"):
        SigmoidTerrain(0.2, gamma_per_m=-1.0)


def test_trajectory_file_errors(tmp_path: Path) -> None:
    with pytest.raises(TrajectoryFileError, match="not found"):
        JumpTrajectory.load(tmp_path / "none.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(TrajectoryFileError, match="readable"):
        JumpTrajectory.load(junk)
    other = tmp_path / "other.npz"
    np.savez(other, meta=np.array('{"format": "something"}'))
    with pytest.raises(TrajectoryFileError, match="not an omnijump"):
        JumpTrajectory.load(other)


def test_decision_layout_unpacks_the_solution_it_packs(
    solved: dict[str, JumpTrajectory], problem: JumpProblem
) -> None:
    traj = solved["forward"]
    assert traj.solution_x is not None
    layout = problem.layout
    assert layout.size == problem.n_decision
    vals = layout.unpack(traj.solution_x)
    np.testing.assert_array_equal(layout.pack(vals), traj.solution_x)
    np.testing.assert_array_equal(vals.q, traj.q)
    np.testing.assert_array_equal(vals.foot_pos_m, traj.foot_pos_m)
    forced = list(layout.force_intervals)
    np.testing.assert_array_equal(vals.grf_bw * problem.weight_n, traj.grf_n[forced])
    assert vals.flight_time_s == traj.flight_time_s
    # The blocks tile the vector with no gap or overlap.
    entries = layout.entries
    assert entries[0].start == 0
    assert all(a.stop == b.start for a, b in itertools.pairwise(entries))


def test_reference_does_not_know_the_problem() -> None:
    # The reference is physics; the problem (and its layout) packs it, never the other way.
    import omnijump.jump.reference as reference

    source = Path(reference.__file__).read_text()
    assert "omnijump.jump.problem" not in source


@pytest.mark.parametrize("name", list(REFERENCE_JUMPS))
def test_the_landing_phase_brakes_to_rest_on_the_feet_that_touched(
    name: str, solved: dict[str, JumpTrajectory], problem: JumpProblem
) -> None:
    traj, cfg = solved[name], problem.config
    td = traj.touchdown_index
    assert traj.has_landing and traj.n_knots == td + 1 + cfg.n_landing
    assert np.all(traj.phase[td + 1 :] == 2)
    # The rest pose is the jump's (d_f, 0, psi_f), at rest.
    p = traj.params
    np.testing.assert_allclose(traj.com_pos_m[-1, :2], (p.d_f_m, 0.0), atol=TOL)
    assert traj.q[-1, 5] == pytest.approx(p.psi_f_rad, abs=TOL)
    assert np.abs(traj.v[-1]).max() <= cfg.rest_speed_max_mps + TOL
    assert np.abs(traj.com_vel_mps[-1]).max() <= cfg.rest_speed_max_mps + TOL
    # Feet planted where they touched, which was slow along the ground (retraction).
    still = traj.foot_pos_m[td:] - traj.foot_pos_m[td]
    assert np.abs(still).max() < TOL
    q, v = ca.SX.sym("q", 18), ca.SX.sym("v", 18)
    foot_vel = ca.Function("fv", [q, v], [ca.jtimes(ca.vec(problem.kin.foot_pos(q)), q, v)])
    vel = np.array(foot_vel(traj.q[td], traj.v[td])).reshape(4, 3)
    assert np.abs(vel[:, :2]).max() <= cfg.touchdown_foot_speed_max_mps + TOL
    # Touchdown short of the rest point by at most the landing travel.
    assert p.d_f_m - cfg.landing_travel_max_m - TOL <= traj.com_pos_m[td, 0] <= p.d_f_m + TOL
    # The ground brakes the fall: it pushes up during the landing.
    assert traj.grf_n[td:-1, :, 2].sum(axis=1).min() > 0.0


def test_a_guess_up_to_touchdown_is_completed_by_the_landing(
    solved: dict[str, JumpTrajectory], problem: JumpProblem
) -> None:
    # A learned warm start trained before the landing phase predicts the vector up to
    # touchdown: the problem completes it and solves.
    traj = solved["forward"]
    assert traj.solution_x is not None
    short = traj.solution_x[: problem.layout.n_to_touchdown]
    again = problem.solve(traj.params, initial_guess_x=short)
    assert again.optimal
    assert again.info.cost == pytest.approx(traj.info.cost, rel=1e-3)
    with pytest.raises(InvalidInputError, match="initial_guess_x"):
        problem.solve(traj.params, initial_guess_x=short[:-1])


def test_layout_without_landing_is_the_prefix_of_the_one_with() -> None:
    old, new = DecisionLayout(8, 8), DecisionLayout(8, 8, 6)
    assert new.n_to_touchdown == old.size
    assert new.entries[: len(old.entries)] == old.entries
    assert new.force_intervals == tuple(range(7)) + tuple(range(15, 21))
