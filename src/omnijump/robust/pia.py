"""J_FA = J_P ∩ J_T at one crossing, and its pole of inaccessibility (paper Sections IV-C, VI-D).

For a point inside both sets, the distance to the boundary of the intersection is the
smallest of the distances to the boundaries of the parts: the signed distance of J_FA is
``F(x) = min(P(x), T_takeoff(d_i, psi_i), T_landing(d_f, psi_f), T_sweep(psi_i, psi_f),
B(x))`` with P the classifier's field at this h_obs (`physical`), the T terms the terrain's
(`terrain_set`) and B the distance to the faces of the parameter box the classifier was
trained on. Everything is in sigmas of process noise, so max F = gamma is the number of
sigmas of tracking error the best jump tolerates.

`pia_search` finds max F by branch and bound, in the manner of polylabel (Garcia-Castellanos
and Lombardo 2007) but with exact bounds instead of a Lipschitz estimate. Every term is a
piecewise-multilinear interpolant on a grid, and the maximum of such a function over a box is
known: over blocks of whole grid cells it is the largest corner value, read from a max
pyramid; within a cell it is at a corner of the box (`Grid.max_over_boxes`). The min of the
terms' maxima bounds F over the box from above; F at the box's centre bounds max F from
below. Boxes whose bound cannot beat the best value by more than the tolerance are dropped,
the others split (blocks into 16; boxes inside a cell in two, across the longest side among the
axes of the parts whose maximum over the box is not yet close to their value at its centre),
until none is left. The result is then within the
tolerance of the global maximum of F (the tests compare it with a dense grid).

If no box can reach zero margin, J_FA is empty (to within the tolerance: a set whose best
point clears the boundary by less than the tolerance counts as empty).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from omnijump.errors import InvalidInputError
from omnijump.geometry import FloatArray
from omnijump.jump.params import JumpParams
from omnijump.robust import kernels
from omnijump.robust.grid import Axis, Grid, NoiseScale
from omnijump.robust.physical import PhysicalSlice
from omnijump.robust.terrain_set import TerrainSet

DEFAULT_TOLERANCE_SIGMA = 0.1  # 3 mm or 0.5 deg: below the fields' own accuracy (~0.2 sigma)
_MAX_SUBCELL_SPLITS = 160  # 40 halvings per axis
# Pattern-search moves: along each axis, along each diagonal of the 4-cube, and 40 fixed
# random directions: at a kink of the min of several parts the ascent runs along a ridge
# that no axis or diagonal may follow.
_RANDOM = np.random.default_rng(20071).normal(size=(40, 4))
_DIRECTIONS = np.concatenate(
    [
        np.vstack([np.eye(4), -np.eye(4)]),
        0.5 * np.array(np.meshgrid(*[[-1.0, 1.0]] * 4, indexing="ij")).reshape(4, -1).T,
        _RANDOM / np.linalg.norm(_RANDOM, axis=1, keepdims=True),
    ]
)


@dataclass(frozen=True)
class FeasibleActionSet:
    """J_FA at one crossing; either part may be left out (J_T alone, J_P alone)."""

    axes: tuple[Axis, Axis, Axis, Axis]  # the block structure: the classifier field's grid
    h_obs_m: float
    physical: PhysicalSlice | None
    terrain: TerrainSet | None
    box_lo: FloatArray  # parameter ranges of the free parameters
    box_hi: FloatArray
    noise: NoiseScale
    _terrain_pyramids: list[tuple[Grid, int, kernels.PackedPyramid]] = field(
        default_factory=list, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if self.physical is not None and self.physical.axes != self.axes:
            raise InvalidInputError("physical", "axes", "the same grid as the set's axes")
        if self.terrain is not None:
            for g in self.terrain.terms:
                offsets = set()
                for ax, d in zip(g.axes, g.dims, strict=True):
                    base = self.axes[d]
                    ratio = (ax.n - 1) / (base.n - 1)
                    if not (ratio in (1.0, 2.0) and ax.lo == base.lo and ax.hi == base.hi):
                        raise InvalidInputError(
                            f"terrain grid axis {ax.name}",
                            (ax.lo, ax.hi, ax.n),
                            f"the grid ({base.lo}, {base.hi}, {base.n}) or one twice as fine",
                        )
                    offsets.add(int(ratio) - 1)
                if len(offsets) != 1:
                    raise InvalidInputError("terrain grid", g.dims, "one refinement on both axes")
                # Level k of the classifier's blocks is level k + 1 of a twice finer grid.
                self._terrain_pyramids.append((g, offsets.pop(), kernels.terrain_pyramid(g.values)))
        object.__setattr__(self, "_packed", self._pack())
        object.__setattr__(self, "_packed_blocks", self._pack_blocks())
        axis_arrays = tuple(
            np.array([getattr(a, k) for a in self.axes]) for k in ("lo", "step", "hi")
        )
        object.__setattr__(self, "_axis_arrays", axis_arrays)

    def _pack(self) -> kernels.PackedSet:
        """The set as the compiled kernels read it (`kernels.pack_set`)."""
        physical = None
        if self.physical is not None:
            (g0, g1), (w0, w1) = self.physical.grids, self.physical.weights
            if g1.scale != g0.scale or g1.values.shape != g0.values.shape:
                raise InvalidInputError("physical", "grids", "two slices on one grid and scale")
            lo, step, top, top_cell, _, _, strides = g0._layout  # type: ignore[attr-defined]
            v0, v1 = np.ascontiguousarray(g0.values), np.ascontiguousarray(g1.values)
            strides = np.array(v0.strides, dtype=np.intp) // v0.itemsize
            physical = (v0, v1, (w0, w1, g0.scale), (lo, step, top, top_cell, strides))
        terrain = []
        for g, offset, _ in self._terrain_pyramids:
            lo, step, top, top_cell, _, _, _ = g._layout  # type: ignore[attr-defined]
            values = np.ascontiguousarray(g.values, dtype=np.float64)
            strides = np.array(values.strides, dtype=np.intp) // values.itemsize
            terrain.append((values, g.dims, offset, (lo, step, top, top_cell, strides), g.scale))
        if len(terrain) > kernels.MAX_TERRAIN_GRIDS:
            raise InvalidInputError(
                "terrain", len(terrain), f"at most {kernels.MAX_TERRAIN_GRIDS} terrain grids"
            )
        box = (self.box_lo, self.box_hi, self.sigmas)
        return kernels.pack_set(box, physical, terrain)

    def _pack_blocks(self) -> tuple[Any, ...]:
        """The arguments of `kernels.block_bounds` after the level and the blocks: the
        grid's axes, the box, the classifier's pyramids and the terrain grids'."""
        axes = np.array([[getattr(a, k) for a in self.axes] for k in ("lo", "step", "hi")])
        box = np.array([self.box_lo, self.box_hi, self.sigmas], dtype=np.float64)
        none = kernels.pack_pyramid([np.zeros((1, 1, 1, 1), dtype=np.int8)])
        p0 = p1 = none
        weights = np.zeros(4)
        if self.physical is not None:
            p0, p1 = self.physical.packed_pyramids()
            (w0, w1), scale = self.physical.weights, self.physical.grids[0].scale
            weights = np.array([w0, w1, scale, 1.0])
        packed = [pyr for _, _, pyr in self._terrain_pyramids]
        rows = np.zeros((len(packed), 7), dtype=np.intp)  # first row, levels, offset, axes, dims
        first = 0
        for k, ((g, offset, _), pk) in enumerate(zip(self._terrain_pyramids, packed, strict=True)):
            rows[k, :4] = (first, len(pk.starts), offset, len(g.dims))
            rows[k, 4 : 4 + len(g.dims)] = g.dims
            first += len(pk.starts)
        at = np.cumsum([0] + [len(pk.values) for pk in packed])[:-1]
        t_values = (
            np.concatenate([pk.values.astype(np.float64) for pk in packed])
            if packed
            else np.zeros(1)
        )
        t_starts = (
            np.concatenate([pk.starts + a for pk, a in zip(packed, at, strict=True)])
            if packed
            else np.zeros(1, dtype=np.intp)
        ).astype(np.intp)
        t_shapes = (
            np.concatenate([pk.shapes for pk in packed]) if packed else np.ones((1, 4), np.intp)
        ).astype(np.intp)
        return (
            axes, box, weights, p0.values, p1.values, p0.starts, p0.shapes, t_values, t_starts,
            t_shapes, rows,
        )  # fmt: skip

    @property
    def sigmas(self) -> FloatArray:
        return self.noise.sigmas()

    def parts(self, x: FloatArray) -> dict[str, FloatArray]:
        """Each part's signed distance (sigmas) at points ``x`` (n, 4)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        out: dict[str, FloatArray] = {"box": box_distance(x, self.box_lo, self.box_hi, self.sigmas)}
        if self.physical is not None:
            out["physical"] = self.physical(x)
        if self.terrain is not None:
            for name, g in self.terrain.named_terms.items():
                out[name] = g(x)
        return out

    def value(self, x: FloatArray) -> FloatArray:
        """Signed distance (sigmas) of points (n, 4) to the boundary of the set: the least
        of `parts` (compiled, `kernels.set_value`)."""
        x = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=np.float64)))
        packed: kernels.PackedSet = self._packed  # type: ignore[attr-defined]
        out: FloatArray = kernels.set_value(*packed, x)
        return out

    def margin_of(self, params: JumpParams) -> float:
        """One jump's signed distance (sigmas) to the boundary of the set (`value` at its
        free parameters; its h_obs is the set's)."""
        p = params
        return float(self.value(np.array([[p.d_i_m, p.psi_i_rad, p.d_f_m, p.psi_f_rad]]))[0])

    # ------------------------------------------------------------ bounds
    def _box_max(self, lo: FloatArray, hi: FloatArray) -> FloatArray:
        """Exact maximum of the box term over boxes: it is a min of per-axis functions."""
        blo, bhi = self.box_lo, self.box_hi
        mid = 0.5 * (blo + bhi)
        f_lo = np.minimum(lo - blo, bhi - lo)
        f_hi = np.minimum(hi - blo, bhi - hi)
        per_axis = np.where((lo <= mid) & (mid <= hi), 0.5 * (bhi - blo), np.maximum(f_lo, f_hi))
        return np.asarray(np.min(per_axis / self.sigmas, axis=1))

    def block_bounds(
        self, level: int, blocks: NDArray[np.intp]
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """`block_bound` and `block_extent` in one compiled loop (`kernels.block_bounds`):
        the same values."""
        out: tuple[FloatArray, FloatArray, FloatArray] = kernels.block_bounds(
            level,
            np.ascontiguousarray(blocks, dtype=np.intp),
            *self._packed_blocks,  # type: ignore[attr-defined]
        )
        return out

    def block_bound(self, level: int, blocks: NDArray[np.intp]) -> FloatArray:
        """Upper bound of F over blocks (n, 4) of 2^level classifier-grid cells per axis
        (the numpy form of `block_bounds`)."""
        lo, hi = self.block_extent(level, blocks)
        bound = self._box_max(lo, hi)
        if self.physical is not None:
            np.minimum(bound, self.physical.block_max(level, tuple(blocks.T)), out=bound)
        for g, offset, packed in self._terrain_pyramids:
            # Past its top level a pyramid's single block holds the maximum of everything.
            pyr = unpack_pyramid(packed, len(g.dims))
            lvl = pyr[min(level + offset, len(pyr) - 1)]
            index = tuple(np.minimum(blocks[:, d], lvl.shape[e] - 1) for e, d in enumerate(g.dims))
            np.minimum(bound, lvl[index], out=bound)
        return bound

    def box_bound(
        self, lo: FloatArray, hi: FloatArray, tolerance: float
    ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """Upper bound of F over boxes within one classifier-grid cell along each axis, F at
        their centres, and per box the axes worth splitting (n, 4): those of the parts whose
        maximum over the box still exceeds their value at its centre by more than a quarter
        of the tolerance (splitting elsewhere cannot close the gap).

        Per part the bound is exact: the box term is a min of per-axis functions; the
        classifier's field and the terrain grids on its grid are multilinear in the cell
        and peak at a corner of the box (`grid.cell_box_max_and_centre`); terrain grids twice
        as fine peak at a corner or on the grid line inside (`Grid.max_over_boxes`). The
        loop over boxes is compiled (`kernels.box_bound`)."""
        lo = np.ascontiguousarray(lo, dtype=np.float64)
        hi = np.ascontiguousarray(hi, dtype=np.float64)
        packed: kernels.PackedSet = self._packed  # type: ignore[attr-defined]
        bound, centre, useful = kernels.box_bound(*packed, lo, hi, float(tolerance))
        return bound, centre, useful

    def block_extent(self, level: int, blocks: NDArray[np.intp]) -> tuple[FloatArray, FloatArray]:
        size = 1 << level
        ax_lo, ax_step, ax_hi = self._axis_arrays  # type: ignore[attr-defined]
        lo: FloatArray = ax_lo + blocks * size * ax_step
        hi: FloatArray = np.minimum(ax_lo + (blocks + 1) * size * ax_step, ax_hi)
        return lo, hi

    def cells_of(self, x: FloatArray) -> NDArray[np.intp]:
        """Index of the classifier-grid cell holding each coordinate of ``x`` (4,)."""
        return np.array(
            [
                min(max(math.floor((x[k] - ax.lo) / ax.step), 0), ax.n - 2)
                for k, ax in enumerate(self.axes)
            ]
        )


def box_distance(x: FloatArray, lo: FloatArray, hi: FloatArray, sigmas: FloatArray) -> FloatArray:
    """Signed distance (sigmas) of points (n, k) to the faces of the box [lo, hi]."""
    return np.asarray(np.min(np.minimum(x - lo, hi - x) / sigmas, axis=1))


@dataclass(frozen=True)
class PiaResult:
    """The pole of inaccessibility of a set over a domain, or the finding that it is empty."""

    x: FloatArray | None  # (d_i, psi_i, d_f, psi_f), None when empty
    gamma_sigma: float  # F at x: its distance to the boundary (negative: outside)
    upper_bound_sigma: float  # proven: no point of the domain has F above this
    tolerance_sigma: float
    empty: bool
    boxes: int  # bounds evaluated
    time_s: float

    @property
    def gap_sigma(self) -> float:
        return self.upper_bound_sigma - self.gamma_sigma

    def to_dict(self) -> dict[str, Any]:
        return {
            "x": None if self.x is None else [round(float(v), 6) for v in self.x],
            "gamma_sigma": round(self.gamma_sigma, 4),
            "upper_bound_sigma": round(self.upper_bound_sigma, 4),
            "tolerance_sigma": self.tolerance_sigma,
            "empty": self.empty,
            "boxes": self.boxes,
            "time_s": round(self.time_s, 6),
        }


def unpack_pyramid(packed: kernels.PackedPyramid, ndim: int) -> list[NDArray[np.float64]]:
    """A packed pyramid's levels (views of it) on the grid's ``ndim`` axes."""
    out = []
    for start, shape in zip(packed.starts, packed.shapes, strict=True):
        size = int(np.prod(shape))
        out.append(packed.values[start : start + size].reshape(tuple(shape[:ndim])))
    return out


def pia_search(
    fa: FeasibleActionSet,
    domain_lo: FloatArray | None = None,
    domain_hi: FloatArray | None = None,
    tolerance_sigma: float = DEFAULT_TOLERANCE_SIGMA,
) -> PiaResult:
    """The point of the domain (default: the parameter box) furthest inside ``fa``.

    The domain may be degenerate along axes (lo == hi), e.g. psi_i = psi_f = 0 for
    sagittal jumps. See the module docstring for the method and its guarantee.
    """
    if not (math.isfinite(tolerance_sigma) and tolerance_sigma > 0):
        raise InvalidInputError("tolerance_sigma", tolerance_sigma, "a positive number")
    t0 = time.perf_counter()
    dlo = np.array(fa.box_lo if domain_lo is None else domain_lo, dtype=float)
    dhi = np.array(fa.box_hi if domain_hi is None else domain_hi, dtype=float)
    if dlo.shape != (4,) or dhi.shape != (4,) or np.any(dlo > dhi):
        raise InvalidInputError("domain", (dlo.tolist(), dhi.tolist()), "4 lows <= 4 highs")
    dlo = np.maximum(dlo, fa.box_lo)
    dhi = np.minimum(dhi, fa.box_hi)
    if np.any(dlo > dhi):  # the domain lies outside the parameter ranges: nothing to find
        return PiaResult(
            None, -math.inf, -math.inf, tolerance_sigma, True, 0, time.perf_counter() - t0
        )
    cell_lo, cell_hi = fa.cells_of(dlo), fa.cells_of(dhi)
    top = max(math.ceil(math.log2(max(ax.n - 1, 1))) for ax in fa.axes)
    best = -math.inf
    best_x = 0.5 * (dlo + dhi)
    pruned_max = -math.inf
    boxes = 0

    def consider(
        points: FloatArray, f: FloatArray | None = None, polish: int = 0, polish_window: float = 1.0
    ) -> None:
        """Raise the incumbent from these points, polishing the ``polish`` best of them:
        a better value to beat early lets far fewer boxes survive (the bounds stay exact)."""
        nonlocal best, best_x
        f = fa.value(points) if f is None else f
        if not len(f) or np.max(f) <= best - (polish_window if polish else 0.0):
            return  # nothing to polish and nothing better: the sort below would change nothing
        order = np.argsort(-f)[: max(polish, 1)]
        xs, fs = points[order], f[order]
        if polish and fs[0] > best - polish_window:
            xs, fs = _polish(fa, xs, fs, dlo, dhi, tolerance_sigma)
        i = int(np.argmax(fs))
        if fs[i] > best:
            best, best_x = float(fs[i]), xs[i].copy()

    def threshold() -> float:
        return max(best, 0.0) + tolerance_sigma

    # Blocks of 2^level cells, from one block down to single cells.
    ranges = [np.arange(cell_lo[k] >> top, (cell_hi[k] >> top) + 1) for k in range(4)]
    blocks = np.stack(np.meshgrid(*ranges, indexing="ij"), axis=-1).reshape(-1, 4)
    for level in range(top, -1, -1):
        bound, lo, hi = fa.block_bounds(level, blocks)
        consider(np.clip(0.5 * (lo + hi), dlo, dhi), polish=4 if level <= 1 else 0)
        boxes += len(blocks)
        keep = bound > threshold()
        if (~keep).any():
            pruned_max = max(pruned_max, float(bound[~keep].max()))
        blocks = blocks[keep]
        if not len(blocks):
            break
        if level > 0:
            blocks = _children(blocks, level - 1, cell_lo, cell_hi)
    # Within cells: boxes clipped to the domain, halved across their longest side (in
    # sigmas) until none can beat the best value found by more than the tolerance.
    if len(blocks):
        lo, hi = fa.block_extent(0, blocks)
        lo, hi = np.maximum(lo, dlo), np.minimum(hi, dhi)
        sigmas = np.asarray(fa.sigmas, dtype=np.float64)
        for _ in range(_MAX_SUBCELL_SPLITS):
            bound, centre, binding = fa.box_bound(lo, hi, tolerance_sigma)
            # Inside cells, polish only a point that already beats the incumbent (where
            # none does, `consider` would change nothing: its points are not formed).
            if not np.max(centre) <= best:
                consider(0.5 * (lo + hi), centre, polish=1, polish_window=0.0)
            boxes += len(lo)
            # The boxes that may beat the incumbent, each halved across its longest side (in
            # sigmas) among the axes worth splitting, in one pass (`kernels.prune_and_halve`).
            lo, hi, pruned = kernels.prune_and_halve(
                lo, hi, bound, binding, float(threshold()), sigmas
            )
            pruned_max = max(pruned_max, float(pruned))
            if not len(lo):
                break
        else:  # the splits ran out (boxes far below the tolerance): what is left bounds the rest
            pruned_max = max(pruned_max, float(fa.box_bound(lo, hi, tolerance_sigma)[0].max()))
    upper = max(best, pruned_max)
    empty = best < 0.0
    return PiaResult(
        None if empty else best_x,
        best,
        upper,
        tolerance_sigma,
        empty,
        boxes,
        time.perf_counter() - t0,
    )


def _children(
    blocks: NDArray[np.intp], level: int, cell_lo: NDArray[np.intp], cell_hi: NDArray[np.intp]
) -> NDArray[np.intp]:
    """The 16 sub-blocks at ``level`` of each block, those overlapping the domain
    (`kernels.children`)."""
    out: NDArray[np.intp] = kernels.children(
        np.ascontiguousarray(blocks, dtype=np.intp),
        int(level),
        np.asarray(cell_lo, dtype=np.intp),
        np.asarray(cell_hi, dtype=np.intp),
    )
    return out


def _polish(
    fa: FeasibleActionSet,
    starts: FloatArray,
    values: FloatArray,
    dlo: FloatArray,
    dhi: FloatArray,
    tol: float,
) -> tuple[FloatArray, FloatArray]:
    """Pattern search (axis and diagonal moves) from several points at once, with steps
    halving from half a sigma down to the tolerance: better incumbents, cheaply."""
    x, f = kernels.polish(
        *fa._packed,  # type: ignore[attr-defined]
        np.ascontiguousarray(starts, dtype=np.float64),
        np.ascontiguousarray(values, dtype=np.float64),
        np.asarray(dlo, dtype=np.float64),
        np.asarray(dhi, dtype=np.float64),
        float(tol),
        _DIRECTIONS,
    )
    return x, f


def dense_grid_max(
    fa: FeasibleActionSet,
    points_per_axis: tuple[int, int, int, int] = (26, 81, 26, 89),
    domain_lo: FloatArray | None = None,
    domain_hi: FloatArray | None = None,
) -> tuple[float, FloatArray]:
    """Brute force: the largest F on a dense grid over the domain (the test oracle)."""
    dlo = np.array(fa.box_lo if domain_lo is None else domain_lo, dtype=float)
    dhi = np.array(fa.box_hi if domain_hi is None else domain_hi, dtype=float)
    axes = [
        np.linspace(a, b, n if b > a else 1)
        for a, b, n in zip(dlo, dhi, points_per_axis, strict=True)
    ]
    best, best_x = -math.inf, dlo
    # Slab by slab along d_i to keep memory small.
    for d_i in axes[0]:
        g = np.stack(np.meshgrid([d_i], *axes[1:], indexing="ij"), axis=-1).reshape(-1, 4)
        f = fa.value(g)
        i = int(np.argmax(f))
        if f[i] > best:
            best, best_x = float(f[i]), g[i]
    return best, best_x
