"""The search for a plan (paper Section V): coarse paths, refined, until one verifies.

RRT-Connect proposes a coarse path (`omnijump.plan.coarse`); `refine` turns it into walks
and jumps and checks the result; a crossing with an empty J_FA is forbidden and the coarse
planner runs again (a new seed each attempt), up to ``max_attempts`` times and within the
time limit. Before any of that, a goal that no chain of walks and jumps up can reach is
reported without searching.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.plan.coarse import CoarseConfig, CoarsePath, Forbidden, TerrainIndex, plan_coarse
from omnijump.plan.options import PlanSettings, PlanTask
from omnijump.plan.plan import Plan
from omnijump.plan.refine import Candidate, PlanContext, refine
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
) -> PlanResult:
    """A verified walk-and-jump plan for ``task`` on ``terrain``, or why there is none."""
    search = _Search(terrain, task, settings or PlanSettings())
    unreachable = search.check_endpoints()
    if unreachable is not None:
        return unreachable
    for coarse in search.coarse_paths():
        candidate = refine(coarse, selector, search.ctx, tuple(search.forbidden))
        if candidate.verified:
            return search.found(candidate)
        search.reject(candidate)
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

    def __post_init__(self) -> None:
        self.ctx = PlanContext(
            self.terrain, TerrainIndex(self.terrain), self.task, self.settings, {}
        )
        self.t0 = time.perf_counter()

    def elapsed_s(self) -> float:
        return time.perf_counter() - self.t0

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
            self.attempt += 1
            left = self.settings.time_limit_s - self.elapsed_s()
            if left <= 0:
                return
            coarse = plan_coarse(
                self.terrain,
                self.task.start[:2],
                self.task.goal_xy,
                self.settings.coarse,
                tuple(self.forbidden),
                left,
                self.settings.seed + self.attempt - 1,
                self.ctx.index,
            )
            if coarse is None:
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
        if self.rejected_geometry and not self.rejected:
            reason = (
                "unreachable: no coarse path left the robot room to walk it ("
                + self.rejected_geometry[0]
                + ")"
            )
        elif self.rejected:
            reason = (
                "unreachable: every crossing tried had an empty J_FA ("
                + "; ".join(self.rejected[:3])
                + ")"
            )
        elif elapsed >= self.settings.time_limit_s:
            reason = f"time-out: no coarse path within {self.settings.time_limit_s:g} s"
        else:
            reason = _why_unreachable(
                self.terrain, self.ctx.index, self.task.goal_xy, self.settings.coarse
            )
        return PlanResult(False, None, reason, self.attempt, elapsed, tuple(self.coarse))


def reachable_surfaces(terrain: Terrain, start_surface: int, pr: CoarseConfig) -> set[int]:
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
    terrain: Terrain, index: TerrainIndex, goal_xy: tuple[float, float], pr: CoarseConfig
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
