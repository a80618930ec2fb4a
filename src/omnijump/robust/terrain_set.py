"""J_T, the terrain set: the jump parameters whose take-off, landing and crossing are clear.

A jump crosses one edge at one crossing point; in the crossing's jump frame (origin at the
point, +x along the edge normal out of the take-off surface, `JumpFrame`) the take-off CoM is
(-d_i, 0) at yaw psi_i and the landing CoM (+d_f, 0) at yaw psi_f, and h_obs is the landing
surface's height minus the take-off surface's. Three conditions make a jump collision-free:

- **take-off** (d_i, psi_i): the standing footprint (`ROBOT_FOOTPRINT_HALF_M`, the 0.44 m x
  0.27 m rectangle about the CoM that covers the trunk and the stance feet) grown by
  ``margin_m`` (default 2 cm) lies on cells of the take-off surface;
- **landing** (d_f, psi_f): d_f and psi_f are the REST pose, where the optimiser's landing
  phase brings the CoM to a stop over (d_f, 0) facing psi_f, the feet planted where they
  touched down (`JumpConfig`, docs/JUMP_OPTIMISATION.md). What the terrain must hold from
  touchdown to rest is two things. The rest footprint (trunk and feet at the standing
  posture), grown by ``margin_m``, lies on cells of the landing surface: the feet are on it
  from touchdown on. And the body swept between touchdown and rest is clear: the touchdown
  CoM lies in the box x in [d_f - travel, d_f], |y| <= travel of the jump frame
  (``landing_travel_m``, `JumpConfig.landing_travel_max_m`), so the grown footprint at yaw
  psi_f translated over that box must be clear of everything taller than the landing surface
  (as for the sweep below: it may overhang the edge, above the lower take-off surface). The
  swept footprint keeps psi_f: the planted feet hold the trunk's yaw to the rest stance's.
  The box lies before d_f, never past it: nothing is allowed for a slide beyond the rest
  point (the fixed 7.5 cm "slide allowance" this replaces, for landings that did not brake);
- **sweep** (psi_i, psi_f): when the CoM passes over the edge the body overhangs both sides,
  turned somewhere between psi_i and psi_f; the grown footprint centred on the crossing point
  must be clear of everything taller than the landing surface (a wall beside the landing
  spot, the side of a nook) at **every** yaw in between. The landing surface's own cells
  are never in the way (on a scanned map they lie up to its ``height_tol_m`` off its
  height). The flight before and after the crossing lies over the two surfaces the take-off
  and landing checks cleared (for the standing footprint; the flight term below checks the
  whole robot on the take-off side);
- **flight** (d_i, psi_i, psi_f): from the take-off stance to the crossing the robot is far
  bigger than its standing footprint: the hind knees stick out 0.41 m behind the CoM, and
  the legs spread from 0.18 m to a side at the stance to 0.24 m in flight as the CoM
  travels (measured outlines: `ROBOT_STANCE_OUTLINE_M` grown by `ROBOT_SPREAD_PER_M` of
  the travel, at most `ROBOT_SPREAD_MAX_M`, within `ROBOT_FLIGHT_OUTLINE_M`); and it is
  turning already. Along the CoM's path from lift-off to the crossing the robot must be
  clear of everything taller than both surfaces on the take-off side of the edge line
  (past it, the sweep and landing terms check the landing side), at every yaw the jump may
  have there. The optimiser's yaw follows the CoM's progress s = (x + d_i) / (d_i + d_f)
  from psi_i to psi_f, lagging it early (the push first turns the body back a little) and
  leading it late: on the take-off side the turn's progress lay between max(s - 0.15,
  -0.08) and s + 0.05, and below s until s = 0.3, on the jumps measured
  (tests/test_robust_flight.py). The yaws checked at x are psi_i plus the turn times
  [max(s - `FLIGHT_TURN_LAG`, -`FLIGHT_TURN_COUNTER`), s] until s = `FLIGHT_TURN_LEAD_FROM`
  and up to s + `FLIGHT_TURN_LEAD` after, for every d_f the landing term allows at psi_f,
  widened by `FLIGHT_YAW_TOL_RAD`; from lift-off on (`FLIGHT_FROM_TRAVEL_M`), with a brush
  of `FLIGHT_BRUSH_M`. A robot taking off between walls, or turning out of a corridor,
  strikes them with its legs where the standing footprint sees room.

Each condition is a clearance in metres (how far the grown footprint stays inside the
allowed cells) sampled on a grid of its two (the flight term: three) parameters, then
turned into a signed distance in sigmas of process noise (`grid.signed_distance`). The
clearance of a footprint is the smallest signed distance to a disallowed cell over points
sampled across the rectangle every 3 cm or less, minus the sampling's covering radius, so a
sample grid can never step over a disallowed cell. J_T is the product of the four sets with
the box of parameter ranges.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import ConvexHull, cKDTree

from omnijump.errors import InvalidInputError
from omnijump.geometry import FloatArray, JumpFrame
from omnijump.jump.config import JumpConfig
from omnijump.robust import kernels
from omnijump.robust.grid import Axis, Grid, NoiseScale, signed_distance
from omnijump.robust.reuse import digest
from omnijump.terrain.scene_file import (
    ROBOT_FLIGHT_OUTLINE_M,
    ROBOT_FOOTPRINT_HALF_M,
    ROBOT_SPREAD_MAX_M,
    ROBOT_SPREAD_PER_M,
    ROBOT_STANCE_OUTLINE_M,
    STEP_TOLERANCE_M,
)
from omnijump.terrain.surfaces import Edge, Terrain

DEFAULT_MARGIN_M = 0.02
SAMPLE_SPACING_M = 0.03
# Along an outline (no islands: the usual case) samples are cheap, and a footprint fits only
# where its samples clear half a spacing: 1 cm spacing costs 0.5 cm of clearance, where 3 cm
# cost 1.5 cm, which is what a ledge 0.36 m deep leaves a side-on robot (0.27 m wide, 2 cm
# margins).
OUTLINE_SUBDIVIDE = 3
OUTLINE_SPACING_M = SAMPLE_SPACING_M / OUTLINE_SUBDIVIDE
CROSSING_TOLERANCE_M = 0.10  # how far off the edge a requested crossing point may lie
# The flight term's model of the yaw along the path (module doc): the turn's progress at
# the CoM's progress s lies in [max(s - lag, -counter), s] until s = lead_from and in
# [s - lag, min(s + lead, 1)] after (fractions of the turn), widened by a constant.
# Measured on the optimal ones of 45 jumps, to the crossing: within [s - 0.147, s + 0.054],
# at least -0.084 (the push turns the body back first), at most s - 0.025 before s = 0.3.
FLIGHT_TURN_LAG = 0.16
FLIGHT_TURN_LEAD = 0.07
FLIGHT_TURN_COUNTER = 0.09
FLIGHT_TURN_LEAD_FROM = 0.3
# The term checks the path from lift-off on: from this much CoM travel, the earliest lift-off
# of the 33 optimal jumps measured (6.6 cm; median 10 cm). Over the push the feet are planted
# and the take-off term (the standing footprint) rules: legs brushing a wall there did not
# fail jumps (lateral jumps from a 0.44 m corridor landed from up to 0.305 m before the
# edge, their knees at the wall), where a strike in flight changes the turn (the ledge
# between walls).
FLIGHT_FROM_TRAVEL_M = 0.06
# How far the measured outline may overlap what stands beside the path before it counts: the
# outline is the union of 33 jumps' extents, more than any one jump reaches at once. The
# lateral jump of the 0.44 m corridor (scenes/lateral-jump.yaml) landed from 0.305 m before
# the edge, where the outline overlaps the wall by 4 cm over the first metres of flight;
# between walls the ledge's turn overlaps them by 5-10 cm and failed.
FLIGHT_BRUSH_M = 0.03
FLIGHT_YAW_TOL_RAD = 0.03
FLIGHT_PATH_STEP_M = 0.0125  # CoM samples along the path, and
FLIGHT_YAW_STEP_RAD = 0.025  # yaws, at which the robot's clearance is sampled
# The robot's outline every 1 cm (0.5 cm of cover), as the footprint's: in a corridor as
# wide as the robot is long every centimetre is a third of a sigma (2 cm: 0.1 sigma less
# margin for the demo's lateral jump, 2.5 cm path steps 0.1 more, for 40 % of the time).
FLIGHT_OUTLINE_SPACING_M = 0.01
# The flight term's signed distances are exact up to this many sigmas and clipped beyond (a
# 3-D grid's search is the cost of J_T otherwise): the best jumps lie within a few sigmas.
FLIGHT_FAR_SIGMA = 8.0
TERRAIN_TERMS = ("takeoff", "landing", "sweep", "flight")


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


@functools.lru_cache(maxsize=64)
def footprint_samples(
    margin_m: float, interior: bool = True, subdivide: int = OUTLINE_SUBDIVIDE
) -> tuple[FloatArray, float]:
    """Points across the grown footprint (body frame) and the radius they cover, every
    `SAMPLE_SPACING_M` or less.

    ``interior=False``: the rectangle's outline only, each spacing cut into ``subdivide``
    (the points of ``subdivide=1`` are among them). That suffices where no disallowed region
    lies wholly inside the allowed one (no islands): a footprint whose outline lies in the
    allowed region then encloses only allowed cells. (Read-only and cached: every J_T asks
    for the same.)
    """
    hx, hy = ROBOT_FOOTPRINT_HALF_M
    hx += margin_m
    hy += margin_m
    nx = math.ceil(2 * hx / SAMPLE_SPACING_M) + 1
    ny = math.ceil(2 * hy / SAMPLE_SPACING_M) + 1
    if not interior:
        nx, ny = subdivide * (nx - 1) + 1, subdivide * (ny - 1) + 1
    u, v = np.meshgrid(np.linspace(-hx, hx, nx), np.linspace(-hy, hy, ny), indexing="ij")
    keep = np.ones(u.shape, dtype=bool)
    if not interior:
        keep[1:-1, 1:-1] = False
        # On the outline a sample covers half a spacing along it.
        cover = 0.5 * max(2 * hx / (nx - 1), 2 * hy / (ny - 1))
    else:
        cover = 0.5 * math.hypot(2 * hx / (nx - 1), 2 * hy / (ny - 1))
    pts = np.column_stack([u[keep], v[keep]])
    pts.setflags(write=False)
    return pts, cover


@functools.lru_cache(maxsize=16)
def envelope_samples(
    interior: bool, outline: tuple[tuple[float, float], ...] = ROBOT_FLIGHT_OUTLINE_M
) -> tuple[FloatArray, float]:
    """Points along a convex outline (body frame about the CoM: `ROBOT_FLIGHT_OUTLINE_M` by
    default) every `FLIGHT_OUTLINE_SPACING_M`, with ``interior`` also across it every
    `SAMPLE_SPACING_M` (for maps with islands), and the radius they cover: the farthest any
    point of the outline (or the region) lies from a sample, found on a 2 mm probe grid."""
    poly = np.asarray(outline, dtype=float)
    ends = np.roll(poly, -1, axis=0)
    spacing = SAMPLE_SPACING_M if interior else FLIGHT_OUTLINE_SPACING_M
    lengths = np.hypot(*(ends - poly).T)
    counts = np.maximum(np.ceil(lengths / spacing - 1e-9).astype(int), 1)
    pts = np.concatenate(
        [
            a + (b - a) * (np.arange(n)[:, None] / n)
            for a, b, n in zip(poly, ends, counts, strict=True)
        ]
    )
    probe_edge = np.concatenate(
        [a + (b - a) * np.linspace(0, 1, 200)[:, None] for a, b in zip(poly, ends, strict=True)]
    )
    probes = probe_edge
    if interior:
        inside = _convex_inside(poly, spacing)
        pts = np.concatenate([pts, inside])
        probes = np.concatenate([probe_edge, _convex_inside(poly, 0.002)])
    cover = float(cKDTree(pts).query(probes)[0].max())
    pts.setflags(write=False)
    return pts, cover


def prepare_geometry(ax_pf: Axis, margin_m: float, travel_m: float) -> None:
    """Compute now the robot's sample sets that every J_T reads (cached: footprints,
    flight envelopes, swept outlines on the ``ax_pf`` yaws), so that the first crossing a
    process meets does not pay for them (about 0.2 s here, mostly the envelopes' covers
    found on their 2 mm probe grids)."""
    # Called as `build_terrain_set` calls them: lru_cache keys on how arguments are passed.
    footprint_samples(margin_m)
    footprint_samples(margin_m, interior=False, subdivide=1)
    footprint_samples(margin_m, interior=False)
    for islands in (True, False):
        for envelope in (ROBOT_STANCE_OUTLINE_M, ROBOT_FLIGHT_OUTLINE_M):
            envelope_samples(islands, envelope)
    _swept_outlines(tuple(ax_pf.points().tolist()), margin_m, travel_m)


def _convex_inside(poly: FloatArray, spacing: float) -> FloatArray:
    """The points of a grid of ``spacing`` inside a convex polygon (vertices in order)."""
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    gx, gy = np.meshgrid(
        np.arange(lo[0], hi[0] + 1e-9, spacing), np.arange(lo[1], hi[1] + 1e-9, spacing)
    )
    q = np.column_stack([gx.ravel(), gy.ravel()])
    edge = np.roll(poly, -1, axis=0) - poly
    cross = edge[None, :, 0] * (q[:, None, 1] - poly[None, :, 1]) - edge[None, :, 1] * (
        q[:, None, 0] - poly[None, :, 0]
    )
    keep = np.all(cross >= -1e-12, axis=1) | np.all(cross <= 1e-12, axis=1)
    out: FloatArray = q[keep]
    return out


def lazy_outline_clearance(
    coarse: NDArray[np.float64],
    fine_at: Callable[[NDArray[np.bool_]], NDArray[np.float64]],
    fine_cover_m: float,
    other: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """min(fine, other) on a grid, with the fine outline (`OUTLINE_SUBDIVIDE` times the
    coarse one's points, among them the coarse ones) evaluated only where the result needs
    it: `grid.signed_distance` reads a grid's signs and, of its values, only those next to a
    sign change. From the coarse value C the fine one lies in [C - 0.83 c, C + 2 c] (c the
    fine cover): its samples include the coarse ones, each of the others lies within 2 c of
    one, and the bilinear map changes by at most sqrt(2) per metre. So where that interval
    (with ``other``) settles the sign the coarse value stands in, except next to a sign
    change; the signed distances are those of the fine outline everywhere."""
    k = OUTLINE_SUBDIVIDE
    lo = coarse - (2 * math.sqrt(2.0) - (k - 1)) * fine_cover_m  # (k - 1) c = C's extra cover
    hi = coarse + (k - 1) * fine_cover_m
    o = np.full(coarse.shape, np.inf) if other is None else other
    out = np.minimum(coarse, o)
    lo, hi = np.minimum(lo, o), np.minimum(hi, o)
    done = lo == hi  # ``other`` decides
    todo = ~done & (lo < 0) & (hi >= 0)  # the sign is open

    def refine(mask: NDArray[np.bool_]) -> None:
        if mask.any():
            out[mask] = np.minimum(fine_at(mask), o[mask])
            done[mask] = True

    refine(todo)
    inside = out >= 0
    nxt = np.zeros(coarse.shape, dtype=bool)
    for axis in range(coarse.ndim):
        change = np.diff(inside, axis=axis)
        lead = [slice(None)] * coarse.ndim
        trail = [slice(None)] * coarse.ndim
        lead[axis], trail[axis] = slice(None, -1), slice(1, None)
        nxt[tuple(lead)] |= change
        nxt[tuple(trail)] |= change
    refine(nxt & ~done)
    return out


def has_islands(allowed: NDArray[np.bool_]) -> bool:
    """Whether some disallowed region is enclosed by allowed cells (touches no border):
    `kernels.enclosed_any`, the answer of labelling the disallowed regions with
    `scipy.ndimage.label` and finding one off the border, without the labels."""
    return bool(kernels.enclosed_any(np.ascontiguousarray(allowed, dtype=np.bool_)))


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


# The footprint kernels' arguments before their last: the map, the poses' positions and
# the cos and sin of their yaws, the samples, the window's place and the slope bound.
_FootprintArgs = tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
    float, float, float, float, float, float,
]  # fmt: skip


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

    @functools.cached_property
    def lipschitz_per_m(self) -> float:
        """A bound on how fast the interpolated values change per metre
        (`kernels.lipschitz`; about sqrt(2) for a distance map), which lets the footprint
        kernel skip samples from one pose to the next."""
        return float(
            kernels.lipschitz(np.ascontiguousarray(self.values_m, dtype=np.float64), self.res_m)
        )

    def _footprint_args(self, poses: FloatArray, samples: FloatArray) -> _FootprintArgs:
        """The map, the poses (positions, cos and sin of their yaws), the samples and the
        window's place, as the footprint kernels take them."""
        poses = np.asarray(poses, dtype=np.float64)
        return (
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
            self.lipschitz_per_m,
        )

    def footprint_clearance(
        self, poses: FloatArray, samples: FloatArray, cover_m: float
    ) -> FloatArray:
        """Clearance (m) of the footprint at each pose (n, 3): >= 0 means it fits."""
        # The compiled loop (`kernels.footprint_min`) does `__call__`'s arithmetic, without
        # the (poses x samples) temporaries, on each sample that could be a pose's least.
        least = kernels.footprint_min(*self._footprint_args(poses, samples))
        out: FloatArray = least - cover_m
        return out

    def footprint_fits(self, poses: FloatArray, samples: FloatArray, cover_m: float) -> bool:
        """Whether `footprint_clearance` is >= 0 at every pose (the same answer), without
        computing each pose's least: `kernels.footprint_clear` stops at the first sample
        below the cover and skips those its bounds keep above it."""
        return kernels.footprint_clear(*self._footprint_args(poses, samples), float(cover_m))

    def region_clearances(
        self, poses: FloatArray, regions: list[tuple[FloatArray, float]], need: NDArray[np.bool_]
    ) -> NDArray[np.float64]:
        """Clearance (m) of each region (samples, covering radius) at the poses ``need``
        marks for it: shape (poses, regions), NaN where not needed. The values of
        `footprint_clearance` of each region at its poses, in one compiled call
        (`kernels.regions_min`)."""
        poses = np.asarray(poses, dtype=np.float64)
        out = np.full((len(poses), len(regions)), np.nan)
        rows, at = [], [0]
        cos, sin = [], []
        for j in range(len(regions)):
            r = np.flatnonzero(need[:, j])
            rows.append(r)
            at.append(at[-1] + len(r))
            # Per region, as `footprint_clearance` of its poses would take them.
            cos.append(np.cos(poses[r, 2]))
            sin.append(np.sin(poses[r, 2]))
        if at[-1] == 0:
            return out
        counts = [len(samples) for samples, _ in regions]
        starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.intp)
        flat = np.concatenate([samples for samples, _ in regions]).astype(np.float64)
        index = np.concatenate(rows).astype(np.intp)
        least = kernels.regions_min(
            np.ascontiguousarray(self.values_m, dtype=np.float64),
            np.ascontiguousarray(poses[:, 0]), np.ascontiguousarray(poses[:, 1]),
            np.concatenate(cos), np.concatenate(sin), index, np.array(at, dtype=np.intp),
            np.ascontiguousarray(flat[:, 0]), np.ascontiguousarray(flat[:, 1]), starts,
            float(self.x0_m), float(self.y0_m), float(self.res_m), float(self.col0),
            float(self.row0), self.lipschitz_per_m,
        )  # fmt: skip
        cover = np.repeat([c for _, c in regions], np.diff(at))
        out[index, np.repeat(np.arange(len(regions)), np.diff(at))] = least - cover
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
    if rows.start >= 0 and cols.start >= 0 and rows.stop <= ny and cols.stop <= nx:
        return arr[rows, cols].copy()  # all on the map: the cells as they are
    out = np.full(on_map.shape, fill, dtype=arr.dtype)
    ii = np.clip(np.arange(rows.start, rows.stop), 0, ny - 1)
    jj = np.clip(np.arange(cols.start, cols.stop), 0, nx - 1)
    out[...] = arr[np.ix_(ii, jj)]
    out[~on_map] = fill
    return out


