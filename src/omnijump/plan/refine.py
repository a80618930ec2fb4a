"""Refinement (paper Section V-C): the coarse path turned into a walk-and-jump `Plan`.

- Every jump edge of the coarse path becomes a jump by the robust selection at its crossing
  (the PIA by default; `omnijump.robust`). Of the selected jump and its mirror image (the
  classifier is left-right symmetric) the one whose take-off heading is nearer the heading
  the robot arrives with is kept when both have the margin to within the tolerance: a robot
  walking along a corridor cannot turn round in it.
- When J_FA is empty at a crossing, two points of the same edge nearer its middle are tried
  (near an edge's end there is often no room to land); when all three are empty the
  crossing is forbidden and the coarse planner runs again, up to ``max_attempts`` times and
  within the time limit. Every plan returned has passed `Plan.verify`'s geometric checks;
  a refined path that fails them (the relaxed coarse footprint is a disc, the verified one
  the full rectangle) is dropped and the coarse planner tries again.
- Walking vertices are pushed away from the surface's boundary by gradient ascent on its
  clearance field (a few 1 cm steps while the vertex has less than ``push_target_m`` of room
  and the legs beside it stay valid); the walk before a jump ends at its take-off pose, the
  walk after it starts at its landing pose. Each leg is walked straight at one yaw (facing
  along it where the footprint has room, else side-stepping at the current yaw, else at the
  walk's final yaw), turning in place between legs; the last waypoint of a walk takes the
  take-off (or goal) yaw.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.geometry import wrap_angle_rad
from omnijump.jump.params import JumpParams
from omnijump.plan.coarse import (
    CoarseParams,
    CoarsePath,
    Forbidden,
    TerrainIndex,
    _Checker,
    plan_coarse,
)
from omnijump.plan.plan import JumpSegment, Plan, Pose, WalkSegment, walk_is_clear, walk_map
from omnijump.robust.select import JumpSelection, JumpSelector
from omnijump.robust.terrain_set import ClearanceMap, crossing_on_edge
from omnijump.terrain.surfaces import Terrain

JUMP_MODES = ("omni", "sagittal", "frontal")


@dataclass(frozen=True)
class PlanResult:
    found: bool
    plan: Plan | None
    reason: str  # "" when found; else "unreachable", "too high", "time-out" with detail
    attempts: int
    planning_time_s: float
    coarse: tuple[CoarsePath, ...]


def _heading(a: np.ndarray, b: np.ndarray, default: float) -> float:
    d = b - a
    return math.atan2(d[1], d[0]) if float(np.hypot(*d)) > 1e-9 else default


def _push(index: TerrainIndex, checker: _Checker, pts: np.ndarray, target_m: float) -> np.ndarray:
    """Move interior vertices up their surface's clearance gradient (1 cm steps)."""
    out = pts.copy()
    eps = 0.01
    for k in range(1, len(out) - 1):
        sid = int(index.surface_at(out[k : k + 1, 0], out[k : k + 1, 1])[0])
        if sid < 0:
            continue
        for _ in range(10):
            x, y = out[k]
            c = index.clearance(sid, np.array([x]), np.array([y]))[0]
            if c >= target_m:
                break
            gx = (index.clearance(sid, np.array([x + eps]), np.array([y]))[0] - c) / eps
            gy = (index.clearance(sid, np.array([x]), np.array([y + eps]))[0] - c) / eps
            g = math.hypot(gx, gy)
            if g < 1e-9:
                break
            cand = out[k] + 0.01 * np.array([gx, gy]) / g
            before, after = out[k - 1], out[k + 1]
            ok_in = checker.classify(before, cand)
            ok_out = checker.classify(cand, after)
            if ok_in is None or ok_out is None or ok_in[0] != "walk" or ok_out[0] != "walk":
                break
            out[k] = cand
    return out


