"""Point clouds: outlier removal, and height maps built from them (files: `cloud_files`).

A cloud is N x 3 points in the world frame (m), with the sensor's viewpoint when known.
From a cloud to a height map (`heightmap_from_cloud`):

1. Statistical outlier removal: a point whose mean distance to its ``k`` nearest neighbours
   exceeds the cloud's mean by ``std_ratio`` standard deviations is dropped (flying pixels).
   Judged on one point per 1 cm voxel, which its voxel-mates follow (for speed).
2. Each cell takes the **median** height of its points (robust to the noise left over).
3. Unobserved cells are filled. With a viewpoint, along the line of sight: a cell between
   two observed cells on that line takes the lower of the two. A sampling gap lies between
   cells of one surface (both equal); a shadow is cast by something taller onto something
   lower behind it, so the lower side is the right one. Cells with nothing observed beyond
   them take the floor (the 2nd percentile of observed heights); cells with nothing
   observed before them (the blind zone at the sensor) take the first observed cell
   beyond. Without a viewpoint: the nearest observed cell within ``fill_radius_m``, the
   floor beyond (shadows then leak by up to that radius).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from omnijump.errors import InvalidInputError
from omnijump.geometry import FloatArray
from omnijump.terrain.heightmap import (
    DEFAULT_RESOLUTION_M,
    HeightMap,
    check_resolution,
    grid_shape,
)
from omnijump.terrain.scene_file import MAX_COORD_M

MIN_POINTS = 10
MAX_POINTS = 50_000_000


@dataclass(frozen=True)
class PointCloud:
    """Points (N, 3) in the world frame, finite; the sensor's position if known."""

    points_world_m: FloatArray
    viewpoint_world_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.points_world_m)
        if p.ndim != 2 or p.shape[1] != 3 or not np.issubdtype(p.dtype, np.number):
            raise InvalidInputError("points_world_m", p.shape, "an N x 3 array of numbers")
        if not MIN_POINTS <= len(p) <= MAX_POINTS:
            raise InvalidInputError(
                "points_world_m", len(p), f"{MIN_POINTS} to {MAX_POINTS} points"
            )
        p = np.array(p, dtype=float)
        if not np.all(np.isfinite(p)):
            raise InvalidInputError("points_world_m", "non-finite values", "finite points only")
        far = np.flatnonzero(np.any(np.abs(p) > MAX_COORD_M, axis=1))
        if far.size:  # beyond a kilometre a position keeps too few digits below the cell size
            raise InvalidInputError(
                "points_world_m",
                f"row {far[0]}: {tuple(float(c) for c in p[far[0]])}",
                f"coordinates within +-{MAX_COORD_M:g} m (as in scene files)",
            )
        p.setflags(write=False)
        object.__setattr__(self, "points_world_m", p)
        if self.viewpoint_world_m is not None:
            v = tuple(float(c) for c in self.viewpoint_world_m)
            if len(v) != 3 or not all(math.isfinite(c) and abs(c) <= MAX_COORD_M for c in v):
                raise InvalidInputError(
                    "viewpoint_world_m",
                    self.viewpoint_world_m,
                    f"3 finite numbers within +-{MAX_COORD_M:g} m",
                )
            object.__setattr__(self, "viewpoint_world_m", v)

    def __len__(self) -> int:
        return len(self.points_world_m)


# ---------------------------------------------------------------------- filtering
def remove_outliers(
    points: FloatArray, k: int = 8, std_ratio: float = 2.5, voxel_m: float = 0.01
) -> NDArray[np.bool_]:
    """Mask of the points kept by statistical outlier removal (see the module docstring)."""
    if k < 1 or not math.isfinite(std_ratio) or std_ratio <= 0:
        raise InvalidInputError("outlier filter", (k, std_ratio), "k >= 1 and a positive std_ratio")
    if len(points) <= k:
        return np.ones(len(points), dtype=bool)
    # Near the sensor a cell holds thousands of points: judge one representative per
    # voxel (voxel_m, first point) and let its voxel-mates share the verdict. This keeps the
    # k-d tree to the number of occupied voxels, not of points (10x fewer in a scan here).
    v = np.floor((points - points.min(axis=0)) / voxel_m).astype(np.int64)
    if v.max() >= 1 << 21:  # 21 bits a coordinate: one int64 key, a 1-D sort
        across = float(np.max(points.max(axis=0) - points.min(axis=0)))
        raise InvalidInputError(
            "cloud",
            f"{across:.0f} m across",
            f"at most {(1 << 21) * voxel_m:.0f} m across (the outlier filter's "
            f"{voxel_m:g} m voxels)",
        )
    keys = (v[:, 0] << 42) | (v[:, 1] << 21) | v[:, 2]
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    reps = points[first]
    if len(reps) <= k:
        return np.ones(len(points), dtype=bool)
    dist, _ = cKDTree(reps).query(reps, k=k + 1, workers=-1)
    mean_d = dist[:, 1:].mean(axis=1)  # column 0 is the point itself
    keep_rep = mean_d <= mean_d.mean() + std_ratio * mean_d.std()
    return np.asarray(keep_rep[inverse.ravel()])


@dataclass(frozen=True)
class CloudGridding:
    """A height map built from a cloud, with what happened to the points on the way."""

    heightmap: HeightMap
    points_in: int
    points_outliers: int
    points_outside: int
    cells_observed: int
    fill_method: str  # "line_of_sight" or "nearest"
    floor_height_m: float