def landing_travel(landing_travel_m: float | None) -> float:
    """The touchdown box's reach (m): ``None`` is the optimiser's (`JumpConfig`), so that
    J_T holds the region the landing phase may use; a value is checked."""
    if landing_travel_m is None:
        return JumpConfig().landing_travel_max_m
    if not (math.isfinite(landing_travel_m) and 0.0 <= landing_travel_m <= 0.3):
        raise InvalidInputError(
            "landing_travel_m", landing_travel_m, "a touchdown-to-rest travel in [0, 0.3] m"
        )
    return float(landing_travel_m)


def _travel_steps(travel_m: float, ax_df: Axis) -> tuple[int, FloatArray, float]:
    """How the touchdown box is sampled: k steps of the d_f grid back from d_f (k * step >=
    travel), the lateral offsets (every `SAMPLE_SPACING_M` or less across [-travel,
    travel]) and the radius the translations sampled so cover."""
    k = math.ceil(travel_m / ax_df.step - 1e-9)
    ny = math.ceil(2 * travel_m / SAMPLE_SPACING_M - 1e-9) + 1
    offsets = np.linspace(-travel_m, travel_m, ny)
    dy = 2 * travel_m / (ny - 1) if ny > 1 else 0.0
    cover = 0.5 * math.hypot(ax_df.step if k > 0 else 0.0, dy)
    return k, offsets, cover


