"""Left-right mirror symmetry of the robot and its jumps (reflection y -> -y).

The Mini Cheetah is symmetric about its sagittal plane, so the jump (psi_i, psi_f) mirrors
the jump (-psi_i, -psi_f): positions and forces flip y, roll and yaw change sign, left and
right legs swap and abad angles change sign. Angular momentum is a pseudo-vector: under the
reflection its x and z components change sign.
"""

from __future__ import annotations

import numpy as np

from omnijump.geometry import FloatArray

LEG_SWAP = np.array([1, 0, 3, 2])  # FR <-> FL, HR <-> HL
_JOINT_SWAP = (3 * LEG_SWAP[:, None] + np.arange(3)).ravel()
_JOINT_SIGN = np.tile([-1.0, 1.0, 1.0], 4)
_BASE_SIGN = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])  # x y z roll pitch yaw


def mirror_euler_state(q: FloatArray) -> FloatArray:
    """Mirror Euler-layout q (or v) arrays of shape (..., 18)."""
    out = np.empty_like(q)
    out[..., :6] = q[..., :6] * _BASE_SIGN
    out[..., 6:] = q[..., 6:][..., _JOINT_SWAP] * _JOINT_SIGN
    return out


def mirror_points(p: FloatArray) -> FloatArray:
    """Mirror per-leg points or forces of shape (..., 4, 3): swap legs, flip y."""
    out = p[..., LEG_SWAP, :].copy()
    out[..., 1] *= -1.0
    return out


def mirror_vectors(v: FloatArray) -> FloatArray:
    """Mirror polar vectors (positions, velocities) of shape (..., 3)."""
    return np.asarray(v * np.array([1.0, -1.0, 1.0]), dtype=float)


def mirror_pseudovectors(h: FloatArray) -> FloatArray:
    """Mirror pseudo-vectors (angular momentum) of shape (..., 3)."""
    return np.asarray(h * np.array([-1.0, 1.0, -1.0]), dtype=float)
