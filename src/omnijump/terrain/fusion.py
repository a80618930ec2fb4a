"""A map built as the robot moves: its depth scans fused into one world-frame height map.

Each scan (`omnijump.terrain.scan.Scanner.scan`, a cloud in the world frame placed by the
robot's pose) goes through the point-cloud stack's statistical outlier filter
(`pointcloud.remove_outliers`) and is thinned to one point per ``voxel_m`` voxel; the
kept points of every scan so far are rasterised together by the stack's gridding
(`pointcloud.heightmap_from_cloud`: the median height of each cell's points) over a fixed
grid (the area the robot maps). A cell with points is *observed*; a cell is *known* when it
is observed or lies in a sampling gap of one flat stretch: the observed mask closed by a disc
of radius at most ``gap_m`` (a surface seen at a grazing angle, a few centimetres below the
camera, is hit in rows up to ~0.2 m apart), where the observed heights within the disc agree
within ``level_m`` (with ``bracket_gaps``, only where observed cells also bracket the gap
cell on opposite sides along a row, a column or a diagonal: `_bracketed`). Each radius from
1 cell up is tried, so a small gap beside a wall is closed by a disc that does not reach
the wall (the ground cell before a face seen from afar
holds face points and no level height: a gap one cell from it is closed only by a disc of
1 cell); a gap at a step or beside a box, a shadow, stays unknown. Unknown cells keep the
gridding's nearest-neighbour fill as their height (what a jump over them assumes) and are
never part of a surface: `FusedMap.terrain` segments with ``known``
(`omnijump.terrain.segment.segment`), so no plan walks, stands or lands there.

Each voxel keeps the point measured nearest (the camera's range noise grows with the square
of the range: 2 cm at 1.9 m against 3 mm at 0.5 m), and a cell's height uses only the points
measured at most ``range_ratio`` times as far as its nearest (`_precise`): a face seen from
far away scatters its points a few centimetres into the cells before it, which a scan from
closer does not hit (they are air), so without this they would stay.

A cell beside a step's face also holds points of the face (a vertical column of points; at a
face on a cell border, the camera's noise puts half of them in the cell on the other side),
and their median is neither the ground nor the top. So each cell is split into 2 x 2
half-cell columns: in a cell whose points span more than ``level_m`` (a step within it), the
points of columns that span more than ``level_m`` themselves (a face) are left out of its
height, as long as one column of the cell is level (`_face_points`). The cell then takes the
height of its level part, the support surface a foot finds there. A cell with no level
column (all its points on a face), or whose level columns disagree (the foot of a face, seen
only a few centimetres up, looks level), is put on one side of its face (`_side_of_face`):
if its points' mean lies a quarter cell or more off the cell's centre, the face is on that
border; if the neighbour cell across it is higher than the cell's lowest point by more than
``level_m``, the cell is the ground before the face (the median of its points within
``level_m`` of its lowest), if lower than its highest point by as much, the solid behind the
face (the median of those within ``level_m`` of its highest). A cell with level columns
that this leaves undecided takes the level part nearest the median of its 8 neighbours
(`_nearest_to_around`: a camera's flying pixel, alone in a column, looks level too), and
one with none keeps its median. Either way a cell is classified by the side of the face its
centre is on, as a rasterised scene classifies it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from omnijump.errors import InvalidInputError
from omnijump.geometry import FloatArray
from omnijump.terrain.heightmap import (
    DEFAULT_RESOLUTION_M,
    BoolArray,
    HeightMap,
    check_resolution,
    grid_shape,
)
from omnijump.terrain.pointcloud import (
    MIN_POINTS,
    PointCloud,
    heightmap_from_cloud,
    remove_outliers,
)
from omnijump.terrain.scene_file import MAX_COORD_M
from omnijump.terrain.segment import SegmentConfig, segment
from omnijump.terrain.surfaces import Terrain


@dataclass(frozen=True)
class FusionConfig:
    """Cell size, the voxel each scan is thinned to, the widest sampling gap taken as known,
    the outlier filter's neighbours and threshold (`pointcloud.remove_outliers`), and how
    much farther than a cell's nearest measurement a point may be measured and still count."""

    resolution_m: float = DEFAULT_RESOLUTION_M
    voxel_m: float = 0.01
    gap_m: float = 0.10
    level_m: float = 0.03
    outlier_k: int = 8
    outlier_std_ratio: float = 2.5
    range_ratio: float = 2.0
    # A point above the terrain around it counts only with this many points at its level
    # near it, itself included (`_unsupported`); 0 keeps every point.
    min_support: int = 4
    # Close a gap only where observed cells bracket it (`_bracketed`): the shadow behind a
    # drop then stays unknown instead of growing the top into it (8 cm seen from 0.6 m).
    # Off by default: with it the demo course from scans has no plan from the start of seed 9
    # (its corridor known 7 mm too narrow), which reaches the goal without it
    # (docs/MISSION.md).
    bracket_gaps: bool = False

    def __post_init__(self) -> None:
        check_resolution(self.resolution_m)
        for name, lo, hi in (("voxel_m", 0.001, 0.5), ("gap_m", 0.0, 1.0), ("level_m", 0.0, 1.0)):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not (math.isfinite(v) and lo <= v <= hi):
                raise InvalidInputError(f"fusion.{name}", v, f"a length in [{lo}, {hi}] m")
        r = self.range_ratio
        if not isinstance(r, int | float) or not (math.isfinite(r) and r >= 1.0):
            raise InvalidInputError("fusion.range_ratio", r, "a ratio >= 1")
        if not isinstance(self.outlier_k, int) or self.outlier_k < 0:
            raise InvalidInputError("fusion.outlier_k", self.outlier_k, "an integer >= 0")
        if not isinstance(self.min_support, int) or self.min_support < 0:
            raise InvalidInputError("fusion.min_support", self.min_support, "an integer >= 0")
        if not isinstance(self.bracket_gaps, bool):
            raise InvalidInputError("fusion.bracket_gaps", self.bracket_gaps, "true or false")


