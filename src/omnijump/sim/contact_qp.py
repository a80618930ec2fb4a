"""The landing's contact forces as a small QP (OSQP): the wanted base wrench, within the
friction pyramid, the feet that touch and the motors' torque limits.

Twelve variables, the four feet's forces (world frame). Cost: the base wrench they make,
J_b^T f, against the wanted one (the plan's forces plus the base feedback), rotational rows
weighted by 1 / (0.2 m)^2 (a foot's lever arm, so a newton and a newton-metre at the feet
count alike), plus a small pull towards the unconstrained least-norm answer (which it
returns whenever no limit binds). Constraints: |f_x|, |f_y| <= mu f_z and f_min <= f_z <=
f_max on the feet on the ground, f = 0 on the others, and |tau_id - J_leg^T f| <= tau_max
on every joint. The sparsity is fixed, so one OSQP problem is set up per jump and updated
at every step (warm-started from the last step's answer).
"""

from __future__ import annotations

import numpy as np
import osqp
from scipy import sparse

from omnijump.geometry import FloatArray

_ROT_WEIGHT = 1.0 / 0.2**2
_PULL = 1e-3  # relative weight of the pull towards the unconstrained forces


class ContactQP:
    """One landing's force QP; ``solve`` per control step."""

    def __init__(
        self, mu: float, torque_limit_nm: FloatArray, f_min_n: float = 1.0, f_max_n: float = 600.0
    ) -> None:
        self.mu = float(mu)
        self.tau_max = np.asarray(torque_limit_nm, dtype=float)
        self.f_min, self.f_max = float(f_min_n), float(f_max_n)
        self._q_weight = np.array([1.0, 1.0, 1.0, _ROT_WEIGHT, _ROT_WEIGHT, _ROT_WEIGHT])
        # P: dense upper triangle; its CSC data order (column by column) for updates.
        upper = sparse.triu(np.ones((12, 12)), format="csc")
        self._p_rows = upper.indices.copy()
        self._p_cols = np.repeat(np.arange(12), np.diff(upper.indptr))
        # A: 16 friction rows, 12 bound rows, 12 torque rows (block-diagonal J_leg^T).
        friction = np.zeros((16, 12))
        for j in range(4):
            for a, axis in enumerate((0, 1)):
                for s, sign in enumerate((1.0, -1.0)):
                    row = 4 * j + 2 * a + s
                    friction[row, 3 * j + axis] = sign
                    friction[row, 3 * j + 2] = -self.mu
        torque_pattern = np.kron(np.eye(4), np.ones((3, 3)))
        a_dense = np.vstack([friction, np.eye(12), torque_pattern])
        self._a = sparse.csc_matrix(a_dense)
        self._a.eliminate_zeros()
        self._a_rows = self._a.indices.copy()
        self._a_cols = np.repeat(np.arange(12), np.diff(self._a.indptr))
        self._a_data = a_dense[self._a_rows, self._a_cols]
        # The torque rows' entries: J_leg^T[row - 28, col], refreshed at every step.
        self._tau_at = np.flatnonzero(self._a_rows >= 28)
        self._tau_rows = self._a_rows[self._tau_at] - 28
        self._tau_cols = self._a_cols[self._tau_at]
        self._z = np.arange(2, 12, 3)
        self._solver: osqp.OSQP | None = None

    def solve(
        self,
        jac_base: FloatArray,
        jac_legs: FloatArray,
        wrench: FloatArray,
        unconstrained_n: FloatArray,
        tau_id_nm: FloatArray,
        contact: np.ndarray,
    ) -> FloatArray:
        """The feet's forces (12,).

        ``jac_base`` (12, 6) and ``jac_legs`` (12, 12): the feet's Jacobian columns of the base
        and of the joints; ``wrench`` (6,): the wanted generalised force on the base;
        ``unconstrained_n``: the least-norm forces for it; ``tau_id_nm``: the joints'
        inverse-dynamics torques (the motors give tau_id - J_leg^T f).
        """
        A = jac_base.T  # (6, 12)
        Q = self._q_weight
        H = A.T @ (Q[:, None] * A)
        scale = float(np.trace(H)) / 12.0
        P = 2.0 * (H + _PULL * scale * np.eye(12))
        q = -2.0 * (A.T @ (Q * wrench) + _PULL * scale * unconstrained_n)
        mask = np.repeat(contact, 3)
        lower = np.where(mask, -np.inf, 0.0)
        upper = np.where(mask, np.inf, 0.0)
        lower[self._z] = np.where(contact, self.f_min, 0.0)
        upper[self._z] = np.where(contact, self.f_max, 0.0)
        l_tau = np.where(mask, tau_id_nm - self.tau_max, -1e9)
        u_tau = np.where(mask, tau_id_nm + self.tau_max, 1e9)
        low = np.concatenate([np.full(16, -np.inf), lower, l_tau])
        high = np.concatenate([np.zeros(16), upper, u_tau])
        p_data = P[self._p_rows, self._p_cols]
        a_data = self._a_data.copy()
        a_data[self._tau_at] = jac_legs.T[self._tau_rows, self._tau_cols]
        if self._solver is None:
            self._solver = osqp.OSQP()
            p_mat = sparse.csc_matrix((p_data, self._p_rows, _indptr(self._p_cols)), (12, 12))
            a_mat = sparse.csc_matrix((a_data, self._a_rows, _indptr(self._a_cols)), (40, 12))
            self._solver.setup(
                p_mat, q, a_mat, low, high, verbose=False, eps_abs=1e-4, eps_rel=1e-4
            )
        else:
            self._solver.update(Px=p_data, Ax=a_data, q=q, l=low, u=high)
        result = self._solver.solve(raise_error=False)
        if result.x is None or not np.all(np.isfinite(result.x)):
            return np.where(mask, unconstrained_n, 0.0)
        return np.asarray(result.x, dtype=float)


def _indptr(cols: np.ndarray) -> np.ndarray:
    """CSC column pointers of entries sorted by column."""
    return np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=12))])
