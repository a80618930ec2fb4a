"""Angles and rotations in numpy (the symbolic CasADi ones live in ``robot.kinematics``).

Conventions: quaternions are (w, x, y, z), MuJoCo's order; roll-pitch-yaw means
R = Rz(yaw) Ry(pitch) Rx(roll).
"""

from __future__ import annotations

import math

import numpy as np

from omnijump.geometry.arrays import FloatArray


def wrap_angle_rad(a: float) -> float:
    """An angle (rad) brought into [-pi, pi): the shorter way between two headings."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def rotate_xy(xy: FloatArray, yaw_rad: float) -> FloatArray:
    """Rows of planar vectors (n, 2) turned by ``yaw_rad`` about z."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    p = np.atleast_2d(xy)
    return np.column_stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]])


def rpy_from_matrix(R: FloatArray) -> FloatArray:
    """(roll, pitch, yaw) of a rotation matrix, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    roll = float(np.arctan2(R[2, 1], R[2, 2]))
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    return np.array([roll, pitch, yaw])


def quat_to_rpy(q: FloatArray) -> FloatArray:
    """(roll, pitch, yaw) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([roll, pitch, yaw])