@dataclass(frozen=True)
class FusedMap:
    """The fused height map (its ``observed`` flags: the known cells), and counts."""

    heightmap: HeightMap
    cells_with_points: int
    scans: int
    points: int
    top_heights_m: FloatArray | None = None  # the highest point in each cell (NaN: none)

    @property
    def known(self) -> BoolArray:
        assert self.heightmap.observed is not None
        return self.heightmap.observed

    @property
    def cells_known(self) -> int:
        return int(np.count_nonzero(self.known))

    def known_at(self, x_m: float, y_m: float) -> bool:
        i, j, inside = self.heightmap.cell_index(x_m, y_m)
        return bool(inside and self.known[int(i), int(j)])

    def terrain(self, config: SegmentConfig | None = None) -> Terrain:
        """The map segmented with its unknown cells on no surface."""
        return segment(self.heightmap, config, known=self.known)


@dataclass
class MapFusion:
    """Scans fused over the rectangle ``x_m`` x ``y_m`` (see the module docstring)."""

    x_m: tuple[float, float]
    y_m: tuple[float, float]
    config: FusionConfig = field(default_factory=FusionConfig)
    _points: FloatArray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    _ranges: FloatArray = field(default_factory=lambda: np.zeros(0), repr=False)
    _keys: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)
    scans: int = 0

    def __post_init__(self) -> None:
        if not (self.x_m[0] < self.x_m[1] and self.y_m[0] < self.y_m[1]):
            raise InvalidInputError("bounds_m", (self.x_m, self.y_m), "intervals with low < high")
        grid_shape(self.x_m, self.y_m, self.config.resolution_m)  # refuses grids too large

    def add(self, cloud: PointCloud) -> int:
        """Fuse one scan (world frame); returns the points it kept."""
        pts = cloud.points_world_m
        c = self.config
        inside = (
            (pts[:, 0] >= self.x_m[0])
            & (pts[:, 0] < self.x_m[1])
            & (pts[:, 1] >= self.y_m[0])
            & (pts[:, 1] < self.y_m[1])
        )
        pts = pts[inside]
        kept = 0
        if len(pts):
            # One point per voxel (the first), then the outlier filter on those: the filter
            # judges one point per voxel of its own anyway.
            v = np.floor((pts - pts.min(axis=0)) / c.voxel_m).astype(np.int64)
            if v.max() >= 1 << 21:
                raise InvalidInputError("cloud", "too wide", "a scan within 20 km")
            keys = (v[:, 0] << 42) | (v[:, 1] << 21) | v[:, 2]
            _, first = np.unique(keys, return_index=True)
            pts = pts[np.sort(first)]
            if c.outlier_k > 0:
                pts = pts[remove_outliers(pts, c.outlier_k, c.outlier_std_ratio, c.voxel_m)]
            eye = cloud.viewpoint_world_m
            ranges = (
                np.linalg.norm(pts - np.asarray(eye), axis=1)
                if eye is not None
                else np.zeros(len(pts))
            )
            # Each voxel of the map keeps its nearest measurement (the range noise grows with
            # the range): a revisit adds what is new and replaces what it sees closer.
            held = self._voxel_keys(pts)
            n_old = len(self._keys)
            all_keys = np.concatenate([self._keys, held])
            all_ranges = np.concatenate([self._ranges, ranges])
            order = np.lexsort((all_ranges, all_keys))  # stable: on a tie the older stays
            first_of = np.r_[True, all_keys[order][1:] != all_keys[order][:-1]]
            keep = order[first_of]
            kept = int(np.count_nonzero(keep >= n_old))
            self._points = np.concatenate([self._points, pts])[keep]
            self._ranges, self._keys = all_ranges[keep], all_keys[keep]
        self.scans += 1
        return kept

    def _voxel_keys(self, pts: FloatArray) -> np.ndarray:
        """One int64 per voxel of the map's fixed grid (x, y from the map's corner; z from
        -1 km, as scene heights are bounded)."""
        vox = self.config.voxel_m
        v = np.floor((pts - np.array([self.x_m[0], self.y_m[0], -MAX_COORD_M])) / vox).astype(
            np.int64
        )
        return np.asarray((v[:, 0] << 42) | (v[:, 1] << 21) | np.minimum(v[:, 2], (1 << 21) - 1))

    @property
    def points(self) -> int:
        return len(self._points)

    def fused(self) -> FusedMap:
        """The map of every scan so far (a map of nothing known before enough points)."""
        c = self.config
        ny, nx = grid_shape(self.x_m, self.y_m, c.resolution_m)
        if self.points < MIN_POINTS:
            none = np.zeros((ny, nx), dtype=bool)
            empty = HeightMap(np.zeros((ny, nx)), c.resolution_m, (self.x_m[0], self.y_m[0]), none)
            return FusedMap(empty, 0, self.scans, self.points)
        precise = _precise(self._points, self._ranges, (self.x_m[0], self.y_m[0]), (ny, nx), c)
        pts = self._points[precise]
        cloud = PointCloud(pts[~_unsupported(pts, (self.x_m[0], self.y_m[0]), (ny, nx), c)])
        faces, no_level, disagree = _face_points(
            cloud.points_world_m, (self.x_m[0], self.y_m[0]), c
        )
        grid = heightmap_from_cloud(
            PointCloud(cloud.points_world_m[~faces]), c.resolution_m,
            bounds_m=(self.x_m, self.y_m), outlier_k=0, fill_radius_m=max(c.gap_m, c.resolution_m),
        ).heightmap  # fmt: skip
        observed = np.asarray(grid.observed)
        pts = cloud.points_world_m
        heights, decided = _side_of_face(grid, pts[no_level | disagree], c.level_m)
        i, j, _ = grid.cell_index(pts[:, 0], pts[:, 1])
        rest = disagree & ~faces & ~decided[i, j]  # level points of cells not yet decided
        heights = _nearest_to_around(grid, heights, pts[rest], c.level_m)
        known = observed | _level_gaps(
            observed, heights, round(c.gap_m / c.resolution_m), c.level_m, c.bracket_gaps
        )
        known_map = HeightMap(heights, c.resolution_m, grid.origin_m, known)
        i, j, inside = grid.cell_index(cloud.points_world_m[:, 0], cloud.points_world_m[:, 1])
        top = np.full(ny * nx, -np.inf)
        np.maximum.at(top, (i * nx + j)[inside], cloud.points_world_m[inside, 2])
        top_m = np.where(np.isfinite(top), top, np.nan).reshape(ny, nx)
        return FusedMap(known_map, int(np.count_nonzero(observed)), self.scans, self.points, top_m)


