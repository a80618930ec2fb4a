"""MuJoCo worlds of boxes: placement, contact parameters, validation, the robot resting on them."""

import math

import mujoco
import numpy as np
import pytest

from omnijump.errors import InvalidInputError
from omnijump.geometry import Box
from omnijump.robot import Robot
from omnijump.sim import ContactConfig, build_scene, jump_scene_boxes, jump_scene_ground_m
from omnijump.sim.scene import terrain_geom_ids


def test_canonical_jump_scene_puts_the_edge_at_x_0(robot: Robot) -> None:
    model = build_scene(robot, jump_scene_boxes(0.22))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    box = model.geom("box_0").id
    half = model.geom_size[box]
    centre = data.geom_xpos[box]
    assert centre[0] - half[0] == pytest.approx(0.0)  # the face towards the robot is x = 0
    assert centre[2] + half[2] == pytest.approx(0.22)  # the top is at h_obs
    assert model.nq == robot.model.nq and model.nu == robot.model.nu
    assert set(terrain_geom_ids(model)) == {model.geom("floor").id, box}
    assert jump_scene_boxes(0.0) == []


def test_a_jump_down_stands_on_a_platform_ending_at_the_edge(robot: Robot) -> None:
    """h_obs < 0: the take-off ground (a box) at z = 0 ends at x = 0, the landing ground is
    the floor at h_obs."""
    h = -0.2
    model = build_scene(robot, jump_scene_boxes(h), ground_height_m=jump_scene_ground_m(h))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)

    def height_at(x: float) -> float:
        geomid = np.zeros(1, dtype=np.int32)
        down = np.array([0.0, 0.0, -1.0])
        dist = mujoco.mj_ray(model, data, np.array([x, 0.3, 1.0]), down, None, 1, -1, geomid)
        return 1.0 - dist

    assert height_at(-0.01) == pytest.approx(0.0)
    assert height_at(-2.9) == pytest.approx(0.0)
    assert height_at(0.01) == pytest.approx(h)
    assert height_at(1.5) == pytest.approx(h)
    assert jump_scene_ground_m(0.2) == 0.0 and jump_scene_ground_m(h) == h


def test_rotated_box_and_ground_height(robot: Robot) -> None:
    boxes = [Box((1.0, 0.5, 0.1), (0.8, 0.4, 0.2), yaw_rad=math.pi / 4)]
    model = build_scene(robot, boxes, ground_height_m=0.05)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    gid = model.geom("box_0").id
    np.testing.assert_allclose(data.geom_xpos[gid], [1.0, 0.5, 0.15])
    R = data.geom_xmat[gid].reshape(3, 3)
    assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(math.pi / 4)
    assert boxes[0].top_m == pytest.approx(0.2)


def test_contact_parameters_reach_the_terrain(robot: Robot) -> None:
    model = build_scene(robot, jump_scene_boxes(0.2), contact=ContactConfig(friction=0.7))
    for gid in terrain_geom_ids(model):
        assert model.geom_friction[gid, 0] == pytest.approx(0.7)
        np.testing.assert_allclose(model.geom_solref[gid], [0.005, 1.0])
    # The robot's own feet carry the low end, so the terrain's value is the one that acts.
    assert model.geom_friction[model.geom("FL_foot").id, 0] == pytest.approx(0.5)


def test_robot_stands_on_the_upper_surface(robot: Robot) -> None:
    """Standing under joint PD on top of a 0.2 m box: stiff ground, no sinking, no sliding."""
    model = build_scene(robot, jump_scene_boxes(0.2))
    data = mujoco.MjData(model)
    data.qpos[:] = robot.stand_qpos
    data.qpos[0] = 0.6
    data.qpos[2] += 0.2
    q_ref = data.qpos[7:].copy()
    for _ in range(1000):
        data.ctrl[:] = 60.0 * (q_ref - data.qpos[7:]) - 1.5 * data.qvel[6:]
        mujoco.mj_step(model, data)
    assert data.qpos[2] == pytest.approx(0.2 + robot.stand_qpos[2], abs=0.02)
    assert abs(data.qpos[0] - 0.6) < 0.01


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Box((0, 0, 0), (1, 0, 1)), "box.size_m"),
        (lambda: Box((0, float("nan"), 0), (1, 1, 1)), "box.center_m"),
        (lambda: Box((0, 0), (1, 1, 1)), "box.center_m"),  # type: ignore[arg-type]
        (lambda: ContactConfig(friction=3.0), "contact.friction"),
        (lambda: ContactConfig(timeconst_s=0.0005), "contact.timeconst_s"),
        (lambda: jump_scene_boxes(float("nan")), "h_obs_m"),
    ],
)
def test_bad_scene_values_name_the_field(make, field: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InvalidInputError, match=field):
        make()