def _window_masks(
    terrain: Terrain,
    crossing: Crossing,
    axes: tuple[Axis, Axis, Axis, Axis],
    margin_m: float,
    travel_m: float,
) -> tuple[dict[str, NDArray[np.bool_]], float, float, float, tuple[float, float]]:
    """The cells each condition of J_T allows, on the window of the map around the crossing
    that its footprints can reach, the centre of the window's cell (0, 0) and the map's
    resolution; the flight term's mask lies on a window of its own (the robot's outline
    reaches farther), whose cell (0, 0) is centred on the last pair."""
    _, _, ax_df, _ = axes
    hm = terrain.heightmap
    res = hm.resolution_m
    full, _ = footprint_samples(margin_m)
    k = math.ceil(travel_m / ax_df.step - 1e-9)
    # The farthest CoM: a take-off, a rest pose, or a touchdown up to k steps before the
    # nearest rest pose (behind the edge for short d_f) and travel to the side.
    df_reach = max(ax_df.hi, abs(ax_df.lo - k * ax_df.step))
    reach = (
        max(axes[0].hi, math.hypot(df_reach, travel_m))
        + float(np.max(np.hypot(full[:, 0], full[:, 1])))
        + 2 * res
    )
    edge = crossing.edge
    top = max(crossing.frame.landing_height_m, crossing.frame.takeoff_height_m)

    def cut(radius_m: float) -> tuple[NDArray[Any], NDArray[Any], float, float]:
        rows, cols, on_map = _window(terrain, crossing, radius_m)
        labels = _crop(terrain.labels, rows, cols, on_map, -3)
        heights = _crop(hm.heights_m, rows, cols, on_map, np.inf)
        x0 = hm.origin_m[0] + (cols.start + 0.5) * res
        y0 = hm.origin_m[1] + (rows.start + 0.5) * res
        return labels, heights, x0, y0

    def above_both(labels: NDArray[Any], heights: NDArray[Any]) -> NDArray[np.bool_]:
        # Over the edge the body is above both surfaces: anything taller is in the way (but
        # not the landing surface's own cells, which a scanned map gives some noise).
        out: NDArray[np.bool_] = (heights <= top + STEP_TOLERANCE_M) | (labels == edge.to_surface)
        return out

    labels, heights, x0, y0 = cut(reach)
    masks = {
        "takeoff": labels == edge.from_surface,
        "landing": labels == edge.to_surface,
        "sweep": above_both(labels, heights),
    }
    # The flight term looks at the take-off side only (cells behind the edge line): past it
    # the sweep and landing terms check the landing side.
    envelope_r = float(np.max(np.hypot(*np.asarray(ROBOT_FLIGHT_OUTLINE_M).T)))
    labels, heights, fx0, fy0 = cut(axes[0].hi + envelope_r + 2 * res)
    c, s = crossing.frame.normal_world
    ox, oy = crossing.frame.origin_world_m
    ny, nx = labels.shape
    along = (fx0 + res * np.arange(nx)[None, :] - ox) * c + (
        fy0 + res * np.arange(ny)[:, None] - oy
    ) * s
    masks["flight"] = above_both(labels, heights) | (along > 0.0)
    return masks, x0, y0, res, (fx0, fy0)


