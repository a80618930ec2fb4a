"""Optimised jumps executed in MuJoCo: what succeeds, what fails and why."""

import dataclasses
import json
import math
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
from PIL import Image

from omnijump.errors import InvalidInputError
from omnijump.jump import REFERENCE_JUMPS, JumpProblem, JumpTrajectory
from omnijump.robot import Robot
from omnijump.sim import (
    JumpSimConfig,
    Perturbation,
    SimResult,
    draw_perturbation,
    simulate_jump,
)
from omnijump.sim.scene import jump_scene_boxes
from omnijump.viz.sim_plot import plot_tracking
from omnijump.viz.sim_video import render_video


@pytest.fixture(scope="module")
def problem(robot: Robot) -> JumpProblem:
    return JumpProblem(robot)


@pytest.fixture(scope="module")
def forward(problem: JumpProblem) -> JumpTrajectory:
    traj = problem.solve(REFERENCE_JUMPS["forward"])
    assert traj.optimal
    return traj


@pytest.fixture(scope="module")
def forward_sim(robot: Robot, forward: JumpTrajectory) -> SimResult:
    return simulate_jump(robot, forward)


# Tolerances from issue 21's targets: the rest pose within the p95 targets of the plan's
# (8 cm, 0.15 rad), the lift-off velocity within the median target (5 %).
REST_POSITION_TOL_M = 0.08
REST_YAW_TOL_RAD = 0.15
LIFTOFF_VELOCITY_TOL_FRAC = 0.05


def _assert_landed(result: SimResult, traj: JumpTrajectory, robot: Robot) -> None:
    assert result.success, result.failure_reason
    assert result.failure_reason is None and not result.trunk_touched_terrain
    assert result.touchdown_time_s is not None
    assert result.final_com_m[2] > traj.params.h_obs_m + 0.2
    # Landing where planned: the rest pose against the plan's last knot.
    rest = traj.com_pos_m[-1, :2]
    assert np.linalg.norm(result.final_com_m[:2] - rest) == pytest.approx(
        result.rest_position_error_m
    )
    assert result.rest_position_error_m <= REST_POSITION_TOL_M
    assert result.rest_yaw_error_rad <= REST_YAW_TOL_RAD
    # The motors' limits hold in simulation too.
    assert np.all(result.peak_torque_nm <= robot.torque_limit_nm + 1e-9)
    # The take-off delivers the planned lift-off velocity.
    assert result.liftoff_velocity_error_frac <= LIFTOFF_VELOCITY_TOL_FRAC
    assert result.t_s.size == result.qpos.shape[0] > 10


def test_forward_reference_jump_lands_on_the_step(
    forward: JumpTrajectory, forward_sim: SimResult, robot: Robot
) -> None:
    assert forward.has_landing
    _assert_landed(forward_sim, forward, robot)


@pytest.mark.parametrize(
    "name",
    ["lateral", "rotational", "low", "twist"] + [n for n in REFERENCE_JUMPS if "_down_" in n],
)
def test_reference_jump_lands_where_planned(name: str, problem: JumpProblem, robot: Robot) -> None:
    traj = problem.solve(REFERENCE_JUMPS[name])
    assert traj.optimal
    _assert_landed(simulate_jump(robot, traj), traj, robot)


def test_a_rest_far_from_the_plan_fails_with_the_reason(
    forward: JumpTrajectory, robot: Robot, forward_sim: SimResult
) -> None:
    """The same landing judged against a plan whose rest is 0.2 m further: not where planned."""
    moved = forward.com_pos_m.copy()
    moved[-1, 0] += 0.2
    far = simulate_jump(robot, dataclasses.replace(forward, com_pos_m=moved))
    assert not far.success
    assert far.failure_reason is not None and far.failure_reason.startswith("rest off the plan")
    assert far.rest_position_error_m == pytest.approx(0.2, abs=0.03)
    np.testing.assert_array_equal(far.final_com_m, forward_sim.final_com_m)  # same landing
    # And the yaw: with no tolerance at all, any turn off the plan fails.
    strict = JumpSimConfig(rest_yaw_tol_rad=0.0)
    turned = simulate_jump(robot, forward, config=strict)
    assert turned.rest_yaw_error_rad > 0.0
    assert turned.failure_reason is not None
    assert turned.failure_reason.startswith("rest yaw off the plan")


def test_the_landing_follows_the_plan_from_the_actual_touchdown(
    forward: JumpTrajectory, forward_sim: SimResult
) -> None:
    """The landing phase is tracked: within the planned landing time of the actual touchdown
    the robot is near the planned rest, and it stays there (the hold after the plan)."""
    assert forward_sim.touchdown_time_s is not None
    landing_s = forward.t_s[-1] - forward.t_s[forward.touchdown_index]
    end_of_plan = forward_sim.touchdown_time_s + landing_s
    i = int(np.searchsorted(forward_sim.t_s, end_of_plan))
    rest = forward.com_pos_m[-1]
    assert np.linalg.norm(forward_sim.com_m[i, :2] - rest[:2]) <= REST_POSITION_TOL_M
    assert abs(forward_sim.com_m[i, 2] - rest[2]) <= 0.03
    assert np.linalg.norm(forward_sim.com_m[-1] - forward_sim.com_m[i]) <= 0.03