def heightmap_from_cloud(
    cloud: PointCloud,
    resolution_m: float = DEFAULT_RESOLUTION_M,
    bounds_m: tuple[tuple[float, float], tuple[float, float]] | None = None,
    outlier_k: int = 8,
    outlier_std_ratio: float = 2.5,
    fill_radius_m: float = 0.10,
) -> CloudGridding:
    """Filter, grid (median per cell) and fill a cloud into a height map (module docstring)."""
    res = check_resolution(resolution_m)
    pts = cloud.points_world_m
    keep = (
        remove_outliers(pts, outlier_k, outlier_std_ratio)
        if outlier_k > 0
        else np.ones(len(pts), bool)
    )
    kept = pts[keep]
    if bounds_m is None:
        lo = np.floor(kept[:, :2].min(axis=0) / res) * res
        hi = kept[:, :2].max(axis=0) + 1e-9
        bx, by = (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))
    else:
        bx, by = bounds_m
        if not (bx[0] < bx[1] and by[0] < by[1]):
            raise InvalidInputError("bounds_m", bounds_m, "x and y intervals with low < high")
    ny, nx = grid_shape(bx, by, res)
    origin = (bx[0], by[0])
    j = np.floor((kept[:, 0] - origin[0]) / res).astype(np.int64)
    i = np.floor((kept[:, 1] - origin[1]) / res).astype(np.int64)
    inside = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
    flat = (i * nx + j)[inside]
    z = kept[inside, 2]
    if len(z) < MIN_POINTS:
        raise InvalidInputError("cloud", len(z), f"at least {MIN_POINTS} points inside the map")
    order = np.lexsort((z, flat))
    fs, zs = flat[order], z[order]
    starts = np.flatnonzero(np.r_[True, fs[1:] != fs[:-1]])
    counts = np.diff(np.r_[starts, len(fs)])
    medians = 0.5 * (zs[starts + (counts - 1) // 2] + zs[starts + counts // 2])
    cells = np.full(ny * nx, np.nan)
    cells[fs[starts]] = medians
    heights = cells.reshape(ny, nx)
    observed = np.isfinite(heights)
    floor_m = float(np.percentile(heights[observed], 2))
    if cloud.viewpoint_world_m is not None:
        filled = _fill_line_of_sight(
            heights, observed, res, origin, cloud.viewpoint_world_m, floor_m
        )
        method = "line_of_sight"
    else:
        filled = _fill_nearest(heights, observed, res, fill_radius_m, floor_m)
        method = "nearest"
    return CloudGridding(
        heightmap=HeightMap(filled, res, origin, observed),
        points_in=len(pts),
        points_outliers=int(np.count_nonzero(~keep)),
        points_outside=int(np.count_nonzero(~inside)),
        cells_observed=int(np.count_nonzero(observed)),
        fill_method=method,
        floor_height_m=floor_m,
    )


def _fill_nearest(
    heights: FloatArray, observed: NDArray[np.bool_], res: float, radius_m: float, floor_m: float
) -> FloatArray:
    dist, (ii, jj) = ndimage.distance_transform_edt(~observed, return_indices=True)
    filled = heights[ii, jj]
    filled[dist * res > radius_m] = floor_m
    return np.asarray(filled)


def _march(
    observed: NDArray[np.bool_],
    heights: FloatArray,
    start_ij: tuple[NDArray[np.float64], NDArray[np.float64]],
    dir_ij: tuple[NDArray[np.float64], NDArray[np.float64]],
    limit_steps: NDArray[np.float64],
    step: float,
) -> FloatArray:
    """Height of the first observed cell along each ray (in cell units); NaN if none."""
    ny, nx = observed.shape
    out = np.full(len(start_ij[0]), np.nan)
    active = np.arange(len(out))
    k = 1
    while active.size:
        t = k * step
        fi = start_ij[0][active] + dir_ij[0][active] * t
        fj = start_ij[1][active] + dir_ij[1][active] * t
        i = np.floor(fi).astype(np.int64)
        j = np.floor(fj).astype(np.int64)
        on = (i >= 0) & (i < ny) & (j >= 0) & (j < nx) & (t <= limit_steps[active])
        hit = np.zeros(active.size, dtype=bool)
        hit[on] = observed[i[on], j[on]]
        out[active[hit]] = heights[i[hit], j[hit]]
        active = active[on & ~hit]
        k += 1
    return out


def _fill_line_of_sight(
    heights: FloatArray,
    observed: NDArray[np.bool_],
    res: float,
    origin: tuple[float, float],
    viewpoint: tuple[float, float, float],
    floor_m: float,
) -> FloatArray:
    filled = heights.copy()
    ui, uj = np.nonzero(~observed)
    if ui.size == 0:
        return filled
    # Work in cell units: centre of cell (i, j) is (i + 0.5, j + 0.5).
    ci, cj = ui.astype(float) + 0.5, uj.astype(float) + 0.5
    vi = (viewpoint[1] - origin[1]) / res
    vj = (viewpoint[0] - origin[0]) / res
    dist = np.asarray(np.hypot(ci - vi, cj - vj), dtype=float)
    safe = np.where(dist > 1e-9, dist, 1.0)
    di = np.asarray(np.where(dist > 1e-9, (ci - vi) / safe, 1.0), dtype=float)
    dj = np.asarray(np.where(dist > 1e-9, (cj - vj) / safe, 0.0), dtype=float)
    step = 0.7  # cell units: short enough to visit every cell the line crosses diagonally
    unlimited = np.full(ui.size, np.inf)
    near = _march(observed, heights, (ci, cj), (-di, -dj), dist, step)
    far = _march(observed, heights, (ci, cj), (di, dj), unlimited, step)
    value = np.where(np.isnan(near), far, np.fmin(near, far))
    value = np.where(np.isnan(far), floor_m, value)
    filled[ui, uj] = value
    return filled
