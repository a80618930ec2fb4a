"""J_T, the terrain set: the jump parameters whose take-off, landing and crossing are clear.

A jump crosses one edge at one crossing point; in the crossing's jump frame (origin at the
point, +x along the edge normal out of the take-off surface, `JumpFrame`) the take-off CoM is
(-d_i, 0) at yaw psi_i and the landing CoM (+d_f, 0) at yaw psi_f, and h_obs is the landing
surface's height minus the take-off surface's. Three conditions make a jump collision-free:

- **take-off** (d_i, psi_i): the standing footprint (`ROBOT_FOOTPRINT_HALF_M`, the 0.44 m x
  0.27 m rectangle about the CoM that covers the trunk and the stance feet) grown by
  ``margin_m`` (default 2 cm) lies on cells of the take-off surface;
- **landing** (d_f, psi_f): the grown footprint lies on cells of the landing surface, at
  d_f and everywhere up to ``landing_slide_m`` further along the jump: the landing
  controller absorbs the impact but does not brake, so the robot comes to rest past d_f
  (a median 13.5 cm in the seed-0 dataset, 2 to 13 cm in the executed runs of the demo
  course; a wall behind the landing spot was the commonest failure there). The default is
  smaller than the median, a compromise with landing spots only 0.46 m deep (docs/EXECUTION.md);
- **sweep** (psi_i, psi_f): when the CoM passes over the edge the body overhangs both sides,
  turned somewhere between psi_i and psi_f; the grown footprint centred on the crossing point
  must be clear of everything taller than the landing surface (a wall beside the landing
  spot, the side of a nook) at **every** yaw in between. The landing surface's own cells
  are never in the way (on a scanned map they lie up to its ``height_tol_m`` off its
  height). The flight before and after the crossing lies over the two surfaces the take-off
  and landing checks cleared.

Each condition is a clearance in metres (how far the grown footprint stays inside the
allowed cells) sampled on a grid of its two parameters, then turned into a signed distance
in sigmas of process noise (`grid.signed_distance`). The clearance of a footprint is the
smallest signed distance to a disallowed cell over points sampled across the rectangle every
3 cm or less, minus the sampling's covering radius, so a sample grid can never step over a
disallowed cell. J_T is the product of the three sets with the box of parameter ranges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from omnijump.errors import InvalidInputError
from omnijump.geometry import FloatArray, JumpFrame
from omnijump.robust import kernels
from omnijump.robust.grid import Axis, Grid, NoiseScale, signed_distance
from omnijump.robust.reuse import digest
from omnijump.terrain.scene_file import ROBOT_FOOTPRINT_HALF_M, STEP_TOLERANCE_M
from omnijump.terrain.surfaces import Edge, Terrain

DEFAULT_MARGIN_M = 0.02
DEFAULT_LANDING_SLIDE_M = 0.075
SAMPLE_SPACING_M = 0.03
CROSSING_TOLERANCE_M = 0.10  # how far off the edge a requested crossing point may lie


@dataclass(frozen=True)
class Crossing:
    """Where a jump crosses an edge: the edge, the fraction along it and the jump frame there
    (which holds the crossing point and both surface heights)."""

    edge_index: int
    edge: Edge
    at: float  # fraction along the edge, 0 at its start
    frame: JumpFrame

    @property
    def h_obs_m(self) -> float:
        return self.frame.h_obs_m

    @property
    def point_world_m(self) -> tuple[float, float]:
        return self.frame.origin_world_m


def crossing_on_edge(
    terrain: Terrain, edge_index: int, point_world_m: tuple[float, float] | None = None
) -> Crossing:
    """The crossing of edge ``edge_index`` nearest ``point_world_m`` (default: its middle)."""
    if not (0 <= edge_index < len(terrain.edges)):
        raise InvalidInputError("edge", edge_index, f"an edge index in 0..{len(terrain.edges) - 1}")
    edge = terrain.edges[edge_index]
    if edge.to_surface is None:
        raise InvalidInputError(
            "edge", edge_index, "an edge between two surfaces (this one is a wall)"
        )
    p0 = np.asarray(edge.start_world_m)
    p1 = np.asarray(edge.end_world_m)
    if point_world_m is None:
        at = 0.5
    else:
        p = np.asarray(point_world_m, dtype=float)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise InvalidInputError("crossing", point_world_m, "two finite numbers x,y")
        seg = p1 - p0
        t = float(np.clip((p - p0) @ seg / max(float(seg @ seg), 1e-12), 0.0, 1.0))
        off = float(np.linalg.norm(p0 + t * seg - p))
        if off > CROSSING_TOLERANCE_M:
            raise InvalidInputError(
                "crossing",
                tuple(point_world_m),
                f"a point within {CROSSING_TOLERANCE_M} m of edge {edge_index} "
                f"({_fmt(edge.start_world_m)} to {_fmt(edge.end_world_m)}); it is {off:.2f} m off",
            )
        at = t
    return Crossing(edge_index, edge, at, terrain.jump_frame(edge, at))


def _fmt(p: tuple[float, float]) -> str:
    return f"({p[0]:.2f}, {p[1]:.2f})"


def footprint_samples(margin_m: float, interior: bool = True) -> tuple[FloatArray, float]:
    """Points across the grown footprint (body frame) and the radius they cover.

    ``interior=False``: the rectangle's outline only. That suffices where no disallowed
    region lies wholly inside the allowed one (no islands): a footprint whose outline lies
    in the allowed region then encloses only allowed cells.
    """
    hx, hy = ROBOT_FOOTPRINT_HALF_M
    hx += margin_m
    hy += margin_m
    nx = math.ceil(2 * hx / SAMPLE_SPACING_M) + 1
    ny = math.ceil(2 * hy / SAMPLE_SPACING_M) + 1
    u, v = np.meshgrid(np.linspace(-hx, hx, nx), np.linspace(-hy, hy, ny), indexing="ij")
    keep = np.ones(u.shape, dtype=bool)
    if not interior:
        keep[1:-1, 1:-1] = False
        # On the outline a sample covers half a spacing along it.
        cover = 0.5 * max(2 * hx / (nx - 1), 2 * hy / (ny - 1))
    else:
        cover = 0.5 * math.hypot(2 * hx / (nx - 1), 2 * hy / (ny - 1))
    return np.column_stack([u[keep], v[keep]]), cover


def has_islands(allowed: NDArray[np.bool_]) -> bool:
    """Whether some disallowed region is enclosed by allowed cells (touches no border)."""
    labels, n = ndimage.label(~allowed)
    if n == 0:
        return False
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    return bool(n > np.count_nonzero(border > 0))


def bilinear(values: FloatArray, tx: FloatArray, ty: FloatArray) -> FloatArray:
    """``values`` (rows y, columns x) bilinearly interpolated at fractional cell indices
    (``tx`` columns, ``ty`` rows); beyond the grid, the value at its border."""
    ny, nx = values.shape
    tx = np.clip(tx, 0.0, nx - 1.0)
    ty = np.clip(ty, 0.0, ny - 1.0)
    j = np.minimum(tx.astype(np.intp), nx - 2)
    i = np.minimum(ty.astype(np.intp), ny - 2)
    fx = tx - j
    fy = ty - i
    v = values
    out: FloatArray = (1 - fy) * ((1 - fx) * v[i, j] + fx * v[i, j + 1]) + fy * (
        (1 - fx) * v[i + 1, j] + fx * v[i + 1, j + 1]
    )
    return out


@dataclass(frozen=True)
class ClearanceMap:
    """Signed distance (m) to the nearest disallowed cell, on a window of the height map."""

    values_m: NDArray[np.float64]  # rows y, columns x, at cell centres
    x0_m: float  # centre of column 0 (of the grid the window was cut from)
    y0_m: float  # centre of row 0
    res_m: float
    col0: int = 0  # the window's first column and row in that grid (0: the whole grid)
    row0: int = 0

    @classmethod
    def from_mask(
        cls,
        allowed: NDArray[np.bool_],
        x0_m: float,
        y0_m: float,
        res_m: float,
        col0: int = 0,
        row0: int = 0,
    ) -> ClearanceMap:
        if allowed.all():
            values = np.full(allowed.shape, 10.0)
        elif not allowed.any():
            values = np.full(allowed.shape, -10.0)
        else:
            # Centre-to-centre distances by the exact transform, the boundary between cells
            # half a cell closer (`kernels.clearance_values`: the values the scipy transform
            # gives, to the bit, in a fraction of its time on these small grids).
            allowed = np.ascontiguousarray(allowed, dtype=np.bool_)
            values = kernels.clearance_values(allowed, float(res_m))
        return cls(values, x0_m, y0_m, res_m, col0, row0)

    def __call__(self, x_m: FloatArray, y_m: FloatArray) -> FloatArray:
        """Bilinear interpolation; beyond the window, the value at its border. (The
        window's offset is an integer subtracted after the division: the interpolation
        weights are those of the whole grid's, to the bit.)"""
        return bilinear(
            self.values_m,
            (x_m - self.x0_m) / self.res_m - self.col0,
            (y_m - self.y0_m) / self.res_m - self.row0,
        )

    def footprint_clearance(
        self, poses: FloatArray, samples: FloatArray, cover_m: float
    ) -> FloatArray:
        """Clearance (m) of the footprint at each pose (n, 3): >= 0 means it fits."""
        poses = np.asarray(poses, dtype=np.float64)
        # The compiled loop (`kernels.footprint_min`) does `__call__`'s arithmetic on every
        # sample of every pose without the (poses x samples) temporaries.
        least = kernels.footprint_min(
            np.ascontiguousarray(self.values_m, dtype=np.float64),
            np.ascontiguousarray(poses[:, 0]),
            np.ascontiguousarray(poses[:, 1]),
            np.cos(poses[:, 2]),
            np.sin(poses[:, 2]),
            np.ascontiguousarray(samples[:, 0], dtype=np.float64),
            np.ascontiguousarray(samples[:, 1], dtype=np.float64),
            float(self.x0_m),
            float(self.y0_m),
            float(self.res_m),
            float(self.col0),
            float(self.row0),
        )
        out: FloatArray = least - cover_m
        return out


def _window(
    terrain: Terrain, crossing: Crossing, radius_m: float
) -> tuple[slice, slice, NDArray[np.bool_]]:
    """Rows and columns of the map within ``radius_m`` of the crossing (a square window),
    padded where it leaves the map; the mask says which window cells are on the map."""
    hm = terrain.heightmap
    res = hm.resolution_m
    cx, cy = crossing.point_world_m
    ny, nx = hm.shape
    j0 = math.floor((cx - radius_m - hm.origin_m[0]) / res)
    i0 = math.floor((cy - radius_m - hm.origin_m[1]) / res)
    n = math.ceil(2 * radius_m / res) + 1
    rows = slice(i0, i0 + n)
    cols = slice(j0, j0 + n)
    ii = np.arange(i0, i0 + n)[:, None]
    jj = np.arange(j0, j0 + n)[None, :]
    on_map = (ii >= 0) & (ii < ny) & (jj >= 0) & (jj < nx)
    return rows, cols, on_map


def _crop(
    arr: NDArray[Any], rows: slice, cols: slice, on_map: NDArray[np.bool_], fill: float
) -> NDArray[Any]:
    ny, nx = arr.shape
    out = np.full(on_map.shape, fill, dtype=arr.dtype)
    ii = np.clip(np.arange(rows.start, rows.stop), 0, ny - 1)
    jj = np.clip(np.arange(cols.start, cols.stop), 0, nx - 1)
    out[...] = arr[np.ix_(ii, jj)]
    out[~on_map] = fill
    return out


def _window_masks(
    terrain: Terrain,
    crossing: Crossing,
    axes: tuple[Axis, Axis, Axis, Axis],
    margin_m: float,
    landing_slide_m: float,
) -> tuple[dict[str, NDArray[np.bool_]], float, float, float]:
    """The cells each condition of J_T allows, on the window of the map around the crossing
    that its footprints can reach, and the centre of the window's cell (0, 0)."""
    _, _, ax_df, _ = axes
    hm = terrain.heightmap
    res = hm.resolution_m
    full, _ = footprint_samples(margin_m)
    k = math.ceil(landing_slide_m / ax_df.step - 1e-9)  # d_f steps the landing slide covers
    reach = (
        max(axes[0].hi, ax_df.hi + k * ax_df.step)
        + float(np.max(np.hypot(full[:, 0], full[:, 1])))
        + 2 * res
    )
    rows, cols, on_map = _window(terrain, crossing, reach)
    labels = _crop(terrain.labels, rows, cols, on_map, -3)
    heights = _crop(hm.heights_m, rows, cols, on_map, np.inf)
    x0 = hm.origin_m[0] + (cols.start + 0.5) * res
    y0 = hm.origin_m[1] + (rows.start + 0.5) * res
    edge = crossing.edge
    masks = {
        "takeoff": labels == edge.from_surface,
        "landing": labels == edge.to_surface,
        # Over the edge the body is above the landing surface: anything taller is in the way
        # (but not the landing surface's own cells, which a scanned map gives some noise).
        "sweep": (heights <= crossing.frame.landing_height_m + STEP_TOLERANCE_M)
        | (labels == edge.to_surface),
    }
    return masks, x0, y0, res


def terrain_set_key(
    terrain: Terrain,
    crossing: Crossing,
    axes: tuple[Axis, Axis, Axis, Axis],
    noise: NoiseScale,
    margin_m: float = DEFAULT_MARGIN_M,
    landing_slide_m: float = DEFAULT_LANDING_SLIDE_M,
) -> bytes:
    """A digest of everything `build_terrain_set` reads: the three conditions' cells around
    the crossing (masks: no surface ids), where they lie, the jump frame and the
    parameters. Two crossings with one key have the same J_T (`robust.reuse`)."""
    masks, x0, y0, res = _window_masks(terrain, crossing, axes, margin_m, landing_slide_m)
    fr = crossing.frame
    frame = (*fr.origin_world_m, fr.yaw_rad, fr.takeoff_height_m, fr.landing_height_m)
    grid = tuple((a.name, a.lo, a.hi, a.n) for a in axes)
    return digest(
        masks["takeoff"], masks["landing"], masks["sweep"], (x0, y0, res), frame, grid,
        (noise.sigma_d_m, noise.sigma_yaw_rad, margin_m, landing_slide_m),
    )  # fmt: skip


@dataclass(frozen=True)
class TerrainSet:
    """J_T of one crossing: three signed-distance grids (sigmas) and the parameter box."""

    crossing: Crossing
    takeoff: Grid  # over (d_i, psi_i): dims (0, 1)
    landing: Grid  # over (d_f, psi_f): dims (2, 3)
    sweep: Grid  # over (psi_i, psi_f): dims (1, 3)
    margin_m: float
    noise: NoiseScale
    landing_slide_m: float

    @property
    def terms(self) -> tuple[Grid, ...]:
        return (self.takeoff, self.landing, self.sweep)


def build_terrain_set(
    terrain: Terrain,
    crossing: Crossing,
    axes: tuple[Axis, Axis, Axis, Axis],
    noise: NoiseScale | None = None,
    margin_m: float = DEFAULT_MARGIN_M,
    landing_slide_m: float = DEFAULT_LANDING_SLIDE_M,
) -> TerrainSet:
    """J_T on ``axes`` (d_i, psi_i, d_f, psi_f), in the grids' parameter units."""
    noise = noise or NoiseScale()
    if not (math.isfinite(margin_m) and 0.0 <= margin_m <= 0.2):
        raise InvalidInputError("margin_m", margin_m, "a footprint margin in [0, 0.2] m")
    if not (math.isfinite(landing_slide_m) and 0.0 <= landing_slide_m <= 0.3):
        raise InvalidInputError(
            "landing_slide_m", landing_slide_m, "a landing slide allowance in [0, 0.3] m"
        )
    ax_di, ax_pi, ax_df, ax_pf = axes
    full, full_cover = footprint_samples(margin_m)
    outline, outline_cover = footprint_samples(margin_m, interior=False)
    k = math.ceil(landing_slide_m / ax_df.step - 1e-9)  # d_f steps the landing slide covers
    masks, x0, y0, res = _window_masks(terrain, crossing, axes, margin_m, landing_slide_m)
    maps = {k: ClearanceMap.from_mask(m, x0, y0, res) for k, m in masks.items()}
    pts = {
        k: (full, full_cover) if has_islands(m) else (outline, outline_cover)
        for k, m in masks.items()
    }
    fr = crossing.frame
    c, s = fr.normal_world
    ox, oy = fr.origin_world_m

    def side(d_points: FloatArray, yaw_axis: Axis, sign: float, which: str) -> NDArray[np.float64]:
        d, psi = np.meshgrid(d_points, yaw_axis.points(), indexing="ij")
        poses = np.column_stack(
            [ox + sign * d.ravel() * c, oy + sign * d.ravel() * s, fr.yaw_rad + psi.ravel()]
        )
        return maps[which].footprint_clearance(poses, *pts[which]).reshape(d.shape)

    takeoff_c = side(ax_di.points(), ax_pi, -1.0, "takeoff")
    # The landing slide: the axis continued by k steps past its end (k steps cover the slide,
    # rounded up), then for each d_f the least clearance over it and the k points beyond.
    d_slid = ax_df.lo + ax_df.step * np.arange(ax_df.n + k, dtype=np.float64)
    landing_c = side(d_slid, ax_pf, +1.0, "landing")
    landing_c = np.min([landing_c[j : j + ax_df.n] for j in range(k + 1)], axis=0)
    # The sweep: the clearance at the crossing point for each yaw on a grid holding both
    # yaw axes' points, then the least clearance over every yaw between psi_i and psi_f.
    step = min(ax_pi.step, ax_pf.step)
    lo = min(ax_pi.lo, ax_pf.lo)
    hi = max(ax_pi.hi, ax_pf.hi)
    yaws = np.arange(lo, hi + 0.5 * step, step)
    at_edge = np.column_stack([np.full(len(yaws), ox), np.full(len(yaws), oy), fr.yaw_rad + yaws])
    g = maps["sweep"].footprint_clearance(at_edge, *pts["sweep"])
    ki = np.clip(np.rint((ax_pi.points() - lo) / step).astype(int), 0, len(yaws) - 1)
    kf = np.clip(np.rint((ax_pf.points() - lo) / step).astype(int), 0, len(yaws) - 1)
    sweep_c = np.empty((ax_pi.n, ax_pf.n))
    for a, k in enumerate(ki):
        right = np.minimum.accumulate(g[k:])  # min over yaws k..k+j
        left = np.minimum.accumulate(g[k::-1])  # min over yaws k-j..k
        sweep_c[a] = np.where(
            kf >= k,
            right[np.clip(kf - k, 0, len(right) - 1)],
            left[np.clip(k - kf, 0, len(left) - 1)],
        )

    def grid(vals: NDArray[np.float64], ax: tuple[Axis, Axis], dims: tuple[int, int]) -> Grid:
        steps = tuple(a.step / noise.sigma(a.name) for a in ax)
        return Grid(ax, dims, signed_distance(vals, 0.0, steps).astype(np.float64))

    return TerrainSet(
        crossing=crossing,
        takeoff=grid(takeoff_c, (ax_di, ax_pi), (0, 1)),
        landing=grid(landing_c, (ax_df, ax_pf), (2, 3)),
        sweep=grid(sweep_c, (ax_pi, ax_pf), (1, 3)),
        margin_m=margin_m,
        noise=noise,
        landing_slide_m=landing_slide_m,
    )