def terrain_set_key(
    terrain: Terrain,
    crossing: Crossing,
    axes: tuple[Axis, Axis, Axis, Axis],
    noise: NoiseScale,
    margin_m: float = DEFAULT_MARGIN_M,
    landing_travel_m: float | None = None,
) -> bytes:
    """A digest of everything `build_terrain_set` reads: the three conditions' cells around
    the crossing (masks: no surface ids), where they lie, the jump frame and the
    parameters. Two crossings with one key have the same J_T (`robust.reuse`)."""
    travel = landing_travel(landing_travel_m)
    masks, x0, y0, res, flight_at = _window_masks(terrain, crossing, axes, margin_m, travel)
    fr = crossing.frame
    frame = (*fr.origin_world_m, fr.yaw_rad, fr.takeoff_height_m, fr.landing_height_m)
    grid = tuple((a.name, a.lo, a.hi, a.n) for a in axes)
    return digest(
        masks["takeoff"], masks["landing"], masks["sweep"], masks["flight"], (x0, y0, res),
        flight_at, frame, grid,
        (noise.sigma_d_m, noise.sigma_yaw_rad, margin_m, travel),
        (ROBOT_STANCE_OUTLINE_M, ROBOT_FLIGHT_OUTLINE_M, ROBOT_SPREAD_PER_M, ROBOT_SPREAD_MAX_M),
        (FLIGHT_TURN_LAG, FLIGHT_TURN_LEAD, FLIGHT_TURN_COUNTER, FLIGHT_TURN_LEAD_FROM),
        FLIGHT_YAW_TOL_RAD,
        (FLIGHT_PATH_STEP_M, FLIGHT_YAW_STEP_RAD, FLIGHT_OUTLINE_SPACING_M, FLIGHT_FAR_SIGMA),
        (FLIGHT_FROM_TRAVEL_M, FLIGHT_BRUSH_M),
    )  # fmt: skip


