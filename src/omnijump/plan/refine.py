"""Refinement (paper Section V-C): the coarse path turned into a walk-and-jump `Plan`.

- Every jump edge of the coarse path becomes a jump by the robust selection at its crossing
  (the PIA by default; `omnijump.robust`). Of the selected jump and its mirror image (the
  classifier is left-right symmetric) the one whose take-off heading is nearer the heading
  the robot arrives with is kept when both have the margin to within the tolerance: a robot
  walking along a corridor cannot turn round in it. Where the robot's footprint does not
  fit along the walk to that jump's take-off (a corridor narrower than the robot is long,
  J_FA's pole facing back the way it came), the other of the two where it lies in J_FA, and
  for the PIA the pole of J_FA among the take-off yaws within 90 degrees of the yaw the
  robot holds, are tried in turn; the first whose walk fits is kept.
- When J_FA is empty at a crossing, or (for the PIA and its sagittal and frontal
  restrictions) its jump lies less than ``deep_margin_sigma`` deep in it, two points of the
  same edge nearer its middle are tried (near an edge's end there is often no room to land)
  and the deepest jump kept; when all three are empty the
  crossing is forbidden and the coarse planner runs again, up to ``max_attempts`` times and
  within the time limit. When no coarse path is left, the search's last resort: the coarse
  paths that met such a crossing are refined again, reading at each such crossing points
  along the rest of its edge (15 cm apart, at most 12, nearest first) until one has a jump
  deep enough, else the deepest found. Every plan returned has passed `Plan.verify`'s
  geometric checks; a refined path that fails them (the relaxed coarse footprint is a disc,
  the verified one the full rectangle) is dropped and the coarse planner tries again.
- Walking vertices are pushed away from the surface's boundary by gradient ascent on its
  clearance field (a few 1 cm steps while the vertex has less than ``push_target_m`` of room
  and the legs beside it stay valid); the walk before a jump ends at its take-off pose, the
  walk after it starts at its landing pose (where the walk through the coarse path's
  vertex at the edge does not fit, straight from the vertex before it). Each leg is walked
  straight at one yaw (facing along it where the footprint has room, else side-stepping at
  the current yaw, else at the walk's final yaw), turning in place between legs; the last
  waypoint of a walk takes the take-off (or goal) yaw. A goal without a yaw ends facing
  along the last leg, or where the robot does not fit so, at the nearest heading (15
  degrees apart) that fits.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from omnijump.geometry import wrap_angle_rad
from omnijump.jump.params import JumpParams
from omnijump.plan.coarse import CoarsePath, Forbidden, TerrainIndex, _Checker
from omnijump.plan.options import PlanSettings, PlanTask, SelectionMethod
from omnijump.plan.plan import JumpSegment, Plan, Pose, WalkSegment, walk_is_clear, walk_map
from omnijump.robust.pia import pia_search
from omnijump.robust.reuse import PlanCache
from omnijump.robust.select import JumpSelection, JumpSelector
from omnijump.robust.terrain_set import ClearanceMap, crossing_on_edge
from omnijump.terrain.surfaces import Terrain


@dataclass(frozen=True)
class PlanContext:
    """What stays fixed while one plan is searched for: the terrain (and its index), the
    task, the settings and the clearance maps `Plan.verify` builds on the way."""

    terrain: Terrain
    index: TerrainIndex
    task: PlanTask
    settings: PlanSettings
    verify_cache: dict[tuple[int, ...], ClearanceMap]
    reuse: PlanCache | None = None  # what earlier plans computed (`robust.reuse`)
    # Read the rest of an edge where its crossing and the points towards its middle have no
    # jump (`_edge_scan`): the search's last resort, when no coarse path is left.
    scan_edges: bool = False


@dataclass(frozen=True)
class Rejection:
    """A crossing of the coarse path with no jump in J_FA (at it and the points tried
    towards its edge's middle): the next coarse path must avoid it."""

    crossing: Forbidden
    reason: str


@dataclass(frozen=True)
class Candidate:
    """One coarse path refined: a plan that passed `Plan.verify`'s geometric checks, or
    why there is none (a crossing with an empty J_FA, or the check's first problem)."""

    plan: Plan | None
    rejected: Rejection | None = None
    problem: str = ""

    @property
    def verified(self) -> bool:
        return self.plan is not None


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
    g = sel.feasible_set.margin_of(mirror)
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


def refine(
    coarse: CoarsePath,
    selector: JumpSelector,
    ctx: PlanContext,
    forbidden: tuple[Forbidden, ...],
) -> Candidate:
    """The coarse path as walks and jumps (the module docstring says how), checked."""
    task = ctx.task
    checker = _Checker(ctx.index, ctx.settings.coarse, forbidden)
    pts = _push(ctx.index, checker, coarse.points_world_m, ctx.settings.push_target_m)
    segments: list[WalkSegment | JumpSegment] = []
    walk_xy: list[tuple[float, float]] = [(task.start[0], task.start[1])]
    first_yaw = task.start[2]
    for k, kind in enumerate(coarse.kinds):
        if kind == "walk":
            walk_xy.append((float(pts[k + 1][0]), float(pts[k + 1][1])))
            continue
        crossing_k = coarse.crossings[k]
        assert crossing_k is not None  # a jump of the coarse path names its crossing
        arrival = first_yaw
        if len(walk_xy) > 1:
            arrival = _heading(np.array(walk_xy[-2]), np.array(walk_xy[-1]), first_yaw)
        last_jump = all(kd == "walk" for kd in coarse.kinds[k + 1 :])
        at = _jump_at(ctx, selector, crossing_k, arrival, last_jump)
        if isinstance(at, Rejection):
            return Candidate(None, at)
        walk, jump = _walk_to_jump(ctx, selector, at, walk_xy, first_yaw, arrival)
        segments += [walk, jump]
        walk_xy = [jump.landing[:2]]
        first_yaw = jump.landing[2]
    segments.append(_last_walk(ctx, walk_xy, first_yaw))
    # A walk of one waypoint that does not turn is no walk (a jump right at the start).
    segments = [
        sg
        for sg in segments
        if not (isinstance(sg, WalkSegment) and len(sg.waypoints) == 1 and sg is not segments[-1])
    ]
    candidate = Plan(task.scene_name, task.start, task.goal_xy, tuple(segments))
    check = candidate.verify(ctx.terrain, cache=ctx.verify_cache, check_jfa=False)
    if not check.ok:  # the relaxed coarse path left too little room
        return Candidate(None, problem=check.problems[0])
    return Candidate(candidate)


_BY_MARGIN = (SelectionMethod.PIA, SelectionMethod.SAGITTAL, SelectionMethod.FRONTAL)


def _jump_at(
    ctx: PlanContext,
    selector: JumpSelector,
    crossing_k: tuple[int, tuple[float, float]],
    arrival_yaw: float,
    last_jump: bool,
) -> tuple[JumpSegment, JumpSelection] | Rejection:
    """The selected jump at a coarse crossing, else at points of the same edge towards its
    middle (a crossing near an edge's end often leaves no room to land)."""
    terrain, settings = ctx.terrain, ctx.settings
    edge_k, point = crossing_k
    departure_yaw = ctx.task.goal_yaw_rad if last_jump else None
    # The methods that pick by J_FA's margin compare crossings by it; the baselines that do
    # not (J_T's pole, a uniform draw) keep the first point with a jump, as the paper does.
    deep = settings.deep_margin_sigma if settings.method in _BY_MARGIN else 0.0
    best: tuple[JumpSelection, tuple[JumpParams, float]] | None = None
    slides = _slides(terrain, edge_k, point)
    # With ``scan_edges``, where no jump is found near the crossing, the rest of the edge is
    # read before the crossing is given up: J_FA can be empty at the end of an edge the
    # coarse path crossed and not along a stretch of it (a map from scans cuts a long edge
    # into pieces whose middles miss that stretch). Only as the last resort: where the
    # crossing has no jump, usually the whole edge has none (a wall behind it), and reading
    # it costs a J_T a point.
    # With ``read_shallow_edges``, the rest is read also where the best jump near the
    # crossing is shallow (a map from scans: J_FA thin along most of a corridor's edge).
    read = ctx.scan_edges or settings.read_shallow_edges
    rest = _edge_scan(terrain, edge_k, slides) if read else []
    for at in (*slides, None, *rest):
        if at is None:
            if best is None and not ctx.scan_edges:
                break
            if best is not None and not (settings.read_shallow_edges and best[1][1] < deep):
                break
            continue
        crossing = crossing_on_edge(terrain, edge_k, at)
        sel = selector.select(
            terrain, crossing, settings.method.value, seed=settings.seed, cache=ctx.reuse
        )
        chosen = _choose(sel, arrival_yaw, selector.tolerance_sigma, departure_yaw)
        if chosen is not None and (best is None or chosen[1] > best[1][1]):
            best = (sel, chosen)
        # Deep enough where it is: the crossing stays where the coarse path put it.
        if best is not None and (deep == 0.0 or best[1][1] >= deep):
            break
    if best is None:
        return Rejection(
            Forbidden(edge_k, point),
            f"edge {edge_k} at ({point[0]:.2f}, {point[1]:.2f}): {sel.reason}",
        )
    return _segment(best[0], *best[1]), best[0]


def _segment(sel: JumpSelection, params: JumpParams, gamma: float) -> JumpSegment:
    """The jump ``params`` at the selection's crossing."""
    e = sel.crossing.edge
    assert e.to_surface is not None  # crossings are between surfaces
    return JumpSegment(
        e.from_surface,
        e.to_surface,
        (e.start_world_m, e.end_world_m),
        sel.crossing.frame,
        params,
        gamma,
    )


def _walk_to_jump(
    ctx: PlanContext,
    selector: JumpSelector,
    at: tuple[JumpSegment, JumpSelection],
    walk_xy: list[tuple[float, float]],
    first_yaw: float,
    arrival_yaw: float,
) -> tuple[WalkSegment, JumpSegment]:
    """The walk through ``walk_xy`` to the jump's take-off, and the jump.

    Where the footprint does not fit along that walk, the walk that leaves out the coarse
    path's last vertex (at the edge, often past the take-off); where neither fits, the
    other jumps at the crossing (`_other_jumps`) in turn, the first whose walk fits: a
    robot in a corridor narrower than it is long cannot turn round in it, and the pole of
    J_FA, or its mirror, may take off facing the way it came (a lateral jump's J_FA has a
    lobe on either side, and a scanned map's unequal sides make either the larger). Where
    none fits, the selected jump (the plan fails `Plan.verify` and the coarse planner tries
    again)."""
    jump, sel = at

    def walk_to(j: JumpSegment, xy: list[tuple[float, float]]) -> WalkSegment:
        if math.dist(xy[-1], j.takeoff[:2]) > 1e-9:
            xy = [*xy, j.takeoff[:2]]
        return _walk(ctx, xy, first_yaw, j.takeoff[2])

    # The coarse path's last vertex before a jump lies at the edge, usually past the
    # take-off the selection chose: walking there and back means turning round where there
    # is least room. Where that walk does not fit, the one straight from the vertex before.
    routes = [walk_xy] + ([walk_xy[:-1]] if len(walk_xy) > 1 else [])

    def fitting(j: JumpSegment) -> WalkSegment | None:
        for xy in routes:
            w = walk_to(j, xy)
            if _fits(ctx, w):
                return w
        return None

    walk = fitting(jump)
    if walk is not None:
        return walk, jump
    others = _other_jumps(
        sel, jump, selector.tolerance_sigma, (arrival_yaw, first_yaw), ctx.settings.method
    )
    for params, gamma in others:
        other = _segment(sel, params, gamma)
        other_walk = fitting(other)
        if other_walk is not None:
            return other_walk, other
    return walk_to(jump, walk_xy), jump


def _other_jumps(
    sel: JumpSelection,
    chosen: JumpSegment,
    tol: float,
    held_yaws: tuple[float, ...],
    method: SelectionMethod,
) -> Iterator[tuple[JumpParams, float]]:
    """Jumps other than ``chosen`` (with their J_FA margins), best first.

    The other of the selection and its mirror, where it lies in J_FA or has the chosen
    jump's margin to within ``tol`` (`_choose`'s rule, for a method whose jumps may lie
    outside J_FA). Then, for the PIA alone (the other methods' jumps are theirs to pick,
    the restricted ones' directions too), for each yaw the robot may hold on its way (the
    heading it arrives along, the yaw it started the walk with) the pole of J_FA among the
    take-off yaws within 90 degrees of it: the half it faces without turning round."""
    fa = sel.feasible_set
    assert fa is not None and sel.params is not None  # a jump was selected
    for p in (sel.params, sel.params.mirrored()):
        g = fa.margin_of(p)
        if p != chosen.params and (g > 0 or g >= chosen.gamma_sigma - tol):
            yield p, g
    if method is not SelectionMethod.PIA:
        return
    frame_yaw = sel.crossing.frame.yaw_rad
    for held in dict.fromkeys(held_yaws):
        centre = wrap_angle_rad(held - frame_yaw)  # psi_i facing the held yaw
        if abs(wrap_angle_rad(chosen.params.psi_i_rad - centre)) <= math.pi / 2:
            continue  # the chosen jump takes off in that half already
        for shift in (-2 * math.pi, 0.0, 2 * math.pi):  # the half may wrap round +-pi
            lo, hi = fa.box_lo.copy(), fa.box_hi.copy()
            lo[1] = max(lo[1], centre - math.pi / 2 + shift)
            hi[1] = min(hi[1], centre + math.pi / 2 + shift)
            if lo[1] > hi[1]:
                continue
            r = pia_search(fa, lo, hi, tolerance_sigma=tol)
            if not r.empty and r.x is not None and r.gamma_sigma > 0:
                yield JumpParams(fa.h_obs_m, *(float(v) for v in r.x)), r.gamma_sigma


def _last_walk(
    ctx: PlanContext, walk_xy: list[tuple[float, float]], first_yaw: float
) -> WalkSegment:
    """The walk from the last landing (or the start) to the goal, ending at the goal's yaw
    or, where it has none, facing along the last leg."""
    goal_xy = ctx.task.goal_xy
    if math.dist(walk_xy[-1], goal_xy) > 1e-9:
        walk_xy = [*walk_xy, (float(goal_xy[0]), float(goal_xy[1]))]
    if ctx.task.goal_yaw_rad is not None:
        return _walk(ctx, walk_xy, first_yaw, ctx.task.goal_yaw_rad)
    along = (
        _heading(np.array(walk_xy[-2]), np.array(walk_xy[-1]), first_yaw)
        if len(walk_xy) > 1
        else first_yaw
    )
    walk = _walk(ctx, walk_xy, first_yaw, along)
    if _fits(ctx, walk):
        return walk
    # A free goal where the robot does not fit facing along its last leg (a ledge narrower
    # than it is long): the heading nearest that one, 15 degrees apart, that fits.
    for k in sorted(range(1, 24), key=lambda k: min(k, 24 - k)):
        other = _walk(ctx, walk_xy, first_yaw, wrap_angle_rad(along + math.radians(15 * k)))
        if _fits(ctx, other):
            return other
    return walk


def _fits(ctx: PlanContext, walk: WalkSegment) -> bool:
    """Whether the footprint stays clear along the walk (`Plan.verify`'s check of it)."""
    if walk.surface < 0:
        return False
    cmap = walk_map(ctx.terrain, walk.surface, ctx.verify_cache, ctx.index)
    return walk_is_clear(cmap, walk.waypoints)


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


EDGE_SCAN_SPACING_M = 0.15  # about a third of the robot's length: J_FA's stretches are longer
EDGE_SCAN_MAX_POINTS = 12  # bounds a failing crossing's cost (a J_T each, 20-50 ms)


def _edge_scan(
    terrain: Terrain, edge_k: int, tried: list[tuple[float, float]]
) -> list[tuple[float, float]]:
    """Points along the whole edge, ``EDGE_SCAN_SPACING_M`` apart (at most
    ``EDGE_SCAN_MAX_POINTS``, spread evenly on a longer edge), nearest the first of
    ``tried`` first, leaving out those within 5 cm of one tried."""
    e = terrain.edges[edge_k]
    a, b = np.asarray(e.start_world_m), np.asarray(e.end_world_m)
    n = min(
        EDGE_SCAN_MAX_POINTS, max(1, math.ceil(float(np.linalg.norm(b - a)) / EDGE_SCAN_SPACING_M))
    )
    pts = [a + (b - a) * (i + 0.5) / n for i in range(n)]
    done = np.asarray(tried, dtype=float).reshape(-1, 2)
    pts = [q for q in pts if float(np.min(np.linalg.norm(done - q, axis=1))) > 0.05]
    pts.sort(key=lambda q: float(np.linalg.norm(q - done[0])))
    return [(float(q[0]), float(q[1])) for q in pts]


def _walk(
    ctx: PlanContext, xy: list[tuple[float, float]], first_yaw: float, last_yaw: float
) -> WalkSegment:
    """Waypoints (x, y, yaw) through ``xy``, from ``first_yaw`` to ``last_yaw``.

    The robot walks omnidirectionally. For each leg it turns in place (or not) and walks
    straight at one yaw: facing along the leg where the footprint stays clear, else keeping
    the yaw it has (a side-step, where there is no room to turn), else already at the walk's
    final yaw; the first of these whose footprint stays clear along the leg is taken.
    """
    index = ctx.index
    sid = int(index.surface_at(np.array([xy[0][0]]), np.array([xy[0][1]]))[0])
    cmap = walk_map(ctx.terrain, sid, ctx.verify_cache, ctx.index) if sid >= 0 else None
    poses: list[Pose] = [(float(xy[0][0]), float(xy[0][1]), float(first_yaw))]
    for i in range(len(xy) - 1):
        a, b = np.array(xy[i]), np.array(xy[i + 1])
        here = poses[-1][2]
        options = [_heading(a, b, here), here, float(last_yaw)]
        chosen = options[0]
        last_leg = i == len(xy) - 2
        for yaw in options:
            leg: tuple[Pose, ...] = (
                poses[-1],
                (float(a[0]), float(a[1]), yaw),
                (float(b[0]), float(b[1]), yaw),
            )
            if last_leg:
                # The turn in place to the walk's final yaw at its end belongs to the leg:
                # a robot that walks up to a face nose first may have no room to turn
                # there (a take-off side-on 25 cm from a step).
                leg = (*leg, (float(b[0]), float(b[1]), float(last_yaw)))
            if cmap is None or walk_is_clear(cmap, leg):
                chosen = yaw
                break
        if abs(wrap_angle_rad(chosen - here)) > 1e-9:
            poses.append((float(a[0]), float(a[1]), chosen))
        poses.append((float(b[0]), float(b[1]), chosen))
    if abs(wrap_angle_rad(last_yaw - poses[-1][2])) > 1e-9:
        poses.append((poses[-1][0], poses[-1][1], float(last_yaw)))
    return WalkSegment(sid, float(index.heights[sid]) if sid >= 0 else math.nan, tuple(poses))