def _cell_of(
    pts: FloatArray, origin_m: tuple[float, float], shape: tuple[int, int], resolution_m: float
) -> NDArray[np.int64]:
    """The flat index (row-major) of the grid cell of each point, the edge cells taking the
    points past the grid's border."""
    ny, nx = shape
    j = np.clip(np.floor((pts[:, 0] - origin_m[0]) / resolution_m).astype(np.int64), 0, nx - 1)
    i = np.clip(np.floor((pts[:, 1] - origin_m[1]) / resolution_m).astype(np.int64), 0, ny - 1)
    return i * nx + j


def _precise(
    pts: FloatArray,
    ranges_m: FloatArray,
    origin_m: tuple[float, float],
    shape: tuple[int, int],
    c: FusionConfig,
) -> BoolArray:
    """The points measured at most ``range_ratio`` times as far as the nearest one in their
    cell (the module docstring)."""
    ny, nx = shape
    flat = _cell_of(pts, origin_m, shape, c.resolution_m)
    nearest = np.full(ny * nx, np.inf)
    np.minimum.at(nearest, flat, ranges_m)
    return np.asarray(ranges_m <= c.range_ratio * nearest[flat] + 1e-9)


def _unsupported(
    pts: FloatArray, origin_m: tuple[float, float], shape: tuple[int, int], c: FusionConfig
) -> BoolArray:
    """The points that stand above the terrain around them with too few points at their
    level to be anything but a flying pixel: a point with points more than ``level_m / 2``
    below it in the 3 x 3 cells about its own, but fewer than ``min_support`` (itself
    included) within two cells of it (in x and y) and ``level_m / 2`` of its height.

    A flying pixel is a range measured short of the surface, so it lies in the free space
    above it; the camera's 0.2 % of them add up over the many views of a spot (each voxel
    keeps its nearest point, and they are the nearest), and where the terrain is hit
    sparsely (a top a few centimetres below the camera, far off) the outlier filter, which
    compares a point's neighbours with the cloud's, keeps them. Alone in a cell one makes a
    bump the segmentation leaves off the surface (a hole in a landing, a post in a
    corridor); beside ground points the face rule takes a pair of them for a solid's top.
    A real thing is hit by every ray towards it, so one a cell across and ``level_m / 2``
    tall is hit by several as soon as the rays are two centimetres apart (about 3 m from the
    D435); its cell, with too few, is a gap like any other (`_level_gaps`)."""
    if c.min_support <= 0 or len(pts) < c.min_support:
        return np.zeros(len(pts), dtype=bool)
    half = 0.5 * c.level_m
    ny, nx = shape
    flat = _cell_of(pts, origin_m, shape, c.resolution_m)
    lowest = np.full(ny * nx, np.inf)
    np.minimum.at(lowest, flat, pts[:, 2])
    # The lowest point of the 3 x 3 cells about each cell: what lies below a point there.
    below = ndimage.minimum_filter(lowest.reshape(ny, nx), size=3, mode="nearest").ravel()
    above = np.flatnonzero(pts[:, 2] > below[flat] + half)
    out = np.zeros(len(pts), dtype=bool)
    if len(above) == 0:
        return out
    # Two cells: a face seen from afar is hit about every 2 cm (3 m from the D435), and each
    # of its points has its row's neighbours to count on.
    scaled = np.column_stack([pts[:, :2] / (2 * c.resolution_m), pts[:, 2] / max(half, 1e-9)])
    level = cKDTree(scaled).query_ball_point(scaled[above], 1.0, p=np.inf, return_length=True)
    out[above] = np.asarray(level) < c.min_support
    return out


