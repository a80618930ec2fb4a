"""Convex MPC of the trunk as a single rigid body (Di Carlo et al. 2018), solved by OSQP.

State x = (roll, pitch, yaw, p (3), omega (3, world), v (3, world), g): 13. Linearised about
the current yaw: Theta_dot = Rz(yaw)^T omega, p_dot = v, omega_dot = I_w^-1 sum r_i x f_i,
v_dot = sum f_i / m - g e_z, with I_w = Rz I_body Rz^T and r_i the foot positions relative
to the CoM. Discretised exactly at ``dt_s`` (A is nilpotent: its series ends at A^2); the
horizon's states are condensed out, leaving a QP in the 12 N ground-reaction forces with
friction-pyramid and normal-force bounds (zero force for a foot in swing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
from numpy.typing import NDArray
from scipy import sparse

from omnijump.geometry import FloatArray


@dataclass(frozen=True)
class MpcConfig:
    horizon: int = 10
    dt_s: float = 0.03
    mu: float = 0.5
    f_min_n: float = 5.0
    f_max_n: float = 150.0
    # Weights of (roll, pitch, yaw, x, y, z, wx, wy, wz, vx, vy, vz, g) and of forces.
    weights: tuple[float, ...] = (5, 5, 10, 10, 10, 50, 0.1, 0.1, 0.3, 2, 2, 1, 0)
    force_weight: float = 1e-5


def _skew(r: FloatArray) -> FloatArray:
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


class ConvexMpc:
    """The MPC of one robot: the constraint structure and the OSQP workspace are built once;
    each solve updates the cost and the bounds (warm-started from the last solution)."""

    def __init__(self, mass_kg: float, inertia_body: FloatArray, config: MpcConfig | None = None):
        self.m = mass_kg
        self.inertia = np.asarray(inertia_body, dtype=float)
        self.cfg = config or MpcConfig()
        n = self.cfg.horizon
        mu = self.cfg.mu
        # Per foot and step: f_z, then f_x - mu f_z, -f_x - mu f_z, f_y - mu f_z, -f_y - mu f_z.
        block = np.array(
            [[0, 0, 1], [1, 0, -mu], [-1, 0, -mu], [0, 1, -mu], [0, -1, -mu]], dtype=float
        )
        self._a_con = sparse.block_diag([block] * (4 * n), format="csc")
        self._weights = np.tile(np.asarray(self.cfg.weights, dtype=float), n)
        self._solver: osqp.OSQP | None = None

    def _bounds(self, contact: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        cfg = self.cfg
        on = contact.reshape(-1).astype(float)  # (4 n,) step-major, foot-minor
        lo = np.full((len(on), 5), -np.inf)
        hi = np.zeros((len(on), 5))
        lo[:, 0] = cfg.f_min_n * on
        hi[:, 0] = cfg.f_max_n * on
        return lo.reshape(-1), hi.reshape(-1)

    def solve(
        self,
        x0: FloatArray,
        x_ref: FloatArray,  # (N, 13)
        feet_rel_world: FloatArray,  # (4, 3): foot positions minus CoM, world frame
        contact: NDArray[np.bool_],  # (N, 4)
    ) -> FloatArray:
        """Forces (4, 3) for the first step (world frame, acting on the robot)."""
        cfg = self.cfg
        n = cfg.horizon
        dt = cfg.dt_s
        yaw = float(x0[2])
        c, s = np.cos(yaw), np.sin(yaw)
        rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        inv_iw = np.linalg.inv(rz @ self.inertia @ rz.T)
        a = np.zeros((13, 13))
        a[0:3, 6:9] = rz.T
        a[3:6, 9:12] = np.eye(3)
        a[11, 12] = -1.0
        b = np.zeros((13, 12))
        for i in range(4):
            b[6:9, 3 * i : 3 * i + 3] = inv_iw @ _skew(feet_rel_world[i])
            b[9:12, 3 * i : 3 * i + 3] = np.eye(3) / self.m
        # Zero-order hold to third order: A is nilpotent (A^3 = 0 here), so this is exact.
        a2 = a @ a
        ad = np.eye(13) + a * dt + a2 * (dt * dt / 2)
        bd = (np.eye(13) * dt + a * (dt * dt / 2) + a2 * (dt**3 / 6)) @ b
        # Condensed: X = Aqp x0 + Bqp U.
        powers = [np.eye(13)]
        for _ in range(n):
            powers.append(ad @ powers[-1])
        aqp = np.vstack(powers[1:])
        pb = [p @ bd for p in powers[:n]]
        bqp = np.zeros((13 * n, 12 * n))
        for k in range(n):
            for j in range(k + 1):
                bqp[13 * k : 13 * k + 13, 12 * j : 12 * j + 12] = pb[k - j]
        lw = self._weights
        h = 2.0 * (bqp.T @ (lw[:, None] * bqp))
        h[np.diag_indices_from(h)] += 2.0 * cfg.force_weight
        g = 2.0 * bqp.T @ (lw * (aqp @ x0 - x_ref.reshape(-1)))
        lo, hi = self._bounds(contact)
        # The cost's upper triangle, every entry stored (zeros too) so that its pattern is
        # fixed: its CSC values are then the lower triangle of h.T in row order.
        m12 = 12 * n
        px = h.T[np.tril_indices(m12)]
        if self._solver is None:
            cols = np.arange(m12)
            indptr = np.concatenate([[0], np.cumsum(cols + 1)])
            indices = np.concatenate([np.arange(j + 1) for j in cols])
            p_mat = sparse.csc_matrix((px, indices, indptr), shape=(m12, m12))
            self._solver = osqp.OSQP()
            self._solver.setup(
                p_mat, g, self._a_con, lo, hi,
                verbose=False, eps_abs=1e-4, eps_rel=1e-4, max_iter=400, polishing=False,
                warm_starting=True,
            )  # fmt: skip
        else:
            self._solver.update(Px=px, q=g, l=lo, u=hi)
        res = self._solver.solve(raise_error=False)  # a failed solve falls back to zero forces
        u = res.x if res.x is not None and np.all(np.isfinite(res.x)) else np.zeros(12 * n)
        return np.asarray(u[:12], dtype=float).reshape(4, 3)
