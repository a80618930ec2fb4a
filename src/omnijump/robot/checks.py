"""Self-checks of the symbolic model against MuJoCo's own kinematics.

MuJoCo is the independent reference: ``mj_forward`` for bodies, sites and geoms,
``mj_subtreeVel`` for the centroidal momentum and ``mj_jacSite`` for the foot Jacobians.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np

from omnijump.errors import check_seed
from omnijump.geometry import FloatArray
from omnijump.robot.kinematics import BaseLayout, SymbolicKinematics, euler_to_mujoco
from omnijump.robot.model import FOOT_SITE_NAMES


@dataclass(frozen=True)
class KinematicsCheck:
    """Largest absolute deviation of each symbolic quantity from MuJoCo's."""

    n_samples: int
    com_err_m: float
    foot_err_m: float
    collision_err_m: float
    angmom_err: float
    linmom_err: float
    foot_jacobian_err: float

    @property
    def max_error(self) -> float:
        return max(
            self.com_err_m,
            self.foot_err_m,
            self.collision_err_m,
            self.angmom_err,
            self.linmom_err,
            self.foot_jacobian_err,
        )

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "max_error": self.max_error}


@dataclass(frozen=True)
class RandomState:
    """One state in both layouts: ``q``/``v`` for the kinematics, ``qpos``/``qvel`` for MuJoCo."""

    q: FloatArray
    v: FloatArray
    qpos: FloatArray
    qvel: FloatArray


def random_state(kin: SymbolicKinematics, rng: np.random.Generator) -> RandomState:
    """A random configuration (joints within their limits) and velocity."""
    robot = kin.robot
    lo, hi = robot.joint_range_rad.T
    joints = rng.uniform(lo, hi)
    joint_vel = rng.normal(scale=5.0, size=joints.shape)
    pos = rng.uniform(-1.0, 1.0, size=3)
    lin_vel = rng.normal(scale=1.0, size=3)
    if kin.base is BaseLayout.QUATERNION:
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        omega_body = rng.normal(scale=3.0, size=3)
        q = np.concatenate([pos, quat, joints])
        v = np.concatenate([lin_vel, omega_body, joint_vel])
        return RandomState(q=q, v=v, qpos=q, qvel=v)
    rpy = rng.uniform([-np.pi, -1.4, -np.pi], [np.pi, 1.4, np.pi])
    rpy_rates = rng.normal(scale=3.0, size=3)
    q = np.concatenate([pos, rpy, joints])
    v = np.concatenate([lin_vel, rpy_rates, joint_vel])
    qpos, qvel = euler_to_mujoco(q, v)
    return RandomState(q=q, v=v, qpos=qpos, qvel=qvel)


def mujoco_collision_points(kin: SymbolicKinematics, data: mujoco.MjData) -> FloatArray:
    """(3, K) the collision points of ``kin`` as MuJoCo places them (after mj_forward)."""
    cols = [
        data.xpos[b] + data.xmat[b].reshape(3, 3) @ local
        for b, local in zip(kin.collision_point_bodies, kin.collision_point_local_m, strict=True)
    ]
    return np.array(cols).T


def compare_with_mujoco(
    kin: SymbolicKinematics, n_samples: int = 20, seed: int = 0
) -> KinematicsCheck:
    """Evaluate the symbolic model and MuJoCo at ``n_samples`` seeded random states."""
    m = kin.robot.model
    data = mujoco.MjData(m)
    rng = np.random.default_rng(check_seed(seed))
    site_ids = [kin.robot.site_id(n) for n in FOOT_SITE_NAMES]
    trunk = kin.robot.trunk_id
    total_mass = kin.total_mass_kg
    errs = np.zeros(6)
    jac = np.zeros((3, m.nv))
    for _ in range(n_samples):
        s = random_state(kin, rng)
        data.qpos[:] = s.qpos
        data.qvel[:] = s.qvel
        mujoco.mj_forward(m, data)
        mujoco.mj_subtreeVel(m, data)
        feet_ref = np.array([data.site_xpos[i] for i in site_ids]).T
        jac_ref = []
        for i in site_ids:
            mujoco.mj_jacSite(m, data, jac, None, i)
            jac_ref.append(jac.copy())
        foot_jac = np.array(kin.foot_jacobian(s.q))
        if kin.base is BaseLayout.EULER:
            # MuJoCo's Jacobian maps its qvel; compare the velocities they give instead.
            foot_jac_err = np.abs(foot_jac @ s.v - np.vstack(jac_ref) @ s.qvel).max()
        else:
            foot_jac_err = np.abs(foot_jac - np.vstack(jac_ref)).max()
        sample = np.array(
            [
                np.abs(np.array(kin.com_pos(s.q)).ravel() - data.subtree_com[trunk]).max(),
                np.abs(np.array(kin.foot_pos(s.q)) - feet_ref).max(),
                np.abs(
                    np.array(kin.collision_points(s.q)) - mujoco_collision_points(kin, data)
                ).max(),
                np.abs(
                    np.array(kin.centroidal_momentum(s.q, s.v)).ravel() - data.subtree_angmom[trunk]
                ).max(),
                np.abs(
                    np.array(kin.linear_momentum(s.q, s.v)).ravel()
                    - total_mass * data.subtree_linvel[trunk]
                ).max(),
                foot_jac_err,
            ]
        )
        errs = np.maximum(errs, sample)
    return KinematicsCheck(n_samples, *(float(e) for e in errs))