@dataclass(frozen=True)
class TerrainSet:
    """J_T of one crossing: four signed-distance grids (sigmas) and the parameter box."""

    crossing: Crossing
    takeoff: Grid  # over (d_i, psi_i): dims (0, 1)
    landing: Grid  # over (d_f, psi_f): dims (2, 3); the rest pose and touchdown-to-rest
    sweep: Grid  # over (psi_i, psi_f): dims (1, 3)
    flight: Grid  # over (d_i, psi_i, psi_f): dims (0, 1, 3); the whole robot to the edge
    margin_m: float
    noise: NoiseScale
    landing_travel_m: float  # the touchdown box's reach before and beside the rest point

    @property
    def terms(self) -> tuple[Grid, ...]:
        return (self.takeoff, self.landing, self.sweep, self.flight)

    @property
    def named_terms(self) -> dict[str, Grid]:
        return dict(zip(TERRAIN_TERMS, self.terms, strict=True))


def build_terrain_set(
    terrain: Terrain,
    crossing: Crossing,
    axes: tuple[Axis, Axis, Axis, Axis],
    noise: NoiseScale | None = None,
    margin_m: float = DEFAULT_MARGIN_M,
    landing_travel_m: float | None = None,
) -> TerrainSet:
    """J_T on ``axes`` (d_i, psi_i, d_f, psi_f), in the grids' parameter units.
    ``landing_travel_m``: how far before (and beside) the rest point the touchdown CoM may
    lie; None: the optimiser's `JumpConfig.landing_travel_max_m`."""
    noise = noise or NoiseScale()
    if not (math.isfinite(margin_m) and 0.0 <= margin_m <= 0.2):
        raise InvalidInputError("margin_m", margin_m, "a footprint margin in [0, 0.2] m")
    travel = landing_travel(landing_travel_m)
    ax_di, ax_pi, ax_df, ax_pf = axes
    full, full_cover = footprint_samples(margin_m)
    coarse = footprint_samples(margin_m, interior=False, subdivide=1)
    outline = footprint_samples(margin_m, interior=False)
    masks, x0, y0, res, (fx0, fy0) = _window_masks(terrain, crossing, axes, margin_m, travel)
    at = {k: (fx0, fy0) if k == "flight" else (x0, y0) for k in masks}
    maps = {k: ClearanceMap.from_mask(m, *at[k], res) for k, m in masks.items()}
    islands = {k: has_islands(m) for k, m in masks.items()}
    fr = crossing.frame
    ox, oy = fr.origin_world_m

    def clear(which: str, poses: FloatArray) -> FloatArray:
        if islands[which]:
            return maps[which].footprint_clearance(poses, full, full_cover)
        return maps[which].footprint_clearance(poses, *outline)

    def side(
        d_points: FloatArray, yaw_axis: Axis, sign: float, which: str
    ) -> tuple[NDArray[np.float64], Callable[[NDArray[np.bool_]], NDArray[np.float64]] | None]:
        """The clearance on the (d, yaw) grid, and where it is the coarse outline's (no
        islands) the fine outline's at a mask of it (`lazy_outline_clearance`)."""
        poses, shape = grid_poses(fr, d_points, yaw_axis, sign)
        if islands[which]:
            return clear(which, poses).reshape(shape), None
        cmap = maps[which]

        def fine_at(mask: NDArray[np.bool_]) -> NDArray[np.float64]:
            return cmap.footprint_clearance(poses[mask.ravel()], *outline)

        return cmap.footprint_clearance(poses, *coarse).reshape(shape), fine_at

    def settle(
        vals: NDArray[np.float64],
        fine_at: Callable[[NDArray[np.bool_]], NDArray[np.float64]] | None,
        other: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        if fine_at is None:
            return vals if other is None else np.minimum(vals, other)
        return lazy_outline_clearance(vals, fine_at, outline[1], other)

    takeoff_c = settle(*side(ax_di.points(), ax_pi, -1.0, "takeoff"))
    # Landing, from touchdown to rest: the rest footprint on the landing surface, and the
    # footprint (at psi_f) over the touchdown box clear of what stands taller.
    rest_c, rest_fine = side(ax_df.points(), ax_pf, +1.0, "landing")
    # Skipped where it cannot fall below the rest term: the fine outline's at most (k - 1)
    # fine covers above the coarse one.
    rest_hi = rest_c if rest_fine is None else rest_c + (OUTLINE_SUBDIVIDE - 1) * outline[1]
    if islands["sweep"]:
        swept_c = swept_by_translations(
            maps["sweep"], full, full_cover, fr, ax_df, ax_pf, travel, rest_hi
        )
    else:
        swept_c = swept_by_outline(maps["sweep"], fr, ax_df, ax_pf, margin_m, travel, rest_hi)
    landing_c = settle(rest_c, rest_fine, swept_c)
    # The sweep: the clearance at the crossing point for each yaw on a grid holding both
    # yaw axes' points, then the least clearance over every yaw between psi_i and psi_f.
    step = min(ax_pi.step, ax_pf.step)
    lo = min(ax_pi.lo, ax_pf.lo)
    hi = max(ax_pi.hi, ax_pf.hi)
    yaws = np.arange(lo, hi + 0.5 * step, step)
    at_edge = np.column_stack([np.full(len(yaws), ox), np.full(len(yaws), oy), fr.yaw_rad + yaws])
    g = clear("sweep", at_edge)
    ki = np.clip(np.rint((ax_pi.points() - lo) / step).astype(int), 0, len(yaws) - 1)
    kf = np.clip(np.rint((ax_pf.points() - lo) / step).astype(int), 0, len(yaws) - 1)
    # least[i, j]: the least of g over yaws i..j (j >= i), every range at once.
    n_yaw = len(g)
    upper = np.where(np.arange(n_yaw)[None, :] >= np.arange(n_yaw)[:, None], g[None, :], np.inf)
    least = np.minimum.accumulate(upper, axis=1)
    sweep_c = least[np.minimum.outer(ki, kf), np.maximum.outer(ki, kf)]

    relevant = _flight_relevant(takeoff_c, landing_c, sweep_c)
    flight_c = flight_clearance(
        maps["flight"], islands["flight"], fr, axes, _landing_df_range(landing_c, ax_df), relevant
    )

    def grid(
        vals: NDArray[np.float64],
        ax: tuple[Axis, ...],
        dims: tuple[int, ...],
        far: float = np.inf,
        only: NDArray[np.bool_] | None = None,
    ) -> Grid:
        steps = tuple(a.step / noise.sigma(a.name) for a in ax)
        sd = signed_distance(vals, 0.0, steps, max_inside=far, max_outside=far, only=only)
        return Grid(ax, dims, sd.astype(np.float64))

    return TerrainSet(
        crossing=crossing,
        takeoff=grid(takeoff_c, (ax_di, ax_pi), (0, 1)),
        landing=grid(landing_c, (ax_df, ax_pf), (2, 3)),
        sweep=grid(sweep_c, (ax_pi, ax_pf), (1, 3)),
        flight=grid(flight_c, (ax_di, ax_pi, ax_pf), (0, 1, 3), FLIGHT_FAR_SIGMA, relevant),
        margin_m=margin_m,
        noise=noise,
        landing_travel_m=travel,
    )


@functools.lru_cache(maxsize=1024)
def swept_outline(psi_rad: float, margin_m: float, travel_m: float) -> tuple[FloatArray, float]:
    """Points along the outline of the region the grown footprint at yaw ``psi_rad`` sweeps
    over the touchdown box [-travel, 0] x [-travel, travel] (jump frame, about the rest
    CoM), and the radius they cover along it. The region is the Minkowski sum of the turned
    rectangle and the box: convex, the hull of the sums of their corners. (Read-only and
    cached: every crossing asks for the same yaws.)"""
    hx, hy = ROBOT_FOOTPRINT_HALF_M
    hx += margin_m
    hy += margin_m
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    rect = np.array(
        [(c * u - s * v, s * u + c * v) for u, v in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]
    )
    box = np.array(
        [(0.0, travel_m), (-travel_m, travel_m), (-travel_m, -travel_m), (0.0, -travel_m)]
    )
    corners = (rect[:, None, :] + box[None, :, :]).reshape(-1, 2)
    hull = corners[ConvexHull(corners).vertices]
    ends = np.roll(hull, -1, axis=0)
    lengths = np.hypot(*(ends - hull).T)
    counts = np.maximum(np.ceil(lengths / OUTLINE_SPACING_M - 1e-9).astype(int), 1)
    pts = [
        a + (b - a) * (np.arange(n)[:, None] / n)
        for a, b, n in zip(hull, ends, counts, strict=True)
    ]
    out = np.concatenate(pts)
    out.setflags(write=False)
    return out, 0.5 * float(np.max(lengths / counts))


def swept_by_outline(
    sweep: ClearanceMap,
    fr: JumpFrame,
    ax_df: Axis,
    ax_pf: Axis,
    margin_m: float,
    travel_m: float,
    at_most: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """The swept region's clearance on (d_f, psi_f) from its outline (`swept_outline`):
    where no disallowed region is enclosed by allowed cells, a region whose outline is clear
    is clear. With ``at_most`` (d_f, psi_f), only where it may come out below that: elsewhere
    a lower bound no smaller than ``at_most`` stands in (the map's value at the rest CoM less
    sqrt(2) times the outline's reach: the bilinear map changes by at most 1 per metre along
    each axis), so ``min(at_most, result)`` is exact where the region is mostly far from
    anything tall, at a fraction of the work."""
    c, s = fr.normal_world
    ox, oy = fr.origin_world_m
    d = ax_df.points()
    # Poses at the rest CoMs with the frame's yaw: the samples are in the jump frame.
    poses = np.column_stack([ox + d * c, oy + d * s, np.full(len(d), fr.yaw_rad)])
    at_rest = sweep(poses[:, 0], poses[:, 1])
    regions, reach, cover = _swept_outlines(tuple(ax_pf.points().tolist()), margin_m, travel_m)
    out = at_rest[:, None] - math.sqrt(2.0) * reach[None, :] - cover[None, :]
    need = np.ones(out.shape, dtype=bool) if at_most is None else out < at_most
    if need.any():
        out[need] = sweep.region_clearances(poses, regions, need)[need]
    return out


@functools.lru_cache(maxsize=64)
def _swept_outlines(
    psis: tuple[float, ...], margin_m: float, travel_m: float
) -> tuple[list[tuple[FloatArray, float]], FloatArray, FloatArray]:
    """`swept_outline` at each yaw, how far each reaches from the rest CoM and its cover."""
    regions = [swept_outline(psi, margin_m, travel_m) for psi in psis]
    reach = np.array([float(np.max(np.hypot(pts[:, 0], pts[:, 1]))) for pts, _ in regions])
    cover = np.array([c for _, c in regions])
    reach.setflags(write=False)
    cover.setflags(write=False)
    return regions, reach, cover


def swept_by_translations(
    cmap: ClearanceMap,
    samples: FloatArray,
    cover_m: float,
    fr: JumpFrame,
    ax_df: Axis,
    ax_pf: Axis,
    travel_m: float,
    at_most: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """The swept region's clearance on (d_f, psi_f) as the least over footprints (``samples``
    across the whole rectangle where there are islands) at sampled touchdown CoMs: the d_f
    axis continued k steps back (negative d_f: behind the edge) times lateral offsets; for
    each d_f the least over it and the k points before it, less the radius the sampled
    translations cover.

    With ``at_most`` (d_f, psi_f), a footprint is computed only where it may bring a result
    below that: elsewhere a lower bound of it stands in (the map's value at its CoM less
    the map's slope bound times the samples' reach), so ``min(at_most, result)`` is exact
    (a result below ``at_most`` is the least of footprints computed in full; one at or
    above it stays there) at a fraction of the work where the islands lie away from the
    landing."""
    back, offsets, cover = _travel_steps(travel_m, ax_df)
    d_back = ax_df.lo + ax_df.step * np.arange(-back, ax_df.n, dtype=np.float64)
    grids = [grid_poses(fr, d_back, ax_pf, 1.0, float(y)) for y in offsets]
    shape = grids[0][1]  # (back + n, psi_f)
    poses = np.concatenate([g for g, _ in grids])
    if at_most is None:
        values = cmap.footprint_clearance(poses, samples, cover_m)
    else:
        reach = float(np.max(np.hypot(samples[:, 0], samples[:, 1])))
        values = cmap(poses[:, 0], poses[:, 1]) - cmap.lipschitz_per_m * reach - 1e-9 - cover_m
        # A footprint at d_back index j reaches the results of the d_f rows j - back .. j:
        # it is needed where its bound lies below the largest ``at_most`` among them.
        padded = np.full((back + ax_df.n + back, at_most.shape[1]), -np.inf)
        padded[back : back + ax_df.n] = at_most
        reached = np.max([padded[j : j + shape[0]] for j in range(back + 1)], axis=0)
        need = values - cover < np.tile(reached.reshape(-1), len(offsets))
        if need.any():
            values[need] = cmap.footprint_clearance(poses[need], samples, cover_m)
    at_box = np.min(values.reshape(len(offsets), *shape), axis=0)
    out: NDArray[np.float64] = (
        np.min([at_box[j : j + ax_df.n] for j in range(back + 1)], axis=0) - cover
    )
    return out


def grid_poses(
    fr: JumpFrame, d_points: FloatArray, yaw_axis: Axis, sign: float, lateral_m: float = 0.0
) -> tuple[FloatArray, tuple[int, int]]:
    """World poses (n, 3) of CoMs at ``sign * d`` along the jump frame's normal (and
    ``lateral_m`` along its y), turned by each yaw of ``yaw_axis``, and the grid's shape
    (d, yaw) they ravel."""
    c, s = fr.normal_world
    ox, oy = fr.origin_world_m
    d, psi = np.meshgrid(d_points, yaw_axis.points(), indexing="ij")
    x = sign * d.ravel()
    poses = np.column_stack(
        [ox + x * c - lateral_m * s, oy + x * s + lateral_m * c, fr.yaw_rad + psi.ravel()]
    )
    return poses, (d.shape[0], d.shape[1])


def _flight_relevant(
    takeoff_c: NDArray[np.float64], landing_c: NDArray[np.float64], sweep_c: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """The (d_i, psi_i, psi_f) grid points where the flight term can decide F: the take-off
    term holds at (d_i, psi_i), the landing term at some d_f for psi_f and the sweep term at
    (psi_i, psi_f), or a neighbour's does (one grid step, so that the term's own boundary is
    exact up to theirs). Elsewhere F is outside already whatever this term says: a point
    there counts as inside it, which moves none of F's distances (F at a point is at most
    its distance to any point outside another term)."""
    ring = np.ones((3, 3), dtype=bool)
    ok_t = ndimage.binary_dilation(takeoff_c >= 0.0, structure=ring)
    ok_l = ndimage.binary_dilation((landing_c >= 0.0).any(axis=0), structure=np.ones(3, bool))
    ok_s = ndimage.binary_dilation(sweep_c >= 0.0, structure=ring)
    out: NDArray[np.bool_] = ok_t[:, :, None] & ok_l[None, None, :] & ok_s[None, :, :]
    return out


def _landing_df_range(landing_c: NDArray[np.float64], ax_df: Axis) -> tuple[FloatArray, FloatArray]:
    """Per psi_f of the grid, the least and greatest d_f the landing term allows (clearance
    >= 0); the whole axis where it allows none (the flight term is not needed there, and the
    whole axis is the conservative choice)."""
    d = ax_df.points()
    ok = landing_c >= 0.0  # (d_f, psi_f)
    any_ok = ok.any(axis=0)
    lo = np.where(any_ok, np.min(np.where(ok, d[:, None], np.inf), axis=0), ax_df.lo)
    hi = np.where(any_ok, np.max(np.where(ok, d[:, None], -np.inf), axis=0), ax_df.hi)
    return lo, hi


def flight_clearance(
    cmap: ClearanceMap,
    islands: bool,
    fr: JumpFrame,
    axes: tuple[Axis, Axis, Axis, Axis],
    df_range: tuple[FloatArray, FloatArray],
    relevant: NDArray[np.bool_],
) -> NDArray[np.float64]:
    """The flight term's clearance (m) on the (d_i, psi_i, psi_f) grid (module doc), at the
    ``relevant`` points (`_flight_relevant`; elsewhere a positive value).

    The outlines are a measured bound of the robot's geometry, not an approximation of it as
    the standing footprint is: J_T's margin is not added to them (the tracking error is the
    sigmas'). Where the map is clear of the flight outline about every position of the
    path at any yaw, the term is clear everywhere and nothing more is computed; a position
    so clear takes that bound. At the others each outline's clearance is sampled at the
    CoM positions along the path (every `FLIGHT_PATH_STEP_M` from the farthest take-off to
    the crossing, and at each take-off of the d_i axis) and the yaws (every
    `FLIGHT_YAW_STEP_RAD`) that some band uses, less the radius that sampling covers; each
    grid point takes the least over its path's positions of the least over the yaws of its
    band there, from sparse tables of minima along the yaws (`kernels.flight_band_min`)."""
    ax_di, ax_pi, _, ax_pf = axes
    di = ax_di.points()
    xs = np.unique(np.concatenate([-di, -np.arange(0.0, ax_di.hi + 1e-9, FLIGHT_PATH_STEP_M)]))
    xs = xs[xs <= 0.0]
    pi, pf = ax_pi.points(), ax_pf.points()
    turn_max = float(np.max(np.abs(pf[None, :] - pi[:, None])))
    widen_max = max(FLIGHT_TURN_LAG, FLIGHT_TURN_LEAD) * turn_max + FLIGHT_YAW_TOL_RAD
    y_lo = min(ax_pi.lo, ax_pf.lo) - widen_max
    n_yaw = math.ceil((max(ax_pi.hi, ax_pf.hi) + widen_max - y_lo) / FLIGHT_YAW_STEP_RAD) + 1
    yaws = y_lo + FLIGHT_YAW_STEP_RAD * np.arange(n_yaw)
    c, s = fr.normal_world
    ox, oy = fr.origin_world_m
    step_x = float(np.max(np.diff(xs), initial=0.0))
    shape = (ax_di.n, ax_pi.n, ax_pf.n)
    envelopes = (ROBOT_STANCE_OUTLINE_M, ROBOT_FLIGHT_OUTLINE_M)
    widest_r = float(np.max(np.hypot(*np.asarray(ROBOT_FLIGHT_OUTLINE_M).T)))
    at_com = cmap(ox + xs * c, oy + xs * s) - widest_r - 0.5 * step_x
    if at_com.min() >= 0.0:  # clear of the robot at every yaw: so is the term
        return np.full(shape, float(at_com.min()))
    df_lo, df_hi = df_range
    band = (float(y_lo), FLIGHT_YAW_STEP_RAD)
    slack = (FLIGHT_TURN_LAG, FLIGHT_TURN_LEAD, FLIGHT_TURN_COUNTER, FLIGHT_TURN_LEAD_FROM)
    tol = (slack, FLIGHT_YAW_TOL_RAD)
    spread = (ROBOT_SPREAD_MAX_M, ROBOT_SPREAD_PER_M, 0.5 * step_x, FLIGHT_FROM_TRAVEL_M)
    # A position clear of the flight outline at every yaw takes that bound as its clearance
    # (>= 0: the sign is exact, the distances there at most too small).
    clear = at_com >= 0.0
    grid_axes = (spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear)
    needed = kernels.flight_needed(*grid_axes, *band, n_yaw, *tol)
    n_lv = max(1, n_yaw.bit_length())
    tables = np.full((2, n_lv, len(xs), n_yaw), np.inf)
    tables[:, :, clear, :] = at_com[clear][None, None, :, None]
    for e, envelope in enumerate(envelopes):
        # In C order: yaw by yaw at each position, where the footprint kernel skips most
        # samples (`kernels.footprint_min`).
        jj, yy_i = np.nonzero(needed[e])
        if not len(jj):
            continue
        samples, cover = envelope_samples(islands, envelope)
        radius = float(np.max(np.hypot(*np.asarray(envelope).T)))
        between = 0.5 * step_x + 0.5 * FLIGHT_YAW_STEP_RAD * radius
        poses = np.column_stack([ox + xs[jj] * c, oy + xs[jj] * s, fr.yaw_rad + yaws[yy_i]])
        clearance = cmap.footprint_clearance(poses, samples, cover)
        tables[e, 0, jj, yy_i] = clearance - between + FLIGHT_BRUSH_M
        for lv in range(1, n_lv):
            w = 1 << (lv - 1)
            tables[e, lv, ~clear, : n_yaw - w] = np.minimum(
                tables[e, lv - 1, ~clear, : n_yaw - w], tables[e, lv - 1, ~clear, w:]
            )
    out: NDArray[np.float64] = kernels.flight_band_min(tables, *grid_axes, *band, *tol)
    # Elsewhere another term is outside already: there this one counts as inside (module doc).
    finite = out[np.isfinite(out)]
    out[~np.isfinite(out)] = max(1.0, float(finite.max()) if finite.size else 1.0)
    return out