def _choose(
    sel: JumpSelection, arrival_yaw: float, tol: float, departure_yaw: float | None = None
) -> tuple[JumpParams, float] | None:
    """The selected jump or its mirror image: the one starting nearer the arrival heading
    (and, given ``departure_yaw``, landing nearer it: the goal's yaw after the last jump, so
    that a robot on a shallow ledge need not turn round)."""
    if sel.params is None or sel.feasible_set is None:
        return None
    p = sel.params
    frame_yaw = sel.crossing.frame.yaw_rad
    options = [(p, sel.gamma_sigma)]
    mirror = p.mirrored()
    g = float(
        sel.feasible_set.value(
            np.array([[mirror.d_i_m, mirror.psi_i_rad, mirror.d_f_m, mirror.psi_f_rad]])
        )[0]
    )
    # After the last jump a robot that lands facing away from the goal's yaw may have no
    # room to turn round: there any feasible mirror is an option, margin or not.
    if g >= sel.gamma_sigma - tol or (departure_yaw is not None and g > 0):
        options.append((mirror, g))

    def turns(o: tuple[JumpParams, float]) -> float:
        total = abs(wrap_angle_rad(frame_yaw + o[0].psi_i_rad - arrival_yaw))
        if departure_yaw is not None:
            total += abs(wrap_angle_rad(frame_yaw + o[0].psi_f_rad - departure_yaw))
        return total

    return min(options, key=turns)


