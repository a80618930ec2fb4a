"""The whole job on an unseen scene: scan, fuse, plan, move, rescan, replan, until the goal.

The scene drives only the simulator (the robot's body and the camera's rays); the planner
sees only the map fused from the robot's scans (`omnijump.terrain.fusion`). The robot scans
at the start, at each stop (the end of each walk, a turn of ``turn_rad`` within one, the
take-off stand) and after each landing, from the simulator's pose (optionally with a pose
error drawn per scan). After each scan the map is segmented again and `explore.map_change`
decides whether the plan still holds; if not, the robot plans again from where it stands.
A replan that finds nothing while the plan in hand still holds (it was called for by
something better in view, not a fault) leaves the robot on the plan in hand.
A goal not yet seen is explored towards (`omnijump.mission.explore`). Every plan made is
also read on the scene's ground truth (`transfer.transfer_plan`) and verified there with
J_FA (`Plan.verify`), which the planner never saw: ``truth_ok`` per plan.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from omnijump.errors import InvalidInputError, check_seed
from omnijump.execute import ExecutionResult, PlanExecutor
from omnijump.geometry import Pose2, PoseTuple
from omnijump.mission.bodies import Body, KinematicBody, SimBody, walk_pieces
from omnijump.mission.explore import (
    ExploreConfig,
    Exploring,
    MapChange,
    map_change,
    remaining_plan,
    viewpoints,
)
from omnijump.mission.transfer import label_at, transfer_plan
from omnijump.plan import Plan, PlanCache, PlanSettings, PlanTask, make_plan
from omnijump.plan import kernels as plan_kernels
from omnijump.plan.plan import GOAL_TOLERANCE_M, JumpSegment, Segment, WalkSegment, walk_map
from omnijump.robot import Robot, load_robot
from omnijump.robust import JumpSelector
from omnijump.robust.terrain_set import footprint_samples
from omnijump.terrain.fusion import FusedMap, FusionConfig, MapFusion
from omnijump.terrain.heightmap import rasterize_scene
from omnijump.terrain.scan import DepthCamera, Scanner, ScanPoses
from omnijump.terrain.scene_file import Scene
from omnijump.terrain.segment import segment
from omnijump.terrain.surfaces import Terrain

EXECUTIONS = ("sim", "kinematic")
# The sweep at each stop: the start scan's pitches and one steeper, which sees the ground
# beside the robot (the camera's blind ring from about 0.14 to 0.3 m of the trunk centre
# otherwise: a plan's first footprint, with its margin, would lie on unknown cells).
MISSION_SCAN_POSES = ScanPoses(pitch_rad=(-0.15, 0.15, 0.40, 0.70))
# How far the robot shuffles, at most, where its footprint leaves its surface on a map that
# a scan has just changed (`_Mission.settle`), and the room it then keeps: a cell and a bit
# (a surface's edge on the map moves by a cell from one scan to the next).
SETTLE_REACH_M = 0.06
SETTLE_CLEARANCE_M = 0.005


@dataclass(frozen=True)
class MissionOptions:
    """How the mission runs: the body (``execution``), seeds, the planner's budget, the
    replanning budget, the pose error of each scan, mapping and exploring settings."""

    execution: str = "sim"
    seed: int = 0
    plan_time_limit_s: float = 10.0
    coarse_iterations: int | None = 5000
    max_replans: int = 12
    turn_rad: float = 0.8
    pose_noise_m: float = 0.0
    pose_noise_rad: float = 0.0
    fusion: FusionConfig = field(default_factory=FusionConfig)
    explore: ExploreConfig = field(default_factory=ExploreConfig)
    scan_poses: ScanPoses = MISSION_SCAN_POSES
    # The ground within this of the standing robot's footprint is known at each stop (the
    # terrain straight below: what its feet and legs tell a legged robot's elevation map;
    # the camera's blind zone beside it, in a corridor where it cannot turn to look).
    known_margin_m: float = 0.10

    def __post_init__(self) -> None:
        if self.execution not in EXECUTIONS:
            raise InvalidInputError("execution", self.execution, f"one of {', '.join(EXECUTIONS)}")
        check_seed(self.seed)
        if not isinstance(self.max_replans, int) or self.max_replans < 0:
            raise InvalidInputError("max_replans", self.max_replans, "an integer >= 0")
        for name in ("pose_noise_m", "pose_noise_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 0.5):
                raise InvalidInputError(name, v, "a standard deviation in [0, 0.5]")


@dataclass(frozen=True)
class PlanRecord:
    """One plan the mission made: why, to where, and how it fared on the ground truth."""

    why: str
    target: str  # "goal" or "explore"
    target_xy: tuple[float, float]
    found: bool
    reason: str
    jumps: int
    planning_time_s: float
    map_cells_known: int
    truth_ok: bool | None  # None: no plan
    truth_problem: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "why": self.why, "target": self.target,
            "target_xy": [round(v, 4) for v in self.target_xy], "found": self.found,
            "reason": self.reason, "jumps": self.jumps,
            "planning_time_s": round(self.planning_time_s, 4),
            "map_cells_known": self.map_cells_known, "truth_ok": self.truth_ok,
            "truth_problem": self.truth_problem,
        }  # fmt: skip


@dataclass
class Snapshot:
    """The map at one moment (a plan was made on it), and that plan."""

    label: str
    fused: FusedMap
    terrain: Terrain
    plan: Plan | None


@dataclass
class MissionResult:
    success: bool
    failure_reason: str | None
    replans: int
    scans: int
    map_cells_known: int
    wall_time_s: float
    stage_times_s: dict[str, float]
    final_pose: PoseTuple
    plans: list[PlanRecord]
    snapshots: list[Snapshot]
    final_plan: Plan | None
    final_terrain: Terrain
    # What the robot did, as one plan: the pieces of every plan it executed, in order (for
    # drawing and for the run's file; the pieces of successive plans meet within the
    # executor's tolerance, not exactly, so it is not a plan to verify).
    executed: Plan | None = None
    # The simulated run itself (its trace renders the video); None in fast mode.
    execution_result: ExecutionResult | None = None

    @property
    def execution(self) -> dict[str, Any] | None:
        """The simulated run's figures (`ExecutionResult.to_dict`); None in fast mode."""
        return None if self.execution_result is None else self.execution_result.to_dict()

    @property
    def truth_verified(self) -> tuple[int, int]:
        """(plans that verified on the ground truth, plans made)."""
        made = [p for p in self.plans if p.truth_ok is not None]
        return sum(bool(p.truth_ok) for p in made), len(made)

    def to_dict(self) -> dict[str, Any]:
        ok, made = self.truth_verified
        return {
            "success": self.success, "failure_reason": self.failure_reason,
            "replans": self.replans, "planned_from": "scans", "scans": self.scans,
            "map_cells_known": self.map_cells_known, "wall_time_s": round(self.wall_time_s, 3),
            "stage_times_s": {k: round(v, 4) for k, v in self.stage_times_s.items()},
            "final_pose": [round(v, 4) for v in self.final_pose],
            "plans_made": made, "plans_verified_on_truth": ok,
            "plans": [p.to_dict() for p in self.plans],
            **({"execution": ex} if (ex := self.execution) is not None else {}),
        }  # fmt: skip


