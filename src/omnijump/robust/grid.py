"""Distances in units of process noise, regular grids of them, and signed distance fields.

The robust selection measures every distance in the jump-parameter space in **sigmas of
process noise**: a take-off 3 cm off in d_i or 5 deg off in psi_i is one sigma (defaults of
`NoiseScale`, the tracking error the walking controller is expected to leave). A margin
gamma = 2 then reads "the jump still lies in the feasible set when the robot starts two
sigmas away from where it was planned, in any combination of distance and yaw".

A `Grid` holds a function sampled on a regular grid of the free parameters and evaluates it
by multilinear interpolation. Its maximum over a box is known exactly, which is what makes
the branch and bound of `omnijump.robust.pia` tight: on a grid cell the interpolant is
linear along each axis, so it peaks at a corner (`Grid.max_over_boxes`), and over blocks of
cells the peak is the largest corner value (`cell_max`, `max_pyramid`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from omnijump.errors import InvalidInputError
from omnijump.geometry import FloatArray
from omnijump.robust import kernels

# The four parameters a jump location leaves free (h_obs_m is fixed by the terrain).
FREE_PARAMS: tuple[str, ...] = ("d_i_m", "psi_i_rad", "d_f_m", "psi_f_rad")


@dataclass(frozen=True)
class NoiseScale:
    """The unit robust margins are measured in: one sigma per kind of jump parameter.

    How far execution may stray from a planned jump (a metric, not something drawn: what a
    simulation or a run draws is a `omnijump.sim.Perturbation`).
    """

    sigma_d_m: float = 0.03
    sigma_yaw_rad: float = math.radians(5.0)

    def __post_init__(self) -> None:
        for name in ("sigma_d_m", "sigma_yaw_rad"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InvalidInputError(f"noise.{name}", v, "a positive number")

    def sigma(self, param: str) -> float:
        """One sigma of ``param`` (any of the five jump parameters; h_obs is a distance)."""
        return self.sigma_yaw_rad if param.startswith("psi") else self.sigma_d_m

    def sigmas(self, params: tuple[str, ...] = FREE_PARAMS) -> FloatArray:
        return np.array([self.sigma(p) for p in params])

    def to_dict(self) -> dict[str, float]:
        return {"sigma_d_m": self.sigma_d_m, "sigma_yaw_rad": self.sigma_yaw_rad}


@dataclass(frozen=True)
class Axis:
    """A regular axis: ``n`` points from ``lo_m`` to ``hi_m`` (parameter units)."""

    name: str
    lo: float
    hi: float
    n: int

    def __post_init__(self) -> None:
        if self.n < 2 or not self.hi > self.lo:
            raise InvalidInputError(
                f"axis {self.name}", (self.lo, self.hi, self.n), "n >= 2, hi > lo"
            )

    @property
    def step(self) -> float:
        return (self.hi - self.lo) / (self.n - 1)

    def points(self) -> FloatArray:
        return np.linspace(self.lo, self.hi, self.n)

    @classmethod
    def spanning(cls, name: str, lo: float, hi: float, max_step: float) -> Axis:
        """The coarsest axis over [lo, hi] whose step is at most ``max_step``."""
        return cls(name, lo, hi, max(2, math.ceil((hi - lo) / max_step - 1e-9) + 1))


@dataclass(frozen=True)
class Grid:
    """Values on a regular grid over some of the free parameters, interpolated multilinearly.

    ``dims`` are the indices (into `FREE_PARAMS`) of the grid's axes: a grid over (d_i,
    psi_i) has dims (0, 1) and is evaluated at 4-D points by their first two coordinates.
    ``values`` times ``scale`` are the function's values (a field may be stored quantised).
    Outside the grid the value at the nearest face is used (callers bound the domain).
    """

    axes: tuple[Axis, ...]
    dims: tuple[int, ...]
    values: NDArray[Any]
    scale: float = 1.0

    def __post_init__(self) -> None:
        shape = tuple(a.n for a in self.axes)
        if self.values.shape != shape or len(self.dims) != len(self.axes):
            raise InvalidInputError("grid values", self.values.shape, f"shape {shape}")
        k = len(self.axes)
        strides = np.array([s // self.values.itemsize for s in self.values.strides], dtype=np.intp)
        bits = ((np.arange(1 << k)[:, None] >> np.arange(k)[None, :]) & 1).astype(bool)
        layout = (
            np.array([a.lo for a in self.axes]),
            np.array([a.step for a in self.axes]),
            np.array([a.n - 1.0 for a in self.axes]),
            np.array([a.n - 2 for a in self.axes], dtype=np.intp),
            bits,
            bits.astype(np.intp) @ strides,
            strides,
        )
        object.__setattr__(self, "_layout", layout)

    def __call__(self, x: FloatArray) -> FloatArray:
        """Interpolated values at points ``x`` (n, 4) in parameter units."""
        index, weights = self.corners(x)
        out: FloatArray = np.einsum("ij,ij->i", weights, self.values.reshape(-1)[index])
        return out * self.scale

    def corners(self, x: FloatArray) -> tuple[NDArray[np.intp], FloatArray]:
        """Flat indices (n, 2^k) of the grid points around each point and their weights."""
        lo, step, top, top_cell, bits, offsets, strides = self._layout  # type: ignore[attr-defined]
        t = np.clip((np.atleast_2d(x)[:, self.dims] - lo) / step, 0.0, top)
        i = np.minimum(t.astype(np.intp), top_cell)
        f = (t - i)[:, None, :]
        weights = np.prod(np.where(bits[None], f, 1.0 - f), axis=2)
        return (i @ strides)[:, None] + offsets[None, :], weights

    def max_over_boxes(self, lo: FloatArray, hi: FloatArray) -> FloatArray:
        """Exact maximum of the interpolant over boxes (n, 4) spanning at most two grid
        cells along each of this grid's axes.

        A multilinear function is linear along each axis, so on one cell its maximum is at a
        corner; a box over two cells along an axis needs the grid line between them as
        well. The maximum is taken over the tensor product of {low end, grid line inside if
        any, high end} per axis.
        """
        per_axis = []
        for axis, d in zip(self.axes, self.dims, strict=True):
            a, b = lo[:, d], hi[:, d]
            above = np.floor((a - axis.lo) / axis.step + 1e-9) + 1.0  # first grid line above a
            g = axis.lo + above * axis.step
            mid = np.where((g < b) & (g > a), g, a)
            per_axis.append((a, mid, b))
        # All 3^k candidate points of all boxes in one interpolation (one call, not 3^k).
        n, k = len(lo), len(self.axes)
        choices = np.array(list(itertools.product(range(3), repeat=k)))  # (3^k, k)
        pts = np.repeat(np.asarray(lo, dtype=float)[None], len(choices), axis=0)  # (3^k, n, 4)
        for j, dim in enumerate(self.dims):
            options = np.stack(per_axis[j])  # (3, n)
            pts[:, :, dim] = options[choices[:, j]]
        best: FloatArray = self(pts.reshape(-1, lo.shape[1])).reshape(len(choices), n).max(axis=0)
        return best


def cell_box_max_and_centre(
    grids: tuple[Grid, ...], weights: tuple[float, ...], lo: FloatArray, hi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Exact maximum of ``sum_i weights[i] grids[i]`` (grids on one layout) over boxes (n, 4)
    that each lie within one grid cell, and its value at their centres.

    The function is multilinear on a cell, so its maximum over a box inside the cell is at
    one of the box's 2^k corners. The cell's 2^k values are gathered once and interpolated
    axis by axis to {low end, middle, high end} of the box: 3^k values, 2^k of them corners.
    """
    g0 = grids[0]
    lo_ax, step, _, top_cell, _, offsets, strides = g0._layout  # type: ignore[attr-defined]
    k = len(g0.axes)
    n = len(lo)
    a, b = lo[:, g0.dims], hi[:, g0.dims]
    mid = 0.5 * (a + b)
    cell = np.clip(np.floor((mid - lo_ax) / step), 0, top_cell).astype(np.intp)
    origin = lo_ax + cell * step
    fr = np.stack([a - origin, mid - origin, b - origin], axis=2) / step[None, :, None]
    index = (cell @ strides)[:, None] + offsets[None, :]
    values = np.zeros((n, 1 << k))
    for g, w in zip(grids, weights, strict=True):
        if w > 0:
            values += (w * g.scale) * g.values.reshape(-1)[index]
    # Corner c has bit j set when it is the upper end of axis j; in C order the most
    # significant bit comes first, so axis j is dimension k - j of ``c``.
    c = values.reshape((n,) + (2,) * k)
    for j in range(k):
        dim = k - j
        v0 = np.expand_dims(np.take(c, 0, axis=dim), -1)
        v1 = np.expand_dims(np.take(c, 1, axis=dim), -1)
        f = fr[:, j, :].reshape((n,) + (1,) * (k - 1) + (3,))
        c = np.moveaxis(v0 + f * (v1 - v0), -1, dim)
    corners = c[(slice(None),) + (slice(None, None, 2),) * k].reshape(n, -1)
    centre: FloatArray = c[(slice(None),) + (1,) * k]
    return corners.max(axis=1), centre