def make_plan(
    terrain: Terrain,
    start: Pose,
    goal_xy: tuple[float, float],
    selector: JumpSelector,
    *,
    jumps: str = "omni",
    selection: str = "pia",
    seed: int = 0,
    time_limit_s: float = 2.0,
    max_attempts: int = 24,
    goal_yaw: float | None = None,
    scene_name: str = "",
    coarse_params: CoarseParams | None = None,
    push_target_m: float = 0.25,
) -> PlanResult:
    if jumps not in JUMP_MODES:
        raise InvalidInputError("jumps", jumps, f"one of {', '.join(JUMP_MODES)}")
    if not (math.isfinite(time_limit_s) and time_limit_s > 0):
        raise InvalidInputError("time_limit_s", time_limit_s, "a positive number of seconds")
    method = selection if jumps == "omni" else jumps
    pr = coarse_params or CoarseParams()
    index = TerrainIndex(terrain)
    t0 = time.perf_counter()
    if not index.valid(np.array([start[0]]), np.array([start[1]]), pr.relaxed_radius_m)[0]:
        raise InvalidInputError(
            "start",
            tuple(round(v, 3) for v in start),
            f"a pose on a flat surface with {pr.relaxed_radius_m} m of room around it",
        )
    if not index.valid(np.array([goal_xy[0]]), np.array([goal_xy[1]]), pr.relaxed_radius_m)[0]:
        reason = _why_unreachable(terrain, index, goal_xy, pr)
        return PlanResult(False, None, reason, 0, time.perf_counter() - t0, ())
    s_start = int(index.surface_at(np.array([start[0]]), np.array([start[1]]))[0])
    s_goal = int(index.surface_at(np.array([goal_xy[0]]), np.array([goal_xy[1]]))[0])
    if s_goal not in reachable_surfaces(terrain, s_start, pr):
        reason = _why_unreachable(terrain, index, goal_xy, pr)
        return PlanResult(False, None, reason, 0, time.perf_counter() - t0, ())
    forbidden: list[Forbidden] = []
    coarse_paths: list[CoarsePath] = []
    rejected: list[str] = []
    rejected_geometry: list[str] = []
    verify_cache: dict[tuple[int, ...], ClearanceMap] = {}
    attempt = 0
    while attempt < max_attempts:
        attempt += 1
        left = time_limit_s - (time.perf_counter() - t0)
        if left <= 0:
            break
        coarse = plan_coarse(
            terrain, start[:2], goal_xy, pr, tuple(forbidden), left, seed + attempt - 1, index
        )
        if coarse is None:
            break
        coarse_paths.append(coarse)
        checker = _Checker(index, pr, tuple(forbidden))
        pts = _push(index, checker, coarse.points_world_m, push_target_m)
        segments: list[WalkSegment | JumpSegment] = []
        walk_xy: list[tuple[float, float]] = [(start[0], start[1])]
        first_yaw = start[2]
        failed = False
        for k, kind in enumerate(coarse.kinds):
            b = (float(pts[k + 1][0]), float(pts[k + 1][1]))
            if kind == "walk":
                walk_xy.append(b)
                continue
            crossing_k = coarse.crossings[k]
            assert crossing_k is not None
            edge_k, point = crossing_k
            arrival = first_yaw
            if len(walk_xy) > 1:
                arrival = _heading(np.array(walk_xy[-2]), np.array(walk_xy[-1]), first_yaw)
            # The coarse crossing, else points of the same edge towards its middle (a
            # crossing near an edge's end often leaves no room to land).
            for at in _slides(terrain, edge_k, point):
                crossing = crossing_on_edge(terrain, edge_k, at)
                sel = selector.select(terrain, crossing, method, seed=seed)
                last_jump = all(kd == "walk" for kd in coarse.kinds[k + 1 :])
                chosen = _choose(
                    sel, arrival, selector.tolerance_sigma, goal_yaw if last_jump else None
                )
                if chosen is not None:
                    break
            if chosen is None:
                forbidden.append(Forbidden(edge_k, point))
                rejected.append(f"edge {edge_k} at ({point[0]:.2f}, {point[1]:.2f}): {sel.reason}")
                failed = True
                break
            params, gamma = chosen
            e = crossing.edge
            assert e.to_surface is not None  # crossings are between surfaces
            jump = JumpSegment(
                e.from_surface,
                e.to_surface,
                (e.start_world_m, e.end_world_m),
                crossing.frame,
                params,
                gamma,
            )
            takeoff, landing = jump.takeoff, jump.landing
            if math.dist(walk_xy[-1], takeoff[:2]) > 1e-9:
                walk_xy.append(takeoff[:2])
            segments.append(_walk(index, walk_xy, first_yaw, takeoff[2], terrain, verify_cache))
            segments.append(jump)
            walk_xy = [landing[:2]]
            first_yaw = landing[2]
        if failed:
            continue
        if math.dist(walk_xy[-1], goal_xy) > 1e-9:
            walk_xy.append((float(goal_xy[0]), float(goal_xy[1])))
        last_yaw = goal_yaw
        if last_yaw is None:
            last_yaw = (
                _heading(np.array(walk_xy[-2]), np.array(walk_xy[-1]), first_yaw)
                if len(walk_xy) > 1
                else first_yaw
            )
        segments.append(_walk(index, walk_xy, first_yaw, last_yaw, terrain, verify_cache))
        # A walk of one waypoint that does not turn is no walk (a jump right at the start).
        segments = [
            sg
            for sg in segments
            if not (
                isinstance(sg, WalkSegment) and len(sg.waypoints) == 1 and sg is not segments[-1]
            )
        ]
        candidate = Plan(scene_name, start, goal_xy, tuple(segments))
        check = candidate.verify(terrain, cache=verify_cache, check_jfa=False)
        if not check.ok:  # the relaxed coarse path left too little room: try another one
            rejected_geometry.append(check.problems[0])
            continue
        elapsed = time.perf_counter() - t0
        plan = dataclasses.replace(
            candidate,
            stats={
                "planning_time_s": round(elapsed, 5),
                "attempts": attempt,
                "coarse_time_s": round(sum(c.time_s for c in coarse_paths), 5),
                "jump_method": method,
                "seed": seed,
            },
        )
        return PlanResult(True, plan, "", attempt, elapsed, tuple(coarse_paths))
    elapsed = time.perf_counter() - t0
    if rejected_geometry and not rejected:
        reason = (
            "unreachable: no coarse path left the robot room to walk it ("
            + rejected_geometry[0]
            + ")"
        )
    elif rejected:
        reason = (
            "unreachable: every crossing tried had an empty J_FA (" + "; ".join(rejected[:3]) + ")"
        )
    elif elapsed >= time_limit_s:
        reason = f"time-out: no coarse path within {time_limit_s:g} s"
    else:
        reason = _why_unreachable(terrain, index, goal_xy, pr)
    return PlanResult(False, None, reason, attempt, elapsed, tuple(coarse_paths))


