"""The robot a mission drives: simulated in MuJoCo, or placed kinematically (fast mode).

Both report the robot's pose from the simulator's side (the scene's truth), never from the
map: `SimBody` walks and jumps in one MuJoCo world (`omnijump.execute.ExecutionRun`);
`KinematicBody` puts the robot where each segment ends, for benchmarks of the mapping and
planning loop without the dynamics, and fails a segment whose ground is not where the plan
believed (a walk's waypoint, or a landing, over ground more than a walk step from the
plan's height).
"""

from __future__ import annotations

import math
from typing import Protocol

from omnijump.execute import ExecutionResult, ExecutionRun, PlanExecutor
from omnijump.geometry import PoseTuple
from omnijump.plan.coarse import CoarseConfig
from omnijump.plan.plan import JumpSegment, WalkSegment
from omnijump.terrain.scene_file import Scene


class Body(Protocol):
    failure: str | None

    def pose(self) -> PoseTuple: ...

    def walk(self, seg: WalkSegment) -> bool: ...

    def jump(self, seg: JumpSegment) -> bool: ...


class SimBody:
    """The robot in MuJoCo (walks, re-optimised jumps, judged landings)."""

    def __init__(self, executor: PlanExecutor, start: PoseTuple) -> None:
        self.run: ExecutionRun = executor.start_run(start)
        self.failure: str | None = None

    def pose(self) -> PoseTuple:
        return self.run.pose()

    def walk(self, seg: WalkSegment) -> bool:
        ok = self.run.walk(seg)
        self.failure = self.run.failure
        return ok

    def jump(self, seg: JumpSegment) -> bool:
        report = self.run.jump(seg)
        self.failure = self.run.failure
        return report.ok

    def result(self, goal: tuple[float, float], started_s: float) -> ExecutionResult:
        return self.run.result(goal, started_s)


class KinematicBody:
    """The robot placed at each segment's end (no dynamics)."""

    def __init__(self, scene: Scene, start: PoseTuple) -> None:
        self.scene = scene
        self._pose = start
        self.failure: str | None = None
        self.step_m = CoarseConfig().max_walk_step_m

    def pose(self) -> PoseTuple:
        return self._pose

    def _ground_ok(self, x: float, y: float, height_m: float) -> bool:
        return abs(self.scene.surface_height_m(x, y) - height_m) <= self.step_m

    def walk(self, seg: WalkSegment) -> bool:
        for x, y, _ in seg.waypoints:
            if not self._ground_ok(x, y, seg.height_m):
                self.failure = f"the walk reaches ({x:.2f}, {y:.2f}), not at {seg.height_m:.2f} m"
                return False
        self._pose = seg.waypoints[-1]
        return True

    def jump(self, seg: JumpSegment) -> bool:
        x, y, yaw = seg.landing
        if not self._ground_ok(x, y, seg.frame.landing_height_m):
            self.failure = f"the jump lands at ({x:.2f}, {y:.2f}) off its surface"
            return False
        self._pose = (x, y, yaw)
        return True


def walk_pieces(seg: WalkSegment, turn_rad: float, min_m: float = 0.3) -> list[WalkSegment]:
    """``seg`` cut at each waypoint where the heading has turned ``turn_rad`` and the robot
    has moved ``min_m`` since the last cut (the robot stops and scans there; a turn in
    place shows nothing its last scan's sweep did not)."""
    pieces: list[WalkSegment] = []
    start = 0
    w = seg.waypoints
    for k in range(1, len(w) - 1):
        turned = abs(math.remainder(w[k][2] - w[start][2], math.tau)) >= turn_rad
        if turned and math.dist(w[k][:2], w[start][:2]) >= min_m:
            pieces.append(WalkSegment(seg.surface, seg.height_m, w[start : k + 1]))
            start = k
    pieces.append(WalkSegment(seg.surface, seg.height_m, w[start:]))
    return pieces
