"""The jump stance: the robot standing still at a take-off pose, its state in both layouts."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.optimize import least_squares

from omnijump.errors import OmnijumpError
from omnijump.geometry import FloatArray
from omnijump.jump.config import JumpConfig
from omnijump.robot import LEG_SIDE_SIGN, SymbolicKinematics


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