def cell_max(values: NDArray[Any]) -> NDArray[Any]:
    """Per grid cell, the largest of its corner values (the interpolant's maximum on it)."""
    m = values
    for axis in range(values.ndim):
        n = m.shape[axis]
        m = np.maximum(m.take(range(n - 1), axis=axis), m.take(range(1, n), axis=axis))
    return m


def max_pyramid(cells: NDArray[Any], fill: float) -> list[NDArray[Any]]:
    """Level 0: ``cells``; level k + 1: maxima over blocks of 2 along every axis of level k
    (an odd axis's last block holds one cell, and ``fill``), until a single block remains."""
    levels = [cells]
    while max(levels[-1].shape) > 1:
        m = levels[-1]
        for axis, n in enumerate(m.shape):
            if n == 1:  # a block of the cell and ``fill``
                m = np.maximum(m, fill)
                continue
            # Pairs by strided views, the odd axis's last cell with ``fill``: what padding
            # and a reshape give, without the padded copy (most of the time on small grids).
            pairs = np.maximum(
                m[(slice(None),) * axis + (slice(0, n - 1, 2),)],
                m[(slice(None),) * axis + (slice(1, n, 2),)],
            )
            if n % 2:
                last = np.maximum(m[(slice(None),) * axis + (slice(n - 1, n),)], fill)
                pairs = np.concatenate([pairs, last], axis=axis)
            m = pairs
        levels.append(m)
    return levels


