"""Optimised jumps executed in MuJoCo: what succeeds, what fails and why."""

import numpy as np
import pytest

from omnijump.errors import InvalidInputError
from omnijump.jump import REFERENCE_JUMPS, JumpParams, JumpProblem, JumpTrajectory
from omnijump.robot import Robot
from omnijump.sim.jump_sim import simulate_jump


@pytest.fixture(scope="module")
def problem(robot: Robot) -> JumpProblem:
    return JumpProblem(robot)


@pytest.mark.parametrize("name", ["forward", "low"])
def test_reference_jump_lands_on_the_step(name: str, problem: JumpProblem, robot: Robot) -> None:
    traj = problem.solve(REFERENCE_JUMPS[name])
    result = simulate_jump(robot, traj)
    assert result.success, result.failure_reason
    assert result.failure_reason is None and not result.trunk_touched_terrain
    assert result.touchdown_time_s is not None
    assert result.final_com_m[2] > traj.params.h_obs_m + 0.2
    assert abs(result.landing_pose_error["psi_f_rad"]) < 0.1
    # The motors' limits hold in simulation too.
    assert np.all(result.peak_torque_nm <= robot.torque_limit_nm + 1e-9)
    # The controller reproduces the planned lift-off velocity within 25 %.
    planned = traj.com_vel_mps[np.flatnonzero(traj.phase == 0)[-1]]
    assert np.linalg.norm(result.liftoff_com_vel_mps - planned) < 0.25 * np.linalg.norm(planned)
    assert result.t_s.size == result.qpos.shape[0] > 10


def test_jump_the_robot_cannot_do_fails_with_a_reason(problem: JumpProblem, robot: Robot) -> None:
    """The quasi-static torque model accepts 0.6 m; the simulated robot cannot do it."""
    traj = problem.solve(JumpParams(0.60, 0.30, 0.0, 0.25, 0.0))
    assert traj.optimal
    result = simulate_jump(robot, traj)
    assert not result.success
    assert result.failure_reason


def test_summary_is_json_ready(problem: JumpProblem, robot: Robot) -> None:
    result = simulate_jump(robot, problem.solve(REFERENCE_JUMPS["low"]))
    summary = result.summary()
    assert summary["sim_success"] is True and summary["failure_reason"] is None
    assert len(summary["sim_peak_torque_nm"]) == 12


def test_unsolved_trajectory_is_refused(robot: Robot) -> None:
    failed = JumpTrajectory.failed(REFERENCE_JUMPS["low"], None, 0.6, "infeasible", "x", 0.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="solved trajectory"):
        simulate_jump(robot, failed)
