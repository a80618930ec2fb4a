"""Walking in MuJoCo: convex MPC trot, path tracking, ``omnijump walk`` (full model)."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest
from tests.test_cli import assert_user_error, run_cli

from omnijump.geometry import quat_to_rpy
from omnijump.robot import Robot
from omnijump.walk.controller import Command, WalkController
from omnijump.walk.mpc import ConvexMpc, MpcConfig
from omnijump.walk.tracker import walk_path


def test_mpc_holds_the_weight_with_four_feet_and_respects_friction(robot: Robot) -> None:
    mpc = ConvexMpc(robot.total_mass_kg, np.diag([0.07, 0.26, 0.242]), MpcConfig())
    x0 = np.array([0, 0, 0, 0, 0, 0.29, 0, 0, 0, 0, 0, 0, 9.81])
    ref = np.tile(x0, (10, 1))
    feet = np.array(
        [[0.19, -0.11, -0.29], [0.19, 0.11, -0.29], [-0.19, -0.11, -0.29], [-0.19, 0.11, -0.29]]
    )
    f = mpc.solve(x0, ref, feet, np.ones((10, 4), dtype=bool))
    assert f[:, 2].sum() == pytest.approx(robot.total_mass_kg * 9.81, rel=0.05)
    assert np.all(np.abs(f[:, :2]) <= 0.5 * f[:, 2:3] + 1e-3)
    swing = np.ones((10, 4), dtype=bool)
    swing[:, [1, 2]] = False  # a trot pair in the air
    f = mpc.solve(x0, ref, feet, swing)
    assert np.allclose(f[[1, 2]], 0.0, atol=1e-3)


def test_stands_still_for_five_seconds(robot: Robot) -> None:
    from omnijump.sim.scene import build_scene

    model = build_scene(robot)
    data = mujoco.MjData(model)
    data.qpos[: robot.model.nq] = robot.stand_qpos
    mujoco.mj_forward(model, data)
    ctl = WalkController(robot, model)
    start = data.qpos[:3].copy()
    for _ in range(5000):
        data.ctrl[:] = ctl.torques(data, Command(gait="stand"))
        mujoco.mj_step(model, data)
    assert np.linalg.norm(data.qpos[:2] - start[:2]) < 0.01
    assert abs(data.qpos[2] - 0.29) < 0.02
    assert np.abs(quat_to_rpy(data.qpos[3:7])).max() < 0.02


@pytest.mark.parametrize(
    ("name", "target"),
    [
        ("forward 2 m", (2.0, 0.0, 0.0)),
        ("sideways 1 m", (0.0, 1.0, 0.0)),
        ("turn 90 deg", (0.0, 0.0, math.pi / 2)),
    ],
)
def test_walks_and_stops_at_the_target(
    robot: Robot, name: str, target: tuple[float, float, float]
) -> None:
    res = walk_path(robot, [(0.0, 0.0, 0.0), target], 0.25)
    assert res.reached, (name, res.to_dict())
    assert res.final_pose_error_m <= 0.03
    assert res.final_yaw_error_rad <= math.radians(5)
    assert res.tracking_rms_m <= 0.03


def test_survives_a_push_while_trotting(robot: Robot) -> None:
    # 4 N s sideways on the trunk (0.45 m/s of the robot's 8.9 kg) two seconds in.
    res = walk_path(
        robot, [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)], 0.25, push=(2.0, np.array([0.0, 4.0, 0.0]))
    )
    assert res.reached, res.to_dict()
    assert res.qpos[:, 2].min() > 0.2  # never fell


def test_walk_cli(tmp_path) -> None:
    result = run_cli("walk", "--to", "0.5,0.2,0.3", "--json")
    assert result.returncode == 0, result.stderr
    last = json.loads(result.stdout.strip().splitlines()[-1])
    assert {
        "reached",
        "final_pose_error_m",
        "final_yaw_error_rad",
        "tracking_rms_m",
        "real_time_factor",
    } <= set(last)
    assert last["reached"] is True
    assert_user_error(run_cli("walk", "--to", "1,2"), "--to")
    assert_user_error(run_cli("walk", "--to", "1,0,0", "--speed-mps", "2"), "--speed-mps")
    assert_user_error(
        run_cli("walk", "--to", "1,0,0", "--video", str(tmp_path / "a.avi")), "--video"
    )


@pytest.mark.slow
def test_bench_walk_json() -> None:
    result = run_cli("bench", "walk", "--json")
    assert result.returncode == 0, result.stderr
    last = json.loads(result.stdout.strip().splitlines()[-1])
    assert last["reached"] and last["tracking_rms_m"] <= 0.03