def _slides(terrain: Terrain, edge_k: int, point: tuple[float, float]) -> list[tuple[float, float]]:
    """The crossing point, then 40 % and 100 % of the way to the edge's middle."""
    e = terrain.edges[edge_k]
    mid = np.asarray(e.midpoint_world_m)
    p = np.asarray(point)
    out = [point]
    for f in (0.4, 1.0):
        q = p + f * (mid - p)
        if float(np.linalg.norm(q - p)) > 0.05:
            out.append((float(q[0]), float(q[1])))
    return out


def _walk(
    index: TerrainIndex,
    xy: list[tuple[float, float]],
    first_yaw: float,
    last_yaw: float,
    terrain: Terrain,
    cache: dict[tuple[int, ...], ClearanceMap],
) -> WalkSegment:
    """Waypoints (x, y, yaw) through ``xy``, from ``first_yaw`` to ``last_yaw``.

    The robot walks omnidirectionally. For each leg it turns in place (or not) and walks
    straight at one yaw: facing along the leg where the footprint stays clear, else keeping
    the yaw it has (a side-step, where there is no room to turn), else already at the walk's
    final yaw; the first of these whose footprint stays clear along the leg is taken.
    """
    sid = int(index.surface_at(np.array([xy[0][0]]), np.array([xy[0][1]]))[0])
    cmap = walk_map(terrain, sid, cache) if sid >= 0 else None
    poses: list[Pose] = [(float(xy[0][0]), float(xy[0][1]), float(first_yaw))]
    for i in range(len(xy) - 1):
        a, b = np.array(xy[i]), np.array(xy[i + 1])
        here = poses[-1][2]
        options = [_heading(a, b, here), here, float(last_yaw)]
        chosen = options[0]
        for yaw in options:
            leg: tuple[Pose, ...] = (
                poses[-1],
                (float(a[0]), float(a[1]), yaw),
                (float(b[0]), float(b[1]), yaw),
            )
            if cmap is None or walk_is_clear(cmap, leg):
                chosen = yaw
                break
        if abs(wrap_angle_rad(chosen - here)) > 1e-9:
            poses.append((float(a[0]), float(a[1]), chosen))
        poses.append((float(b[0]), float(b[1]), chosen))
    if abs(wrap_angle_rad(last_yaw - poses[-1][2])) > 1e-9:
        poses.append((poses[-1][0], poses[-1][1], float(last_yaw)))
    return WalkSegment(sid, float(index.heights[sid]) if sid >= 0 else math.nan, tuple(poses))


def reachable_surfaces(terrain: Terrain, start_surface: int, pr: CoarseParams) -> set[int]:
    """Surfaces reachable from ``start_surface`` by the coarse rules' edges alone: a walk
    step either way, or a jump up of at most ``max_jump_height_m`` (a necessary condition:
    room on the surfaces is checked by the planner)."""
    seen = {start_surface}
    todo = [start_surface]
    while todo:
        a = todo.pop()
        for e in terrain.edges:
            if e.from_surface != a or e.to_surface is None or e.to_surface in seen:
                continue
            dh = e.height_diff_m
            if abs(dh) <= pr.max_walk_step_m or 0 < dh <= pr.max_jump_height_m:
                seen.add(e.to_surface)
                todo.append(e.to_surface)
    return seen


def _why_unreachable(
    terrain: Terrain, index: TerrainIndex, goal_xy: tuple[float, float], pr: CoarseParams
) -> str:
    sid = int(index.surface_at(np.array([goal_xy[0]]), np.array([goal_xy[1]]))[0])
    if sid < 0:
        return "too high: the goal is not on a surface the robot can stand on (an obstacle)"
    if not index.valid(np.array([goal_xy[0]]), np.array([goal_xy[1]]), pr.relaxed_radius_m)[0]:
        return f"unreachable: the goal has less than {pr.relaxed_radius_m} m of room on its surface"
    ups = [e for e in terrain.edges if e.to_surface == sid]
    if ups and all(e.height_diff_m > pr.max_jump_height_m for e in ups):
        return (
            f"too high: every way onto the goal's surface climbs more than {pr.max_jump_height_m} m"
        )
    return "unreachable: no coarse path connects start and goal (drops are not jumped)"
