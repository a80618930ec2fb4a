import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco

import pytest

from omnijump.robot import Robot, SymbolicKinematics, load_robot


@pytest.fixture(scope="session")
def robot() -> Robot:
    return load_robot()


@pytest.fixture(scope="session")
def kin_quat(robot: Robot) -> SymbolicKinematics:
    return SymbolicKinematics(robot, "quaternion")


@pytest.fixture(scope="session")
def kin_euler(robot: Robot) -> SymbolicKinematics:
    return SymbolicKinematics(robot, "euler")