class _Mission:
    """The state of one mission (see the module docstring)."""

    def __init__(
        self, scene: Scene, options: MissionOptions, robot: Robot,
        log: Callable[[str], None], executor: PlanExecutor | None,
    ) -> None:  # fmt: skip
        if scene.goal is None:
            raise InvalidInputError("goal", None, "a scene with a goal")
        self.scene, self.o, self.say = scene, options, log
        self.goal = (scene.goal.x_m, scene.goal.y_m)
        self.goal_yaw = None if scene.goal_yaw_free else scene.goal.yaw_rad
        camera = DepthCamera()
        self.eye_height_m = float(robot.stand_qpos[2]) + camera.mount_pos_trunk_m[2]
        self.scanner = Scanner(scene, robot, camera, options.scan_poses)
        self.fusion = MapFusion(scene.bounds.x_m, scene.bounds.y_m, options.fusion)
        self.rng = np.random.default_rng(options.seed)
        # The kernels compile beside the executor's jump optimisation, which is built first
        # (on a fresh machine both are first builds: its C compile, numba's kernels).
        kernels = plan_kernels.compile_beside()
        # What one plan computed (J_T, the jumps selected, clearance maps), keyed by the
        # cells it was computed from: the next plan, on a map that grew elsewhere, and the
        # next coarse attempt within a plan, reading the same points of an edge, reuse it.
        self.cache = PlanCache()
        self.truth = segment(rasterize_scene(scene, options.fusion.resolution_m))
        start = (scene.start.x_m, scene.start.y_m, scene.start.yaw_rad)
        self.body: Body
        if options.execution == "sim":
            self.executor = executor or PlanExecutor(robot, scene)
            self.body = SimBody(self.executor, start)
        else:
            self.body = KinematicBody(scene, start)
        kernels.join()
        self.selector = JumpSelector()
        self.times = {k: 0.0 for k in ("scan", "fuse", "segment", "plan", "execute", "truth")}
        self.visited: list[tuple[float, float]] = []
        self.unreached: list[tuple[float, float]] = []  # viewpoints no plan reached
        self.plans: list[PlanRecord] = []
        self.snapshots: list[Snapshot] = []
        self.replans = 0
        self.executed: list[Segment] = []
        self.failure: str | None = None
        self.map: FusedMap
        self.terrain: Terrain

    def _timed(self, stage: str, t0: float) -> None:
        self.times[stage] += time.perf_counter() - t0

    def scan(self, where: str) -> None:
        """Scan from where the robot stands and fuse it into the map."""
        x, y, yaw = self.body.pose()
        t0 = time.perf_counter()
        o = self.o
        err = (
            tuple(float(v) for v in self.rng.normal(0.0, 1.0, 3) * (
                o.pose_noise_m, o.pose_noise_m, o.pose_noise_rad))
            if o.pose_noise_m > 0 or o.pose_noise_rad > 0 else (0.0, 0.0, 0.0)
        )  # fmt: skip
        margin = self.o.known_margin_m
        scan = self.scanner.scan(Pose2(x, y, yaw), self.rng, (err[0], err[1], err[2]), margin)
        self._timed("scan", t0)
        t0 = time.perf_counter()
        self.fusion.add(scan.cloud)
        self.map = self.fusion.fused()
        self._timed("fuse", t0)
        t0 = time.perf_counter()
        self.terrain = self.map.terrain()
        self._timed("segment", t0)
        self.visited.append((x, y))
        self.say(
            f"scan {self.fusion.scans} ({where}) at ({x:.2f}, {y:.2f}): "
            f"{self.map.cells_known} cells known, {len(self.terrain.surfaces)} surfaces"
        )

    def settle(self) -> bool:
        """Where the robot's footprint leaves its surface on the map as it is now, a shuffle
        (keeping its yaw) to the nearest pose within ``SETTLE_REACH_M`` where it fits with
        ``SETTLE_CLEARANCE_M`` to spare, if there is one.

        The robot stands on the true ground, but every plan is checked from its first pose
        on, and a scan can move a surface's edge on the map by a cell: a robot put down
        near an edge (a viewpoint at the far end of a platform) by a plan made on the map
        before would otherwise have no plan from where it stands. False when the robot
        failed that step."""
        x, y, yaw = self.body.pose()
        sid = label_at(self.terrain, x, y)
        if sid < 0:
            return True
        cmap = walk_map(self.terrain, sid, {})
        samples, cover = footprint_samples(0.0)
        here = float(cmap.footprint_clearance(np.array([[x, y, yaw]]), samples, cover)[0])
        if here >= 0.0:
            return True
        d = np.arange(-SETTLE_REACH_M, SETTLE_REACH_M + 1e-9, 0.01)
        dx, dy = (a.ravel() for a in np.meshgrid(d, d))
        near = np.hypot(dx, dy) <= SETTLE_REACH_M + 1e-9
        dx, dy = dx[near], dy[near]
        poses = np.column_stack([x + dx, y + dy, np.full(len(dx), yaw)])
        fits = cmap.footprint_clearance(poses, samples, cover) >= SETTLE_CLEARANCE_M
        if not fits.any():
            return True
        k = int(np.flatnonzero(fits)[np.argmin(np.hypot(dx, dy)[fits])])
        to = (float(poses[k, 0]), float(poses[k, 1]), float(yaw))
        step = WalkSegment(sid, self.terrain.surfaces[sid].height_m, ((x, y, yaw), to))
        t0 = time.perf_counter()
        ok = self.body.walk(step)
        self._timed("execute", t0)
        if not ok:
            self.failure = self.body.failure or "the robot failed"
            return False
        self.executed.append(step)
        self.say(
            f"the footprint leaves the surface by {-here:.3f} m on the new map: the robot"
            f" shuffles {math.dist((x, y), to[:2]):.3f} m to ({to[0]:.2f}, {to[1]:.2f})"
        )
        return True

    def plan(self, why: str) -> tuple[Plan, str] | None:
        """A plan from where the robot stands (after `settle`): to the goal if its surface
        is seen, else (or if none reaches it) to the best viewpoint a plan reaches."""
        if not self.settle():
            self.say(f"failed: {self.failure}")
            return None
        x, y, yaw = self.body.pose()
        tries: list[tuple[str, tuple[float, float], float | None]] = []
        if label_at(self.terrain, *self.goal) >= 0:
            tries.append(("goal", self.goal, self.goal_yaw))
        tries += [
            ("explore", xy, None)
            for xy in viewpoints(
                self.map,
                self.terrain,
                self.goal,
                self.eye_height_m,
                self.visited,
                self.o.explore,
            )
        ]
        o = self.o
        # The whole edge read where the jump near the crossing is shallow: on the map from
        # scans J_FA is thin, and a 0.2-sigma jump at a corridor's known end failed in
        # MuJoCo where the same edge held 1.4 sigma a metre back.
        settings = PlanSettings(
            seed=o.seed + len(self.plans), time_limit_s=o.plan_time_limit_s,
            coarse_iterations=o.coarse_iterations, read_shallow_edges=True,
        )  # fmt: skip
        reason = "no viewpoint left to explore from"
        for target, xy, goal_yaw in tries:
            task = PlanTask((x, y, yaw), xy, goal_yaw, self.scene.name)
            t0 = time.perf_counter()
            result = make_plan(self.terrain, task, self.selector, settings, cache=self.cache)
            self._timed("plan", t0)
            reason = result.reason
            truth_ok, problem = self._on_truth(result.plan)
            self.plans.append(
                PlanRecord(
                    why, target, xy, result.found, result.reason,
                    result.plan.jumps if result.plan is not None else 0,
                    result.planning_time_s, self.map.cells_known, truth_ok, problem,
                )
            )  # fmt: skip
            if result.plan is None and target == "explore":
                self.unreached.append(xy)
            if result.plan is not None:
                self.say(
                    f"plan {len(self.plans)} ({why}) to the {target} ({xy[0]:.2f}, {xy[1]:.2f}):"
                    f" {result.plan.jumps} jumps, on the ground truth: "
                    + ("verified" if truth_ok else f"not verified ({problem})")
                )
                self.snapshots.append(Snapshot(why, self.map, self.terrain, result.plan))
                return result.plan, target
        self.say(f"no plan ({why}): {reason}")
        self.snapshots.append(Snapshot(why, self.map, self.terrain, None))
        self.failure = f"no plan from ({x:.2f}, {y:.2f}): {reason}"
        return None

    def _on_truth(self, plan: Plan | None) -> tuple[bool | None, str]:
        if plan is None:
            return None, ""
        t0 = time.perf_counter()
        moved = transfer_plan(plan, self.truth)
        if isinstance(moved, str):
            out: tuple[bool | None, str] = (False, moved)
        else:
            check = moved.verify(self.truth, self.selector)
            out = (check.ok, check.problems[0] if check.problems else "")
        self._timed("truth", t0)
        return out

    def follow(self, plan: Plan, exploring: bool) -> MapChange | bool:
        """Do ``plan`` piece by piece, scanning at each stop: True when done, False on a
        failure, the map's change when it calls for a new plan."""
        planned_on = (self.map, self.terrain)
        steps: list[Segment] = []
        for seg in plan.segments:
            steps += (
                walk_pieces(seg, self.o.turn_rad) if not isinstance(seg, JumpSegment) else [seg]
            )
        for k, seg in enumerate(steps):
            t0 = time.perf_counter()
            ok = self.body.jump(seg) if isinstance(seg, JumpSegment) else self.body.walk(seg)
            self._timed("execute", t0)
            if not ok:
                self.failure = self.body.failure or "the robot failed"
                self.say(f"failed: {self.failure}")
                return False
            self.executed.append(seg)
            self.scan("landing" if isinstance(seg, JumpSegment) else "stop")
            rest = remaining_plan(plan, steps[k + 1 :])
            heading = (
                Exploring(plan.goal, self.eye_height_m, self.visited, self.unreached)
                if exploring
                else None
            )
            change = map_change(
                rest, planned_on, (self.map, self.terrain), self.goal, heading,
                self.selector, self.o.explore,
            )  # fmt: skip
            if change.replan and rest is not None:
                self.say("replan: " + "; ".join(change.reasons))
                return change
        return True

    def run(self) -> bool:
        self.scan("start")
        planned = self.plan("start")
        while planned is not None:
            plan, target = planned
            outcome = self.follow(plan, target == "explore")
            if outcome is False:
                return False
            if outcome is True and target == "goal":
                return True
            why = "the viewpoint is reached" if outcome is True else "; ".join(outcome.reasons)
            if self.replans >= self.o.max_replans:
                self.failure = f"{self.replans} replans and the goal is not reached"
                return False
            self.replans += 1
            planned = self.plan(why)
            if planned is None and isinstance(outcome, MapChange) and outcome.kept is not None:
                # The map offered something better and no plan reaches it, but the plan in
                # hand still holds on the new map: giving up would throw a good plan away.
                self.say("no new plan: going on with the plan in hand, which still holds")
                self.failure = None
                planned = (outcome.kept, target)
        return False


