"""The robot: the Mini Cheetah MJCF, its numbers, motor model and symbolic kinematics."""

from omnijump.robot.actuator import MotorModel
from omnijump.robot.kinematics import (
    BaseLayout,
    SymbolicKinematics,
    angular_velocity_from_rpy_rates,
    euler_to_mujoco,
    mujoco_to_euler,
    rotation_from_quaternion,
    rotation_from_rpy,
)
from omnijump.robot.model import (
    FOOT_SITE_NAMES,
    JOINT_KINDS,
    JOINT_NAMES,
    LEG_NAMES,
    LEG_SIDE_SIGN,
    Robot,
    RobotSummary,
    default_mjcf_path,
    load_robot,
)

__all__ = [
    "FOOT_SITE_NAMES",
    "JOINT_KINDS",
    "JOINT_NAMES",
    "LEG_NAMES",
    "LEG_SIDE_SIGN",
    "BaseLayout",
    "MotorModel",
    "Robot",
    "RobotSummary",
    "SymbolicKinematics",
    "angular_velocity_from_rpy_rates",
    "default_mjcf_path",
    "euler_to_mujoco",
    "load_robot",
    "mujoco_to_euler",
    "rotation_from_quaternion",
    "rotation_from_rpy",
]
