"""The MJCF against the published Mini Cheetah numbers, and the loader's errors."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from omnijump.errors import InvalidInputError, RobotModelError
from omnijump.robot import FOOT_SITE_NAMES, JOINT_NAMES, LEG_NAMES, Robot, load_robot
from omnijump.robot.model import default_mjcf_path
from omnijump.sim import build_scene

PUBLISHED_MASS_KG = 8.9


def test_total_mass_matches_published(robot: Robot) -> None:
    assert robot.total_mass_kg == pytest.approx(PUBLISHED_MASS_KG, rel=0.01)
    # 8.252 kg of links plus 12 rotors of 0.055 kg (Cheetah-Software's MiniCheetah.h).
    assert robot.total_mass_kg == pytest.approx(8.912, abs=1e-9)


def test_link_lengths_and_limits(robot: Robot) -> None:
    assert robot.abad_offset_m == pytest.approx(0.062)
    assert robot.thigh_length_m == pytest.approx(0.209)
    assert robot.shank_length_m == pytest.approx(0.195)
    assert robot.knee_offset_y_m == pytest.approx(0.004)
    np.testing.assert_allclose(robot.torque_limit_nm, np.tile([17.0, 17.0, 26.0], 4))
    np.testing.assert_allclose(robot.joint_range_rad[:3], [[-1.5, 1.5], [-2.6, 2.6], [-2.7, 2.7]])
    np.testing.assert_allclose(robot.armature_kgm2[:3], [0.002268, 0.002268, 0.005484])
    np.testing.assert_allclose(np.abs(robot.hip_pos_trunk_m), [[0.19, 0.049, 0.0]] * 4)


def test_joint_and_site_order(robot: Robot) -> None:
    m = robot.model
    names = [m.joint(i).name for i in range(1, m.njnt)]
    assert names == list(JOINT_NAMES)
    assert [m.actuator(i).name for i in range(m.nu)] == list(JOINT_NAMES)
    assert m.body(m.jnt_bodyid[0]).name == "trunk"
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    for name in FOOT_SITE_NAMES:
        assert robot.site_id(name) >= 0


def test_right_legs_mirror_left_legs(robot: Robot) -> None:
    m = robot.model
    mirror = np.diag([1.0, -1.0, 1.0])
    for front in ("F", "H"):
        for part in ("abad", "thigh", "shank", "abad_rotor", "hip_rotor", "knee_rotor"):
            left = robot.body_id(f"{front}L_{part}")
            right = robot.body_id(f"{front}R_{part}")
            np.testing.assert_allclose(m.body_pos[right], mirror @ m.body_pos[left], atol=1e-12)
            np.testing.assert_allclose(m.body_ipos[right], mirror @ m.body_ipos[left], atol=1e-12)
            assert m.body_mass[right] == m.body_mass[left]

            def inertia(b: int) -> np.ndarray:
                R = np.zeros(9)
                mujoco.mju_quat2Mat(R, m.body_iquat[b])
                R = R.reshape(3, 3)
                return R @ np.diag(m.body_inertia[b]) @ R.T

            np.testing.assert_allclose(inertia(right), mirror @ inertia(left) @ mirror, atol=1e-12)


def test_corrected_thigh_inertia_is_physical(robot: Robot) -> None:
    inertia = robot.model.body_inertia[robot.body_id("FL_thigh")]
    a, b, c = np.sort(inertia)
    assert a + b >= c  # triangle inequality, violated by the published numbers


def test_stand_keyframe_rests_on_the_ground(robot: Robot) -> None:
    for pose in robot.keyframe_names:
        feet = robot.site_positions_world(robot.keyframe_qpos(pose))
        lowest = feet[:, 2] - robot.foot_radius_m
        np.testing.assert_allclose(lowest, 0.0, atol=1e-3, err_msg=pose)


def test_stand_pose_feet_below_hips(robot: Robot) -> None:
    stand = robot.stand_qpos
    np.testing.assert_allclose(stand[7:], np.tile([0.0, -0.8, 1.6], 4))
    data = mujoco.MjData(robot.model)
    data.qpos[:] = stand
    mujoco.mj_kinematics(robot.model, data)
    feet = robot.site_positions_world(stand)
    for k, leg in enumerate(LEG_NAMES):
        hip = data.xpos[robot.body_id(f"{leg}_thigh")]
        assert hip[2] - feet[k, 2] == pytest.approx(0.28, abs=0.005)
        # Knees point backwards (Cheetah-Software's hip sign convention).
        knee = data.xpos[robot.body_id(f"{leg}_shank")]
        assert knee[0] < hip[0] - 0.1
    assert robot.summary().stand_foot_below_hip_m == pytest.approx(0.28, abs=0.005)


def test_stand_is_statically_stable_under_pd(robot: Robot) -> None:
    """With a floor and joint PD at the stand pose the robot stays up for 1 s."""
    m = build_scene(robot)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    q_ref = d.qpos[7:].copy()
    for _ in range(1000):
        d.ctrl[:] = 60.0 * (q_ref - d.qpos[7:]) - 1.5 * d.qvel[6:]
        mujoco.mj_step(m, d)
    assert d.qpos[2] == pytest.approx(robot.stand_qpos[2], abs=0.03)
    assert abs(d.qpos[0]) < 0.02 and abs(d.qpos[1]) < 0.02
    assert d.qpos[3] > 0.999  # upright: quaternion close to identity


def test_keyframe_unknown_pose_names_the_choices(robot: Robot) -> None:
    with pytest.raises(InvalidInputError, match=r"pose: expected one of stand, fold"):
        robot.keyframe_qpos("sit")


def test_default_path_is_absolute_and_installed() -> None:
    path = default_mjcf_path()
    assert path.is_absolute() and path.is_file() and path.name == "mini_cheetah.xml"


def test_load_missing_file(tmp_path: Path) -> None:
    with pytest.raises(RobotModelError, match="not found"):
        load_robot(tmp_path / "nope.xml")


def test_load_malformed_xml(tmp_path: Path) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody>")
    with pytest.raises(RobotModelError, match="could not load"):
        load_robot(bad)


def test_load_model_without_the_names_omnijump_needs(tmp_path: Path) -> None:
    other = tmp_path / "ball.xml"
    other.write_text(
        "<mujoco><worldbody><body name='ball'><freejoint/>"
        "<geom type='sphere' size='0.1'/></body></worldbody></mujoco>"
    )
    with pytest.raises(RobotModelError, match="trunk"):
        load_robot(other)


def test_load_model_with_joints_out_of_order(tmp_path: Path) -> None:
    text = default_mjcf_path().read_text()
    # Swap the actuator order of the first two joints: the loader must notice.
    abad = '<motor name="FR_abad" joint="FR_abad" class="abad"/>'
    hip = '<motor name="FR_hip" joint="FR_hip" class="hip"/>'
    assert f"{abad}\n    {hip}" in text
    text = text.replace(f"{abad}\n    {hip}", f"{hip}\n    {abad}")
    swapped = tmp_path / "swapped.xml"
    swapped.write_text(text)
    with pytest.raises(RobotModelError, match="actuator 0"):
        load_robot(swapped)
