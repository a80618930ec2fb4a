"""The motor model: torque clamp and torque-speed curve (Cheetah-Software's ActuatorModel)."""

import numpy as np
import pytest

from omnijump.errors import InvalidInputError
from omnijump.robot import Robot


def test_no_load_speeds(robot: Robot) -> None:
    np.testing.assert_allclose(robot.motor.no_load_speed_rad_s, [40.0, 40.0, 25.72], atol=0.01)


def test_small_torques_at_rest_pass_unchanged(robot: Robot) -> None:
    tau = np.array([1.0, -5.0, 10.0] * 4)
    np.testing.assert_allclose(robot.motor.saturate(tau, np.zeros(12)), tau)


def test_clamp_at_software_limits(robot: Robot) -> None:
    out = robot.motor.saturate(np.full(12, 100.0), np.zeros(12))
    np.testing.assert_allclose(out, np.tile([17.0, 17.0, 26.0], 4))
    out = robot.motor.saturate(np.full(12, -100.0), np.zeros(12))
    np.testing.assert_allclose(out, -np.tile([17.0, 17.0, 26.0], 4))


def test_torque_vanishes_at_no_load_speed(robot: Robot) -> None:
    speed = np.tile(robot.motor.no_load_speed_rad_s, 4)
    out = robot.motor.saturate(np.full(12, 100.0), speed)
    np.testing.assert_allclose(out, 0.0, atol=1e-9)
    # Braking against the motion is not limited by back-EMF.
    out = robot.motor.saturate(np.full(12, -100.0), speed)
    np.testing.assert_allclose(out, -np.tile([17.0, 17.0, 26.0], 4))


def test_torque_speed_curve_is_monotone(robot: Robot) -> None:
    speeds = np.linspace(0.0, 40.0, 50)
    hip = [robot.motor.saturate(np.full(3, 17.0), np.full(3, s))[1] for s in speeds]
    assert np.all(np.diff(hip) <= 1e-12)
    assert hip[0] == pytest.approx(17.0)


def test_shape_errors_name_the_arguments(robot: Robot) -> None:
    with pytest.raises(InvalidInputError, match="torque_des_nm"):
        robot.motor.saturate(np.zeros(12), np.zeros(11))
