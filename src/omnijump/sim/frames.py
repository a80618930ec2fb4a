"""MuJoCo states moved rigidly in the plane: into and out of a jump frame, or displaced.

A state is a row of ``qpos`` (free joint: x, y, z, quaternion w, x, y, z; then the joints)
and of ``qvel`` (linear velocity in the world, angular velocity in the body frame; then the
joints). A rigid motion turned about world z turns the position, the orientation and the
linear velocity; the body-frame angular velocity and the joints are left as they are.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from omnijump.geometry import FloatArray, JumpFrame, rotate_xy


def move_states(
    qpos: FloatArray, qvel: FloatArray, shift_m: tuple[float, float, float], yaw_rad: float
) -> tuple[FloatArray, FloatArray]:
    """Rows of (qpos, qvel) turned by ``yaw_rad`` about world z, then shifted by ``shift_m``
    (copies; the inputs are left alone)."""
    qpos, qvel = np.array(qpos, dtype=float, ndmin=2), np.array(qvel, dtype=float, ndmin=2)
    qpos[:, :2] = rotate_xy(qpos[:, :2], yaw_rad) + np.asarray(shift_m[:2])
    qpos[:, 2] += shift_m[2]
    turn = np.array([math.cos(0.5 * yaw_rad), 0.0, 0.0, math.sin(0.5 * yaw_rad)])
    for row in qpos:
        mujoco.mju_mulQuat(row[3:7], turn, row[3:7].copy())
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    vx, vy = qvel[:, 0].copy(), qvel[:, 1].copy()
    qvel[:, 0], qvel[:, 1] = c * vx - s * vy, s * vx + c * vy  # angular: body frame
    return qpos, qvel


def states_to_world(
    frame: JumpFrame, qpos: FloatArray, qvel: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Rows of (qpos, qvel) of the canonical jump frame (z from the take-off surface) moved
    into the world."""
    origin = (*frame.origin_world_m, frame.takeoff_height_m)
    return move_states(qpos, qvel, origin, frame.yaw_rad)


def states_from_world(
    frame: JumpFrame, qpos: FloatArray, qvel: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """One MuJoCo state of the world expressed in the canonical jump frame (the inverse of
    `states_to_world`)."""
    c, s = math.cos(frame.yaw_rad), math.sin(frame.yaw_rad)
    ox, oy = frame.origin_world_m
    back = (-(c * ox + s * oy), s * ox - c * oy, -frame.takeoff_height_m)
    q, v = move_states(qpos, qvel, back, -frame.yaw_rad)
    return q[0], v[0]


def displace_states(
    qpos: FloatArray,
    qvel: FloatArray,
    pivot_world_m: tuple[float, float],
    offset: tuple[float, float, float],
) -> tuple[FloatArray, FloatArray]:
    """Rows of (qpos, qvel) turned by ``offset[2]`` about the vertical through
    ``pivot_world_m`` (the CoM), then shifted by ``offset[:2]``.

    The motion p -> pivot + R (p - pivot) + d is the turn R followed by the shift
    pivot - R pivot + d.
    """
    dx, dy, dyaw = offset
    cx, cy = pivot_world_m
    c, s = math.cos(dyaw), math.sin(dyaw)
    shift = (cx - (c * cx - s * cy) + dx, cy - (s * cx + c * cy) + dy, 0.0)
    return move_states(qpos, qvel, shift, dyaw)
