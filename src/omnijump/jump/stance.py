"""The jump stance: the robot standing still at a take-off pose, its state in both layouts."""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import mujoco
import numpy as np
from scipy.optimize import least_squares

from omnijump.errors import OmnijumpError
from omnijump.jump.config import JumpConfig
from omnijump.robot import LEG_SIDE_SIGN, SymbolicKinematics, rotation_from_rpy
from omnijump.robot.kinematics import angular_velocity_from_rpy_rates
from omnijump.robot.model import FloatArray


def stance_joints(kin: SymbolicKinematics, config: JumpConfig) -> FloatArray:
    """Joint angles (12) that put each foot under its hip with the trunk at the stance height."""
    return _stance_joints_cached(kin, config.stance_trunk_height_m, config.stance_foot_dx_m)


@lru_cache(maxsize=16)
def _stance_joints_cached(kin: SymbolicKinematics, height_m: float, foot_dx_m: float) -> FloatArray:
    robot = kin.robot
    hips = robot.hip_pos_trunk_m
    lateral = robot.abad_offset_m + robot.knee_offset_y_m
    # World-frame foot targets with the trunk at (0, 0, height): spheres resting on z = 0.
    targets = np.array(
        [
            [hip[0] + foot_dx_m, hip[1] + side * lateral, robot.foot_radius_m]
            for hip, side in zip(hips, LEG_SIDE_SIGN, strict=True)
        ]
    ).T
    base = np.array([0.0, 0.0, height_m, 0.0, 0.0, 0.0])

    def residual(joints: FloatArray) -> FloatArray:
        q = np.concatenate([base, joints])
        return np.asarray(np.array(kin.foot_pos(q)) - targets, dtype=float).ravel()

    sol = least_squares(residual, robot.stand_qpos[7:], xtol=1e-14, ftol=1e-14, gtol=1e-14)
    if np.abs(sol.fun).max() > 1e-9:
        raise OmnijumpError(f"jump stance at trunk height {height_m} m is out of the legs' reach")
    return np.asarray(sol.x, dtype=float)


def stance_state(
    kin: SymbolicKinematics, config: JumpConfig, com_xy_m: tuple[float, float], yaw_rad: float
) -> tuple[FloatArray, FloatArray]:
    """(q, v) in the Euler layout: the jump stance with its CoM over ``com_xy_m``, at rest."""
    joints = stance_joints(kin, config)
    q = np.concatenate([[0.0, 0.0, config.stance_trunk_height_m, 0.0, 0.0, yaw_rad], joints])
    com = np.array(kin.com_pos(q)).ravel()
    q[0] += com_xy_m[0] - com[0]
    q[1] += com_xy_m[1] - com[1]
    return q, np.zeros(kin.nv)


def euler_to_mujoco(q: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Euler-layout (q, v) -> MuJoCo (qpos, qvel) for the same state."""
    rpy = q[3:6]
    R = np.array(rotation_from_rpy(ca.DM(rpy)))
    omega_world = np.array(angular_velocity_from_rpy_rates(ca.DM(rpy), ca.DM(v[3:6]))).ravel()
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.ravel())
    qpos = np.concatenate([q[:3], quat, q[6:]])
    qvel = np.concatenate([v[:3], R.T @ omega_world, v[6:]])
    return qpos, qvel


def mujoco_to_euler(qpos: FloatArray, qvel: FloatArray) -> tuple[FloatArray, FloatArray]:
    """MuJoCo (qpos, qvel) -> Euler-layout (q, v): roll, pitch, yaw with R = Rz Ry Rx."""
    R_flat = np.zeros(9)
    mujoco.mju_quat2Mat(R_flat, qpos[3:7] / np.linalg.norm(qpos[3:7]))
    R = R_flat.reshape(3, 3)
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    roll = float(np.arctan2(R[2, 1], R[2, 2]))
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    rpy = np.array([roll, pitch, yaw])
    omega_world = R @ qvel[3:6]
    # omega_world = E(rpy) rpy_rates; E's columns are the images of the unit rates.
    E = np.column_stack(
        [np.array(angular_velocity_from_rpy_rates(ca.DM(rpy), ca.DM(e))).ravel() for e in np.eye(3)]
    )
    rates = np.linalg.solve(E, omega_world)
    return np.concatenate([qpos[:3], rpy, qpos[7:]]), np.concatenate([qvel[:3], rates, qvel[6:]])
