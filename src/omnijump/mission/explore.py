"""Where to go while the goal is unseen, and when a new map calls for a new plan.

**Exploring.** A goal whose cell lies on no known surface cannot be planned to. The robot
then plans to a *viewpoint*: on each surface of the map, the cell with room for the
standing robot facing any way (``room_m`` from the surface's border; or ``narrow_room_m``,
facing along a corridor, where such a cell is ``visited_radius_m`` nearer, and where the
standing footprint fits with that margin at one of 12 headings 15 degrees apart: at a
corridor's end a cell far enough from its sides can lie too near its end) nearest the goal,
not within ``visited_radius_m`` of a place it has already scanned from. Viewpoints from which
the camera can look down on the goal's area come first: the surface's height plus the
camera's height above it clears by ``view_margin_m`` the highest point seen on the rim of
the unknown region around the goal (`hidden_top_m`: whatever hides the goal is at least
that high, and a top above the camera is never seen). Then the rest; within each group,
the nearest to the goal first. The robot plans to the first viewpoint a plan reaches,
scans at every stop on the way, and plans again (to the goal once its surface is seen);
it gives up when no viewpoint is left or after the run's replanning budget.

**Replanning** (`map_change`): after each scan the map is segmented again and the plan's
remaining part is read on it (`transfer.transfer_plan`) and verified (`Plan.verify`):
a walk or a footprint that lost its support, an edge that moved or vanished, a jump no
longer in J_FA: replan. So does a surface of at least ``min_area_m2`` that the plan's map
did not hold (half of it or more new), and, while exploring, the goal's surface coming into
view (on no surface of the plan's map, on one now) or a viewpoint appearing that is at least
``visited_radius_m`` nearer the goal than the plan's (the map grows at every stop: a new
plan for each bit of it would only shuffle the robot), and not on a surface where a plan
to a viewpoint was not found before (it would call for the same failed plan at every
stop). Those
last three are opportunities, not faults: where the plan's remainder still holds on the new
map and no new plan is found, the robot goes on with the remainder (`MapChange.kept`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from shapely.ops import unary_union

from omnijump.geometry import FloatArray
from omnijump.mission.transfer import label_at, transfer_plan
from omnijump.plan.plan import JumpSegment, Plan, Segment
from omnijump.robust.terrain_set import ClearanceMap, footprint_samples
from omnijump.terrain.fusion import FusedMap
from omnijump.terrain.scene_file import ROBOT_FOOTPRINT_HALF_M
from omnijump.terrain.surfaces import Terrain


@dataclass(frozen=True)
class ExploreConfig:
    """The exploration's and the replanning's thresholds (module docstring)."""

    # The standing footprint's half diagonal and a margin: room to stand facing any way.
    room_m: float = math.hypot(*ROBOT_FOOTPRINT_HALF_M) + 0.03
    # Where a surface has no such room (a corridor): the half width and a margin, room to
    # stand facing along it.
    narrow_room_m: float = ROBOT_FOOTPRINT_HALF_M[1] + 0.03
    visited_radius_m: float = 0.4
    goal_area_m: float = 0.3
    view_margin_m: float = 0.05
    min_area_m2: float = 0.1
    max_viewpoints: int = 4


def hidden_top_m(fused: FusedMap, goal_xy: tuple[float, float], config: ExploreConfig) -> float:
    """The least height that hides the goal: the highest point seen on the rim of the
    unknown region around the goal (a cell known: the highest point within
    ``goal_area_m``)."""
    hm = fused.heightmap
    top = fused.top_heights_m
    if top is None:
        return -math.inf
    i, j, inside = hm.cell_index(*goal_xy)
    if not bool(inside):
        return -math.inf
    unknown = ~fused.known
    if unknown[int(i), int(j)]:
        pieces, _ = ndimage.label(unknown)
        region = pieces == pieces[int(i), int(j)]
        rim = ndimage.binary_dilation(region, iterations=2) & ~region
    else:
        xs, ys = hm.cell_centers_x_m(), hm.cell_centers_y_m()
        rim = np.hypot(xs[None, :] - goal_xy[0], ys[:, None] - goal_xy[1]) <= config.goal_area_m
    seen = top[rim]
    seen = seen[np.isfinite(seen)]
    return float(seen.max()) if seen.size else -math.inf


def viewpoints(
    fused: FusedMap,
    terrain: Terrain,
    goal_xy: tuple[float, float],
    eye_height_m: float,
    visited: Sequence[tuple[float, float]],
    config: ExploreConfig | None = None,
) -> list[tuple[float, float]]:
    """The places to explore from, best first (module docstring)."""
    c = config or ExploreConfig()
    hm = terrain.heightmap
    res = hm.resolution_m
    xs, ys = hm.cell_centers_x_m(), hm.cell_centers_y_m()
    gx, gy = goal_xy
    dist = np.hypot(xs[None, :] - gx, ys[:, None] - gy)
    goal_top = hidden_top_m(fused, goal_xy, c)
    free = np.ones(hm.shape, dtype=bool)
    for vx, vy in visited:
        free &= np.hypot(xs[None, :] - vx, ys[:, None] - vy) > c.visited_radius_m
    ranked: list[tuple[bool, float, tuple[float, float]]] = []
    for s in terrain.surfaces:
        mask = np.asarray(terrain.labels == s.id)
        room = ndimage.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1] * res
        best = None
        for need in (c.room_m, c.narrow_room_m):
            d = np.where((room >= need) & free, dist, np.inf)
            if need < c.room_m:
                d = _where_footprint_fits(
                    d, mask, hm.origin_m, res, need - ROBOT_FOOTPRINT_HALF_M[1]
                )
            k = int(np.argmin(d))
            # A narrow spot only when it is well nearer the goal than a roomy one.
            if np.isfinite(d.flat[k]) and (
                best is None or d.flat[k] < best[0] - c.visited_radius_m
            ):
                best = (float(d.flat[k]), k)
        if best is None:
            continue
        i, j = np.unravel_index(best[1], dist.shape)
        sees = s.height_m + eye_height_m >= goal_top + c.view_margin_m
        ranked.append((not sees, best[0], (float(xs[j]), float(ys[i]))))
    ranked.sort(key=lambda r: (r[0], r[1]))
    return [xy for _, _, xy in ranked[: c.max_viewpoints]]


NARROW_HEADINGS_RAD = np.arange(12) * (math.pi / 12)  # the footprint is symmetric under a half turn
NARROW_CANDIDATES = 400  # the nearest cells to the goal tried for a narrow viewpoint


def _where_footprint_fits(
    dist: FloatArray, mask: NDArray[np.bool_], origin_m: tuple[float, float], res: float,
    margin_m: float,
) -> FloatArray:  # fmt: skip
    """``dist`` (inf: no candidate) left finite only at the first cells, by distance, where
    the standing footprint fits on ``mask`` with ``margin_m`` to spare at one of
    `NARROW_HEADINGS_RAD`; of the `NARROW_CANDIDATES` nearest, only the nearest that fits."""
    flat = dist.ravel()
    order = np.argsort(flat, kind="stable")[:NARROW_CANDIDATES]
    order = order[np.isfinite(flat[order])]
    out = np.full(flat.shape, np.inf)
    if len(order) == 0:
        return out.reshape(dist.shape)
    x0, y0 = origin_m[0] + 0.5 * res, origin_m[1] + 0.5 * res
    cmap = ClearanceMap.from_mask(mask, x0, y0, res)
    i, j = np.unravel_index(order, dist.shape)
    n, m = len(order), len(NARROW_HEADINGS_RAD)
    poses = np.column_stack([
        np.repeat(x0 + j * res, m), np.repeat(y0 + i * res, m), np.tile(NARROW_HEADINGS_RAD, n),
    ])  # fmt: skip
    samples, cover = footprint_samples(0.0)
    fits = (cmap.footprint_clearance(poses, samples, cover) >= margin_m).reshape(n, m).any(axis=1)
    if fits.any():
        k = order[int(np.argmax(fits))]
        out[k] = flat[k]
    return out.reshape(dist.shape)


@dataclass(frozen=True)
class MapChange:
    """Why the new map calls for a new plan (empty: it does not), and the plan's remainder
    moved onto the new map where it still holds there (``kept``; None where it lost its
    support or nothing is left): what the robot goes on with when the new plan that an
    opportunity called for (a viewpoint nearer the goal, a surface that appeared) is not
    found."""

    reasons: tuple[str, ...]
    kept: Plan | None = None

    @property
    def replan(self) -> bool:
        return bool(self.reasons)


def remaining_plan(plan: Plan, segments: Sequence[Segment]) -> Plan | None:
    """``plan`` from ``segments`` on (None when nothing is left)."""
    if not segments:
        return None
    first = segments[0]
    start = first.takeoff if isinstance(first, JumpSegment) else first.waypoints[0]
    return replace(plan, start=start, segments=tuple(segments))


@dataclass(frozen=True)
class Exploring:
    """What an exploring plan heads for, and what ranks viewpoints (`viewpoints`)."""

    target_xy: tuple[float, float]
    eye_height_m: float
    visited: Sequence[tuple[float, float]]
    # Viewpoints a plan was asked for and not found: their surfaces offer no opportunity
    # again (a replan to one that stays out of reach only spends the budget), though a plan
    # may still be made to them when the robot plans for another reason.
    unreached: Sequence[tuple[float, float]] = ()


def map_change(
    rest: Plan | None,
    planned_on: tuple[FusedMap, Terrain],
    now: tuple[FusedMap, Terrain],
    goal_xy: tuple[float, float],
    exploring: Exploring | None = None,
    selector: Any | None = None,
    config: ExploreConfig | None = None,
) -> MapChange:
    """Whether the map ``now`` changes what ``rest`` (the plan's part still to do, made on
    the map ``planned_on``) relies on (module docstring); ``exploring``: the plan heads for
    a viewpoint; ``selector`` checks the jumps in J_FA (None: left out)."""
    c = config or ExploreConfig()
    (_, old), (new_map, new) = planned_on, now
    reasons: list[str] = []
    kept: Plan | None = None
    if rest is not None:
        moved = transfer_plan(rest, new)
        if isinstance(moved, str):
            reasons.append(f"the plan lost its support: {moved}")
        else:
            check = moved.verify(new, selector, check_jfa=selector is not None)
            if not check.ok:
                reasons.append(f"the plan lost its support: {check.problems[0]}")
            else:
                kept = moved
    before = unary_union([s.polygon_world_m for s in old.surfaces])
    for s in new.surfaces:
        if s.area_m2 < c.min_area_m2:
            continue
        fresh = s.polygon_world_m.difference(before).area
        if fresh >= 0.5 * s.area_m2:
            reasons.append(f"a surface appeared at {s.height_m:.2f} m ({s.area_m2:.2f} m2)")
    if exploring is not None:
        if label_at(new, *goal_xy) >= 0 and label_at(old, *goal_xy) < 0:
            reasons.append("the goal's surface came into view")
        # One viewpoint per surface; a surface where a plan to a viewpoint failed offers no
        # opportunity (a plan that could not reach one spot of it will not reach another).
        failed = {label_at(new, *xy) for xy in exploring.unreached} - {-1, -2, -3}
        best = [
            xy
            for xy in viewpoints(
                new_map, new, goal_xy, exploring.eye_height_m, exploring.visited, c
            )
            if label_at(new, *xy) not in failed
        ]
        now_m = math.dist(exploring.target_xy, goal_xy)
        if best and math.dist(best[0], goal_xy) <= now_m - c.visited_radius_m:
            reasons.append(
                f"a viewpoint {now_m - math.dist(best[0], goal_xy):.2f} m nearer the goal"
            )
    return MapChange(tuple(reasons), kept)
