"""The search for a plan (paper Section V): coarse paths, refined, until one verifies.

RRT-Connect proposes a coarse path (`omnijump.plan.coarse`); `refine` turns it into walks
and jumps and checks the result; a crossing with an empty J_FA is forbidden and the coarse
planner runs again (a new seed each attempt), up to ``max_attempts`` times and within the
time limit. Before any of that, a goal that no chain of walks and jumps up can reach is
reported without searching.

The time limit covers the whole search: the maps the validity checks need are prepared
one surface at a time against it, each coarse attempt stops at it, and no refinement
starts once it has passed. ``coarse_iterations`` bounds each attempt by work instead, for
results that do not depend on the machine.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.plan.coarse import (
    CoarseConfig,
    CoarsePath,
    Forbidden,
    PlanningTimeUpError,
    TerrainIndex,
    plan_coarse,
)
from omnijump.plan.options import PlanSettings, PlanTask
from omnijump.plan.plan import Plan
from omnijump.plan.refine import Candidate, PlanContext, refine
from omnijump.robust.reuse import PlanCache
from omnijump.robust.select import JumpSelector
from omnijump.terrain.surfaces import Terrain


@dataclass(frozen=True)
class PlanResult:
    found: bool
    plan: Plan | None
    reason: str  # "" when found; else "unreachable", "too high", "time-out" with detail
    attempts: int
    planning_time_s: float
    coarse: tuple[CoarsePath, ...]


def make_plan(
    terrain: Terrain,
    task: PlanTask,
    selector: JumpSelector,
    settings: PlanSettings | None = None,
    *,
    cache: PlanCache | None = None,
) -> PlanResult:
    """A verified walk-and-jump plan for ``task`` on ``terrain``, or why there is none.

    ``cache``: what earlier plans computed (surfaces' clearance, walk maps, J_T and the
    jumps selected, each keyed by the cells it was computed from: `robust.reuse`); a
    replan on a map that changed elsewhere reuses them and adds its own. The plan is the
    one made without it."""
    settings = settings or PlanSettings()
    # Jumps only within the classifier's heights: with one of jumps up, no jump down.
    settings = replace(settings, coarse=settings.coarse.within(selector.h_range_m))
    search = _Search(terrain, task, settings, reuse=cache)
    try:
        search.ctx.index.prepare(search.settings.coarse.relaxed_radius_m, search.deadline_s)
    except PlanningTimeUpError:
        search.out_of = "time"
        return search.not_found()
    unreachable = search.check_endpoints()
    if unreachable is not None:
        return unreachable
    met_empty: list[tuple[CoarsePath, tuple[Forbidden, ...]]] = []
    for coarse in search.coarse_paths():
        if search.time_left_s() <= 0:  # no refinement starts after the limit
            search.out_of = "time"
            break
        forbidden = tuple(search.forbidden)
        candidate = refine(coarse, selector, search.ctx, forbidden)
        if candidate.verified:
            return search.found(candidate)
        if candidate.rejected is not None:
            met_empty.append((coarse, forbidden))
        search.reject(candidate)
    # The last resort, where the coarse paths ran out on crossings with no jump near them:
    # those paths again, each such crossing's whole edge read (`refine`, ``scan_edges``).
    scanning = replace(search.ctx, scan_edges=True)
    for coarse, forbidden in met_empty if search.out_of != "time" else []:
        if search.time_left_s() <= 0:
            search.out_of = "time"
            break
        candidate = refine(coarse, selector, scanning, forbidden)
        if candidate.verified:
            return search.found(candidate)
    return search.not_found()


@dataclass
class _Search:
    """The state of one search: attempts, time, forbidden crossings and what was rejected."""

    terrain: Terrain
    task: PlanTask
    settings: PlanSettings
    ctx: PlanContext = field(init=False)
    t0: float = field(init=False)
    attempt: int = 0
    forbidden: list[Forbidden] = field(default_factory=list)
    coarse: list[CoarsePath] = field(default_factory=list)
    rejected: list[str] = field(default_factory=list)  # crossings with an empty J_FA
    rejected_geometry: list[str] = field(default_factory=list)  # refined paths that failed
    reuse: PlanCache | None = None
    out_of: str = ""  # what ended the search early: "time", "iterations" or "" (neither)

    def __post_init__(self) -> None:
        self.t0 = time.perf_counter()
        index = TerrainIndex(self.terrain, self.reuse)
        self.ctx = PlanContext(self.terrain, index, self.task, self.settings, {}, self.reuse)

    @property
    def deadline_s(self) -> float:
        return self.t0 + self.settings.time_limit_s

    def elapsed_s(self) -> float:
        return time.perf_counter() - self.t0

    def time_left_s(self) -> float:
        return self.deadline_s - time.perf_counter()

    def check_endpoints(self) -> PlanResult | None:
        """Raise for a start the robot cannot stand at; a result when the goal is out of
        reach by the coarse rules (no search needed), else None."""
        start, goal_xy = self.task.start, self.task.goal_xy
        index, pr = self.ctx.index, self.settings.coarse
        x0, x1, y0, y1 = self.terrain.heightmap.extent_m
        on_map = f"a point on the map (x {x0:.2f}..{x1:.2f} m, y {y0:.2f}..{y1:.2f} m)"
        for name, (x, y) in (("start", start[:2]), ("goal", goal_xy)):
            # Off the map is a mistake in the input, not a goal out of reach: look-ups
            # would clamp at the map's edge and report it as some surface or obstacle.
            if not (x0 <= x <= x1 and y0 <= y <= y1):
                raise InvalidInputError(name, (round(x, 3), round(y, 3)), on_map)
        if not index.valid(np.array([start[0]]), np.array([start[1]]), pr.relaxed_radius_m)[0]:
            raise InvalidInputError(
                "start",
                tuple(round(v, 3) for v in start),
                f"a pose on a flat surface with {pr.relaxed_radius_m} m of room around it",
            )
        goal_ok = index.valid(np.array([goal_xy[0]]), np.array([goal_xy[1]]), pr.relaxed_radius_m)
        if goal_ok[0]:
            s_start = int(index.surface_at(np.array([start[0]]), np.array([start[1]]))[0])
            s_goal = int(index.surface_at(np.array([goal_xy[0]]), np.array([goal_xy[1]]))[0])
            if s_goal in reachable_surfaces(self.terrain, s_start, pr):
                return None
        reason = _why_unreachable(self.terrain, index, goal_xy, pr)
        return PlanResult(False, None, reason, 0, self.elapsed_s(), ())

    def coarse_paths(self) -> Iterator[CoarsePath]:
        """Coarse paths avoiding the forbidden crossings, while attempts and time last."""
        while self.attempt < self.settings.max_attempts:
            left = self.time_left_s()
            if left <= 0:
                self.out_of = "time"
                return
            self.attempt += 1
            coarse = plan_coarse(
                self.terrain,
                self.task.start[:2],
                self.task.goal_xy,
                self.settings.coarse,
                tuple(self.forbidden),
                left,
                self.settings.seed + self.attempt - 1,
                self.ctx.index,
                self.settings.coarse_iterations,
            )
            if coarse is None:
                self.out_of = "time" if self.time_left_s() <= 0 else "iterations"
                return
            self.coarse.append(coarse)
            yield coarse

    def reject(self, candidate: Candidate) -> None:
        if candidate.rejected is not None:
            self.forbidden.append(candidate.rejected.crossing)
            self.rejected.append(candidate.rejected.reason)
        else:
            self.rejected_geometry.append(candidate.problem)

    def found(self, candidate: Candidate) -> PlanResult:
        assert candidate.plan is not None  # only a verified candidate is found
        elapsed = self.elapsed_s()
        plan = dataclasses.replace(
            candidate.plan,
            stats={
                "planning_time_s": round(elapsed, 5),
                "attempts": self.attempt,
                "coarse_time_s": round(sum(c.time_s for c in self.coarse), 5),
                "jump_method": self.settings.method.value,
                "seed": self.settings.seed,
            },
        )
        return PlanResult(True, plan, "", self.attempt, elapsed, tuple(self.coarse))

    def not_found(self) -> PlanResult:
        elapsed = self.elapsed_s()
        limit = self.settings.time_limit_s
        jfa = "every crossing tried had an empty J_FA (" + "; ".join(self.rejected[:3]) + ")"
        if self.out_of == "time":
            reason = f"time-out: no plan within {limit:g} s" + (f"; {jfa}" if self.rejected else "")
        elif self.rejected_geometry and not self.rejected:
            reason = (
                "unreachable: no coarse path left the robot room to walk it ("
                + self.rejected_geometry[0]
                + ")"
            )
        elif self.rejected:
            reason = f"unreachable: {jfa}"
        elif self.out_of == "iterations":
            reason = (
                f"time-out: no coarse path within {self.settings.coarse_iterations} "
                "RRT-Connect iterations (the coarse_iterations budget)"
            )
        else:
            reason = _why_unreachable(
                self.terrain, self.ctx.index, self.task.goal_xy, self.settings.coarse
            )
        return PlanResult(False, None, reason, self.attempt, elapsed, tuple(self.coarse))


def reachable_surfaces(terrain: Terrain, start_surface: int, pr: CoarseConfig) -> set[int]:
    """Surfaces reachable from ``start_surface`` by the coarse rules' edges alone: a walk
    step or a jump of at most ``max_jump_height_m``, up or down (to within the map's
    ``height_noise_m``; a necessary condition: room on the surfaces is checked by the
    planner)."""
    ways: dict[int, set[int]] = {}  # one pass over the edges: no surfaces x edges loop
    for e in terrain.edges:
        if e.to_surface is not None and pr.crossable(e.height_diff_m, terrain.height_noise_m):
            ways.setdefault(e.from_surface, set()).add(e.to_surface)
    seen = {start_surface}
    todo = [start_surface]
    while todo:
        for b in ways.get(todo.pop(), ()):
            if b not in seen:
                seen.add(b)
                todo.append(b)
    return seen


def _why_unreachable(
    terrain: Terrain, index: TerrainIndex, goal_xy: tuple[float, float], pr: CoarseConfig
) -> str:
    sid = int(index.surface_at(np.array([goal_xy[0]]), np.array([goal_xy[1]]))[0])
    if sid < 0:
        return "too high: the goal is not on a surface the robot can stand on (an obstacle)"
    if not index.valid(np.array([goal_xy[0]]), np.array([goal_xy[1]]), pr.relaxed_radius_m)[0]:
        return f"unreachable: the goal has less than {pr.relaxed_radius_m} m of room on its surface"
    ways = [e for e in terrain.edges if e.to_surface == sid]
    no_drops = pr.max_jump_drop_m < pr.max_walk_step_m
    why_no_drops = (
        f" (drops deeper than a walk step of {pr.max_walk_step_m} m are not jumped: the "
        f"classifier judges jumps down to {pr.max_jump_drop_m} m only)"
        if no_drops
        else ""
    )
    if ways and not any(pr.crossable(e.height_diff_m, terrain.height_noise_m) for e in ways):
        if all(e.height_diff_m > 0 for e in ways):
            return (
                "too high: every way onto the goal's surface climbs more than "
                f"{pr.max_jump_height_m} m"
            )
        if no_drops:
            return "unreachable: every way onto the goal's surface drops" + why_no_drops
        return (
            "too high: every way onto the goal's surface climbs more than "
            f"{pr.max_jump_height_m} m or drops more than {pr.max_jump_drop_m} m"
        )
    return "unreachable: no coarse path connects start and goal" + why_no_drops