def test_planned_trajectory_clears_the_real_step(
    forward: JumpTrajectory, robot: Robot, forward_sim: SimResult
) -> None:
    """The corner of the box, not the optimiser's sigmoid, is what the feet must clear."""
    assert not forward_sim.trunk_touched_terrain

    t_lo = forward.t_s[forward.liftoff_index]
    deepest = _deepest_into_terrain(
        robot, forward, t_lo, forward.t_s[forward.touchdown_index] - 0.03
    )
    assert deepest > -0.003  # less than 3 mm into the box anywhere in flight


def _deepest_into_terrain(
    robot: Robot, traj: JumpTrajectory, t_from: float, t_to: float, legs_only_after: float = np.inf
) -> float:
    """The deepest penetration of the planned motion (every 2 ms) into the real boxes; after
    ``legs_only_after`` the feet, standing on the ground, are not counted."""
    import mujoco

    from omnijump.sim.jump_sim import _schedule
    from omnijump.sim.scene import build_scene, jump_scene_ground_m, terrain_geom_ids

    h = traj.params.h_obs_m
    model = build_scene(robot, jump_scene_boxes(h), ground_height_m=jump_scene_ground_m(h))
    t = np.arange(t_from, t_to, 0.002)
    qpos = _schedule(model, traj, t).qpos
    data = mujoco.MjData(model)
    terrain = set(terrain_geom_ids(model).tolist())
    feet = {i for i in range(model.ngeom) if model.geom(i).name.endswith("_foot")}
    deepest = 0.0
    for time_s, row in zip(t, qpos, strict=True):
        data.qpos[:] = row
        mujoco.mj_forward(model, data)
        for c in range(data.ncon):
            pair = {*data.contact.geom[c]}
            if pair & terrain and not (time_s >= legs_only_after and pair & feet):
                deepest = min(deepest, data.contact.dist[c])
    return deepest


@pytest.mark.parametrize("name", ["forward_down_30", "lateral_down_30", "turning_down_30"])
def test_a_jump_down_clears_the_platform_s_rim(
    name: str, problem: JumpProblem, robot: Robot
) -> None:
    """Leaving a platform the legs swing down past its rim, where the optimiser's sigmoid
    falls away: the planned legs (thighs and shanks, not only the checked points) stay out of
    the real box from lift-off to rest."""
    traj = problem.solve(REFERENCE_JUMPS[name])
    assert traj.optimal
    t_td = traj.t_s[traj.touchdown_index]
    deepest = _deepest_into_terrain(
        robot, traj, traj.t_s[traj.liftoff_index], traj.t_s[-1], legs_only_after=t_td
    )
    assert deepest > -0.003


def test_plan_made_infeasible_fails(forward: JumpTrajectory, robot: Robot) -> None:
    """The same motion 40 % faster needs about twice the forces: the motors cannot."""
    scale = 0.6
    fast = dataclasses.replace(
        forward,
        t_s=forward.t_s * scale,
        v=forward.v / scale,
        qvel=forward.qvel / scale,
        com_vel_mps=forward.com_vel_mps / scale,
        grf_n=forward.grf_n / scale**2,
    )
    result = simulate_jump(robot, fast)
    assert not result.success
    assert result.failure_reason
    assert np.any(result.peak_torque_nm >= robot.torque_limit_nm - 1e-6)  # saturated


def test_same_seed_same_outcome_other_seed_other_outcome(
    forward: JumpTrajectory, robot: Robot
) -> None:
    perturbation = Perturbation.typical(seed=3)
    a = simulate_jump(robot, forward, perturbation=perturbation)
    b = simulate_jump(robot, forward, perturbation=perturbation)
    c = simulate_jump(robot, forward, perturbation=Perturbation.typical(seed=4))
    np.testing.assert_array_equal(a.final_com_m, b.final_com_m)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    assert a.perturbation == b.perturbation != c.perturbation
    assert not np.allclose(a.final_com_m, c.final_com_m)


def test_zero_noise_is_the_nominal_simulation(
    forward: JumpTrajectory, robot: Robot, forward_sim: SimResult
) -> None:
    quiet = simulate_jump(robot, forward, perturbation=Perturbation(seed=9))
    np.testing.assert_array_equal(quiet.final_com_m, forward_sim.final_com_m)