def run_mission(
    scene: Scene,
    options: MissionOptions | None = None,
    *,
    robot: Robot | None = None,
    executor: PlanExecutor | None = None,
    log: Callable[[str], None] = lambda line: None,
) -> MissionResult:
    """Reach ``scene``'s goal planning only on what the robot has scanned (module docstring)."""
    started = time.perf_counter()
    if scene.goal is None:
        raise InvalidInputError("goal", None, "a scene with a goal")
    options = options or MissionOptions()
    robot = robot if robot is not None else load_robot()
    m = _Mission(scene, options, robot, log, executor)
    ok = m.run()
    final = m.body.pose()
    if ok and math.dist(final[:2], m.goal) > GOAL_TOLERANCE_M:
        ok, m.failure = False, f"ended {math.dist(final[:2], m.goal):.3f} m from the goal"
    run_result = m.body.result(m.goal, started) if isinstance(m.body, SimBody) else None
    final_plan = next((s.plan for s in reversed(m.snapshots) if s.plan is not None), None)
    start = (scene.start.x_m, scene.start.y_m, scene.start.yaw_rad)
    executed = Plan(scene.name, start, m.goal, tuple(m.executed)) if m.executed else None
    return MissionResult(
        success=ok, failure_reason=None if ok else m.failure, replans=m.replans,
        scans=m.fusion.scans, map_cells_known=m.map.cells_known,
        wall_time_s=time.perf_counter() - started, stage_times_s=dict(m.times),
        final_pose=final, plans=m.plans, snapshots=m.snapshots, final_plan=final_plan,
        final_terrain=m.terrain, executed=executed, execution_result=run_result,
    )  # fmt: skip