def _face_points(
    pts: FloatArray, origin_m: tuple[float, float], c: FusionConfig
) -> tuple[BoolArray, BoolArray, BoolArray]:
    """The points of a face inside a cell that spans a step (the module docstring): those of
    half-cell columns spanning more than ``level_m`` in a cell that spans more and has a
    level column; the points of the cells that span more and have none; and the points of
    the cells whose level columns disagree by more than ``level_m``."""
    half = 0.5 * c.resolution_m
    sj = np.floor((pts[:, 0] - origin_m[0]) / half).astype(np.int64)
    si = np.floor((pts[:, 1] - origin_m[1]) / half).astype(np.int64)
    z = pts[:, 2]

    def spread(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        groups, inverse = np.unique(keys, return_inverse=True)
        lo = np.full(len(groups), np.inf)
        hi = np.full(len(groups), -np.inf)
        np.minimum.at(lo, inverse, z)
        np.maximum.at(hi, inverse, z)
        return hi - lo, inverse

    width = int(max(sj.max(initial=0), 0)) + 2
    column_span, column_of = spread(si * width + sj)
    cell_keys = (si // 2) * width + (sj // 2)
    cell_span, cell_of = spread(cell_keys)
    steep_column = column_span[column_of] > c.level_m
    level_in_cell = np.zeros(len(cell_span), dtype=bool)
    np.logical_or.at(level_in_cell, cell_of, ~steep_column)
    steep_cell = cell_span[cell_of] > c.level_m
    # The level columns of a cell may disagree (the foot of a face, partly seen, looks level):
    # such a cell goes to the side of its face too.
    level_lo = np.full(len(cell_span), np.inf)
    level_hi = np.full(len(cell_span), -np.inf)
    np.minimum.at(level_lo, cell_of[~steep_column], z[~steep_column])
    np.maximum.at(level_hi, cell_of[~steep_column], z[~steep_column])
    disagree = (level_hi - level_lo > c.level_m)[cell_of]
    return (
        np.asarray(steep_column & steep_cell & level_in_cell[cell_of]),
        np.asarray(steep_cell & ~level_in_cell[cell_of]),
        np.asarray(steep_cell & level_in_cell[cell_of] & disagree),
    )


def _side_of_face(grid: HeightMap, pts: FloatArray, level_m: float) -> tuple[FloatArray, BoolArray]:
    """The grid's heights, with each cell of ``pts`` (cells whose points lie on a face) set
    to the side of the face its centre is on (the module docstring), and the cells so set."""
    heights = np.array(grid.heights_m, dtype=float)
    observed = np.asarray(grid.observed)
    decided = np.zeros(grid.shape, dtype=bool)
    if not len(pts):
        return heights, decided
    res = grid.resolution_m
    i, j, inside = grid.cell_index(pts[:, 0], pts[:, 1])
    ny, nx = grid.shape
    cells, cell_of = np.unique((i * nx + j)[inside], return_inverse=True)
    pts = pts[inside]
    for k, cell in enumerate(cells):
        p = pts[cell_of == k]
        ci, cj = divmod(int(cell), nx)
        off_x = float(p[:, 0].mean()) - (grid.origin_m[0] + (cj + 0.5) * res)
        off_y = float(p[:, 1].mean()) - (grid.origin_m[1] + (ci + 0.5) * res)
        di = int(np.sign(off_y)) if abs(off_y) >= 0.25 * res else 0
        dj = int(np.sign(off_x)) if abs(off_x) >= 0.25 * res else 0
        ni, nj = ci + di, cj + dj
        if (di, dj) == (0, 0) or not (0 <= ni < ny and 0 <= nj < nx and observed[ni, nj]):
            continue
        across = grid.heights_m[ni, nj]
        z = p[:, 2]
        lo, hi = float(z.min()), float(z.max())
        if across > lo + level_m:
            heights[ci, cj] = float(np.median(z[z <= lo + level_m]))
            decided[ci, cj] = True
        elif across < hi - level_m:
            heights[ci, cj] = float(np.median(z[z >= hi - level_m]))
            decided[ci, cj] = True
    return heights, decided


def _nearest_to_around(
    grid: HeightMap, heights: FloatArray, pts: FloatArray, level_m: float
) -> FloatArray:
    """``heights`` with each cell of ``pts`` (the level columns' points of a cell whose level
    columns disagree) set to the level part nearest the median of its 8 neighbours' heights:
    the median of its points within ``level_m`` of the point nearest that median."""
    if not len(pts):
        return heights
    out = np.array(heights, dtype=float)
    observed = np.asarray(grid.observed)
    i, j, inside = grid.cell_index(pts[:, 0], pts[:, 1])
    nx = grid.shape[1]
    cells, cell_of = np.unique((i * nx + j)[inside], return_inverse=True)
    z_all = pts[inside, 2]
    for k, cell in enumerate(cells):
        ci, cj = divmod(int(cell), nx)
        rows, cols = slice(max(ci - 1, 0), ci + 2), slice(max(cj - 1, 0), cj + 2)
        around = np.where(observed[rows, cols], heights[rows, cols], np.nan)
        around[min(ci, 1), min(cj, 1)] = np.nan  # not the cell itself
        if np.all(np.isnan(around)):
            continue
        target = float(np.nanmedian(around))
        z = z_all[cell_of == k]
        near = float(z[np.argmin(np.abs(z - target))])
        out[ci, cj] = float(np.median(z[np.abs(z - near) <= level_m]))
    return out


def _disc(radius: int) -> BoolArray:
    r = np.arange(-radius, radius + 1)
    return np.asarray(r[:, None] ** 2 + r[None, :] ** 2 <= radius**2)


def _level_gaps(
    observed: BoolArray, heights_m: FloatArray, reach: int, level_m: float, bracket: bool = False
) -> BoolArray:
    """Unobserved cells in a gap between observed cells (the observed mask closed by a disc
    of at most ``reach`` cells) where every observed cell within that disc lies within
    ``level_m`` of the others, and with ``bracket`` which observed cells within the disc
    bracket on opposite sides along one of the four grid lines through them (`_bracketed`):
    a gap in one flat stretch, not at a step or an edge."""
    gaps = np.zeros_like(observed)
    # Each disc from 1 cell up to ``reach``: a small gap beside a wall is closed by a disc
    # too small to reach the wall, whose heights then agree. From 2 cells, a gap one cell
    # from a face's cell stayed unknown: far along a corridor (1.4 m and more from the
    # camera, its rows of floor points sparse) such gaps beside both faces left the robot
    # 0.32 m of its 0.44 m, too narrow to take off side-on or walk (issue 23).
    for radius in range(min(1, reach), reach + 1):
        disc = _disc(radius)
        # Closing, padded so that the map's border does not erode what was seen there.
        pad = radius + 1
        closed = ndimage.binary_closing(np.pad(observed, pad, mode="edge"), structure=disc)
        closed = closed[pad:-pad, pad:-pad]
        hi = ndimage.maximum_filter(np.where(observed, heights_m, -np.inf), footprint=disc)
        lo = ndimage.minimum_filter(np.where(observed, heights_m, np.inf), footprint=disc)
        fill = closed & ~observed & (hi - lo <= level_m)
        gaps |= fill & _bracketed(observed, radius) if bracket else fill
    return np.asarray(gaps)


def _bracketed(observed: BoolArray, radius: int) -> BoolArray:
    """Cells with an observed cell on both sides along a row, a column or a diagonal, each
    within ``radius`` cells of them.

    The closing alone also closes the shadow behind a drop's edge wherever the lower
    surface is seen not far beyond it: a disc centred in the shadow near the edge holds
    only cells of the top, whose heights agree, and the top grew into the shadow by up to
    the disc's radius (8 cm into a 20 cm shadow seen from 0.6 m, where the top's edge is
    the take-off of a jump down). A cell of a gap between rows of hits has rows on both
    sides along some line; a cell of a shadow has the edge on one side only."""
    ny, nx = observed.shape
    out = np.zeros_like(observed)
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        # A diagonal step is sqrt(2) cells: as many steps as fit in the disc.
        steps = radius if di == 0 or dj == 0 else int(radius / math.sqrt(2))
        sides = []
        for sign in (1, -1):
            seen = np.zeros_like(observed)
            for k in range(1, steps + 1):
                si, sj = sign * k * di, sign * k * dj
                # seen[i, j] |= observed[i + si, j + sj] where that cell is on the map
                src = observed[max(si, 0) : ny + min(si, 0), max(sj, 0) : nx + min(sj, 0)]
                seen[max(-si, 0) : ny + min(-si, 0), max(-sj, 0) : nx + min(-sj, 0)] |= src
            sides.append(seen)
        out |= sides[0] & sides[1]
    return np.asarray(out)