def test_an_executed_jump_runs_the_datasets_controller(
    forward: JumpTrajectory, robot: Robot, forward_sim: SimResult
) -> None:
    """A plan's jump (execute.run_jump) placed on the dataset's own scene with the identity
    frame lands where the dataset's simulation landed: one controller."""
    import mujoco

    from omnijump.execute.jump_control import run_jump
    from omnijump.geometry import JumpFrame
    from omnijump.sim.scene import build_scene

    h = forward.params.h_obs_m
    model = build_scene(robot, jump_scene_boxes(h))
    data = mujoco.MjData(model)
    data.qpos[:] = forward.qpos[0]
    data.qvel[:] = forward.qvel[0]
    mujoco.mj_forward(model, data)
    landing = run_jump(
        robot,
        model,
        data,
        forward,
        JumpFrame((0.0, 0.0), 0.0, 0.0, h),
        lambda x, y: h if x > 0 else 0.0,
    )
    assert landing.landed
    com = np.array(landing.com_world_m)
    # The same to rounding: the two ways of placing the references (a turn about the start
    # vs the jump frame's) differ by 1e-17 m, which the landing's base feedback carries on.
    np.testing.assert_allclose(com, forward_sim.final_com_m, rtol=0, atol=1e-9)
    assert landing.touchdown_time_s == forward_sim.touchdown_time_s


def test_start_offset_moves_the_landing(
    forward: JumpTrajectory, robot: Robot, forward_sim: SimResult
) -> None:
    """The robot runs the plan from where it believes it stands: an offset carries through."""
    perturbation = Perturbation(pos_y_m=0.02, seed=1)
    across = draw_perturbation(perturbation).pos_y_m[0]
    assert across != 0.0
    moved = simulate_jump(robot, forward, perturbation=perturbation)
    assert moved.perturbation.pos_y_m == (across,)
    assert moved.qpos[0, 1] == pytest.approx(forward.qpos[0, 1] + across, abs=2e-3)
    shift = moved.final_com_m[1] - forward_sim.final_com_m[1]
    assert shift == pytest.approx(across, abs=0.03)


def test_noise_draws_are_clipped_and_scaled() -> None:
    draws = [draw_perturbation(Perturbation.typical(seed=s)) for s in range(200)]
    along = np.array([d.pos_x_m[0] for d in draws])
    assert np.all(np.abs(along) <= 3 * 0.03 + 1e-12)
    assert 0.02 < along.std() < 0.04
    assert all(len(d.motor_scale) == 12 and len(d.vel_mps[0]) == 3 for d in draws)
    yaw = np.array([d.yaw_rad[0] for d in draws])
    assert 0.5 * math.radians(5) < yaw.std() < 1.5 * math.radians(5)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"pos_x_m": -0.1}, "perturbation.pos_x_m"),
        ({"yaw_rad": float("nan")}, "perturbation.yaw_rad"),
        ({"friction_frac": 0.5}, "perturbation.friction_frac"),
        ({"seed": -1}, "perturbation.seed"),
    ],
)
def test_bad_perturbation_is_refused(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(InvalidInputError, match=field):
        Perturbation(**kwargs)  # type: ignore[arg-type]


def test_summary_is_json_ready(forward_sim: SimResult) -> None:
    summary = forward_sim.to_dict()
    assert summary["sim_success"] is True and summary["failure_reason"] is None
    assert len(summary["sim_peak_torque_nm"]) == 12
    assert summary["sim_wall_time_s"] > 0
    assert summary["sim_noise"]["friction_scale"] == 1.0
    assert summary["sim_rest_position_error_m"] == forward_sim.rest_position_error_m
    assert summary["sim_rest_yaw_error_rad"] == forward_sim.rest_yaw_error_rad
    assert 0.0 <= summary["sim_liftoff_velocity_error_frac"] < 1.0
    json.dumps(summary)


def test_unsolved_trajectory_is_refused(robot: Robot) -> None:
    failed = JumpTrajectory.failed(REFERENCE_JUMPS["low"], None, 0.6, "infeasible", "x", 0.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="solved trajectory"):
        simulate_jump(robot, failed)


def test_tracking_plot_and_animations(
    forward: JumpTrajectory, forward_sim: SimResult, robot: Robot, tmp_path: Path
) -> None:
    png = plot_tracking(forward, forward_sim, tmp_path / "track.png")
    assert Image.open(png).size[0] > 800
    boxes = jump_scene_boxes(forward.params.h_obs_m)
    args = (robot, forward_sim.t_s, forward_sim.qpos)
    gif = render_video(*args, tmp_path / "jump.gif", boxes=boxes, fps=10, width=96, height=64)
    with Image.open(gif) as im:
        assert im.n_frames == pytest.approx(10 * forward_sim.t_s[-1], abs=2)
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert not np.array_equal(first, last)  # the robot moved
    mp4 = render_video(*args, tmp_path / "jump.mp4", boxes=boxes, fps=10, width=96, height=64)
    frames = imageio.mimread(mp4)
    assert len(frames) == pytest.approx(10 * forward_sim.t_s[-1], abs=2)
    with pytest.raises(InvalidInputError, match="video"):
        render_video(*args, tmp_path / "jump.avi")
