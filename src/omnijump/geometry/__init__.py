"""The shared basics every layer speaks: arrays, angles, planar poses, the jump frame, boxes.

Nothing here knows the robot, the simulator or the planner; everything above imports from
here rather than from each other.
"""

from omnijump.geometry.angles import quat_to_rpy, rotate_xy, rpy_from_matrix, wrap_angle_rad
from omnijump.geometry.arrays import FloatArray
from omnijump.geometry.box import Box
from omnijump.geometry.frame import JumpFrame
from omnijump.geometry.pose import Pose2, PoseTuple

__all__ = [
    "Box",
    "FloatArray",
    "JumpFrame",
    "Pose2",
    "PoseTuple",
    "quat_to_rpy",
    "rotate_xy",
    "rpy_from_matrix",
    "wrap_angle_rad",
]