def signed_distance(
    values: NDArray[np.floating],
    threshold: float,
    steps_sigma: tuple[float, ...],
    max_inside: float = math.inf,
    max_outside: float = math.inf,
    only: NDArray[np.bool_] | None = None,
) -> NDArray[np.float32]:
    """Signed distance (sigmas) of each grid point to the level set ``values = threshold``.

    Positive where ``values >= threshold``. The level set is sampled where it crosses the
    grid's edges, each crossing placed by linear interpolation of ``values`` along its edge;
    every grid point gets the distance to its nearest crossing, exactly: a separable
    transform (`kernels.crossing_sq_distance`), the distances a k-d tree over the crossings
    gives (the tests compare the two) in a tenth of its time on J_T's grids. Distances are
    resolved below the grid step (a disc of radius 20 steps comes out within a quarter of a
    step; the nearest-grid-point distance of an exact transform is off by up to a step).
    Beyond ``max_inside`` / ``max_outside`` the result is clipped to those values.
    ``only``: the grid points whose distances are wanted; the others get those clipped
    values, with their sign.
    """
    inside = values >= threshold
    far = float(np.sqrt(np.sum((np.array(values.shape) * np.array(steps_sigma)) ** 2)))
    out = np.empty(values.shape, dtype=np.float32)
    if inside.all() or not inside.any():
        out[...] = min(far, max_inside) if inside.all() else -min(far, max_outside)
        return out
    v = np.ascontiguousarray(values, dtype=np.float64) - threshold
    steps = np.asarray(steps_sigma, dtype=float)
    shape = np.array(v.shape, dtype=np.intp)
    dist = np.sqrt(kernels.crossing_sq_distance(v.reshape(-1), shape, steps))
    flat_inside = inside.ravel()
    flat = out.reshape(-1)
    wanted = np.ones(flat.shape, dtype=bool) if only is None else only.ravel()
    for side, mask, limit in ((1.0, flat_inside, max_inside), (-1.0, ~flat_inside, max_outside)):
        cap = limit if math.isfinite(limit) else far
        flat[mask & ~wanted] = side * cap
        mask = mask & wanted
        flat[mask] = side * np.minimum(dist[mask], cap)
    return out
