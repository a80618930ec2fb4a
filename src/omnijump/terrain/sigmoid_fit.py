"""The paper's eq. 9 fitted to a height map: z_g(x, y) = a / (1 + exp(-gamma (x - b - d y))).

The fit is done in a **jump frame**: origin on the edge, +x across it (the take-off
surface's outward edge normal, so that the upper surface lies at x > 0), +y along it, z
measured from the take-off surface. This is the optimiser's canonical frame
(`omnijump.jump.params`), and the result is an `omnijump.jump.SigmoidTerrain` in exactly
its form: ``a_m`` the step height, ``b_m`` the edge's offset along x, ``d`` its skew (the
edge is the line x = b + d y); in the canonical case a = h_obs, b = d = 0.

``gamma`` is not fitted: it is the optimiser's steepness, 80 /m by default, for which the
sigmoid rises from 10 % to 90 % of the step over 2 ln 9 / gamma = 5.5 cm (under three cells
at 2 cm): steep enough to stand for a vertical face, smooth enough for IPOPT. a, b, d are
fitted by least squares (scipy's trust-region reflective, analytic Jacobian) to the heights
of the cells within ``half_length_m`` across and ``half_width_m`` along the edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from omnijump.errors import InvalidInputError
from omnijump.geometry import JumpFrame
from omnijump.jump.terrain import SigmoidTerrain
from omnijump.terrain.heightmap import HeightMap
from omnijump.terrain.surfaces import Edge, Terrain

DEFAULT_GAMMA_PER_M = 80.0  # = SigmoidTerrain's default: the optimiser's own steepness


@dataclass(frozen=True)
class SigmoidFit:
    """The fitted sigmoid (jump frame), its frame and how well it matches the map."""

    terrain: SigmoidTerrain
    frame: JumpFrame
    rms_m: float
    max_abs_residual_m: float
    cells: int
    converged: bool

    def edge_line_world_m(self, half_width_m: float = 0.3) -> tuple[tuple[float, float], ...]:
        """Two world points on the fitted edge line x = b + d y (at y = -w and +w)."""
        y = np.array([-half_width_m, half_width_m])
        x = self.terrain.b_m + self.terrain.d * y
        (x0, y0), (x1, y1) = self.frame.to_world_xy(np.column_stack([x, y]))
        return ((float(x0), float(y0)), (float(x1), float(y1)))

    def to_dict(self) -> dict[str, object]:
        t = self.terrain
        return {
            "a_m": round(t.a_m, 5),
            "b_m": round(t.b_m, 5),
            "d": round(t.d, 5),
            "gamma_per_m": t.gamma_per_m,
            "rms_m": round(self.rms_m, 5),
            "frame": {
                "origin_m": [round(v, 5) for v in self.frame.origin_world_m],
                "yaw_rad": round(self.frame.yaw_rad, 6),
                "ground_height_m": round(self.frame.takeoff_height_m, 5),
            },
        }


def fit_sigmoid(
    heightmap: HeightMap,
    frame: JumpFrame,
    *,
    half_length_m: float = 0.4,
    half_width_m: float = 0.3,
    gamma_per_m: float = DEFAULT_GAMMA_PER_M,
    a0_m: float | None = None,
) -> SigmoidFit:
    """Least-squares a, b, d of eq. 9 over a window of the map around the frame's origin."""
    for name, size in (("half_length_m", half_length_m), ("half_width_m", half_width_m)):
        if not (math.isfinite(size) and size >= heightmap.resolution_m):
            raise InvalidInputError(name, size, f"at least one cell ({heightmap.resolution_m} m)")
    if not (math.isfinite(gamma_per_m) and gamma_per_m > 0):
        raise InvalidInputError("gamma_per_m", gamma_per_m, "a positive number")
    # Cells whose centres fall in the window (a bounding box of the rotated window first).
    r = math.hypot(half_length_m, half_width_m)
    xs, ys = heightmap.cell_centers_x_m(), heightmap.cell_centers_y_m()
    ox, oy = frame.origin_world_m
    jx = np.flatnonzero(np.abs(xs - ox) <= r)
    iy = np.flatnonzero(np.abs(ys - oy) <= r)
    X, Y = np.meshgrid(xs[jx], ys[iy])
    Z = heightmap.heights_m[np.ix_(iy, jx)] - frame.takeoff_height_m
    u, v = frame.from_world_xy(np.column_stack([X.ravel(), Y.ravel()])).T.reshape(2, *X.shape)
    win = (np.abs(u) <= half_length_m) & (np.abs(v) <= half_width_m)
    u, v, z = u[win], v[win], Z[win]
    if u.size < 10:
        raise InvalidInputError("frame.origin_world_m", frame.origin_world_m, "a window on the map")
    a0 = float(np.median(z[u > 0.1 * half_length_m])) if a0_m is None else a0_m
    g = gamma_per_m

    def residual(p: np.ndarray) -> np.ndarray:
        s = 1.0 / (1.0 + np.exp(np.clip(-g * (u - p[1] - p[2] * v), -60, 60)))
        return np.asarray(p[0] * s - z)

    def jacobian(p: np.ndarray) -> np.ndarray:
        s = 1.0 / (1.0 + np.exp(np.clip(-g * (u - p[1] - p[2] * v), -60, 60)))
        ds = p[0] * s * (1.0 - s) * g  # d(a s)/d(x - b - d y)
        return np.column_stack([s, -ds, -ds * v])

    sol = least_squares(
        residual,
        np.array([a0, 0.0, 0.0]),
        jac=jacobian,
        bounds=([-np.inf, -half_length_m, -2.0], [np.inf, half_length_m, 2.0]),
        x_scale=np.array([0.1, 0.05, 0.1]),
    )
    res = residual(sol.x)
    terrain = SigmoidTerrain(float(sol.x[0]), float(sol.x[1]), float(sol.x[2]), g)
    return SigmoidFit(
        terrain=terrain,
        frame=frame,
        rms_m=float(np.sqrt(np.mean(res**2))),
        max_abs_residual_m=float(np.max(np.abs(res))),
        cells=int(u.size),
        converged=bool(sol.success),
    )


def fit_edge_sigmoid(
    terrain: Terrain,
    edge: Edge,
    *,
    at: float = 0.5,
    half_length_m: float = 0.4,
    half_width_m: float = 0.3,
    gamma_per_m: float = DEFAULT_GAMMA_PER_M,
) -> SigmoidFit:
    """Fit eq. 9 at a crossing of ``edge`` (from its take-off surface, across its normal).

    The window along the edge is clipped to the edge: a jump's sigmoid models one straight
    edge, and the map past the edge's ends holds other edges.
    """
    along = min(
        half_width_m, max(min(at, 1.0 - at) * edge.length_m, terrain.heightmap.resolution_m)
    )
    frame = terrain.jump_frame(edge, at)
    return fit_sigmoid(
        terrain.heightmap,
        frame,
        half_length_m=half_length_m,
        half_width_m=along,
        gamma_per_m=gamma_per_m,
        a0_m=edge.height_diff_m,
    )
