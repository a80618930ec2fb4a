"""A plan executed on the simulated Mini Cheetah: walk, re-optimise each jump, jump, walk on.

One MuJoCo world (the scene's boxes) runs from the plan's start to its end. Walks are the
walking controller's (`omnijump.walk`) on the surface's height. At each take-off the robot
stands, then crouches into the jump stance (the optimiser's initial state, where every
labelled jump of the dataset starts: `CROUCH_S`); its actual state (from the simulator:
omnijump has no estimator) is expressed in the jump frame of its crossing, which gives the
jump it can actually do: its real take-off distance and yaw (d_i, psi_i), the plan's
landing distance and yaw (d_f, psi_f), the crossing slid along the edge to where the robot
stands (the paper's jumps are perpendicular to the edge). That jump is re-optimised from
the actual state, warm-started from the plan's own jump solved before the run (IPOPT's warm
start, primal and dual), and executed by the jump controller; after the landing the robot
stands and walks on.

Process noise: the walking error (real, from the walking controller), plus a ``Perturbation``
(omnijump.sim.perturbation): before each take-off the standing robot is displaced by a draw
of world (x, y, yaw) offsets (a slip, or the error of a less precise tracker: the robot knows
where it is, as a state estimator would tell it, but not where the plan wanted it), and for
the whole run the ground's friction and each motor's strength are scaled. The robot stands
before each take-off, so no initial velocity is drawn. A seed fixes every draw.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import mujoco
import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.execute.jump_control import Landing, run_jump
from omnijump.geometry import FloatArray, JumpFrame, PoseTuple, quat_to_rpy
from omnijump.jump import REFERENCE_JUMPS, JumpProblem, SigmoidTerrain
from omnijump.jump.params import PHYSICAL_BOUNDS, JumpParams
from omnijump.jump.trajectory import JumpTrajectory
from omnijump.learn import WarmStartModel
from omnijump.plan.plan import GOAL_TOLERANCE_M, JumpSegment, Plan, WalkSegment
from omnijump.robot import Robot
from omnijump.robot.kinematics import mujoco_to_euler
from omnijump.sim.frames import displace_states, states_from_world
from omnijump.sim.jump_sim import JumpSimConfig
from omnijump.sim.perturbation import Perturbation, draw_perturbation
from omnijump.sim.scene import ContactConfig, build_scene
from omnijump.terrain.scene_file import Scene
from omnijump.walk.tracker import Trace, crouch, place_standing, square_up, walk_on

STAND_BEFORE_JUMP_S = 0.3  # the displaced robot settles on its feet before the take-off
# Before each take-off is re-optimised the robot crouches from the walking stand (CoM 0.29 m
# up) into the jump stance (0.23 m): the stance every dataset jump, and so every label of the
# classifier, starts from. Re-optimised from the walking stand instead, 14 of 60 jumps up of
# the dataset's fresh seed-1 rows labelled feasible failed from their nominal take-off
# (warm starts of 46 to 265 iterations found other jumps than the labelled ones).
CROUCH_S = 0.5


@dataclass(frozen=True)
class JumpReport:
    """One jump of a run: what was planned, what the robot did, how it ended."""

    index: int
    planned: JumpParams
    # The parameters it re-optimised for (the actual take-off, the planned rest); where it
    # came to rest is ``landing``'s, which may lie outside the parameter ranges (a jump that
    # fell short ends behind the edge).
    reoptimised: JumpParams | None
    offset: PoseTuple
    status: str  # of the re-optimisation
    solve_time_s: float
    iterations: int
    warm_started: bool
    landing: Landing | None
    failure_reason: str | None
    # The robot stepped back onto the planned take-off: the jump from where the noise put it
    # could not be solved (or its stance was too near the edge).
    stepped_back: bool = False

    @property
    def ok(self) -> bool:
        return self.failure_reason is None

    @property
    def realised(self) -> dict[str, float] | None:
        """The actual take-off (d_i, psi_i) and where the robot came to rest (d_f, psi_f,
        the landing's), in the jump parameters' names; None when it did not jump."""
        if self.reoptimised is None or self.landing is None:
            return None
        return self.reoptimised.to_dict() | {
            "d_f_m": self.landing.d_f_m,
            "psi_f_rad": self.landing.psi_f_rad,
        }

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "index": self.index,
            "ok": self.ok,
            "planned": {k: round(v, 4) for k, v in self.planned.to_dict().items()},
            "takeoff_offset": [round(v, 4) for v in self.offset],
            "reoptimisation": {
                "status": self.status,
                "solve_time_s": round(self.solve_time_s, 4),
                "iterations": self.iterations,
                "warm_started": self.warm_started,
                "stepped_back": self.stepped_back,
            },
            "failure_reason": self.failure_reason,
        }
        realised = self.realised
        if realised is not None:
            out["realised"] = {k: round(v, 4) for k, v in realised.items()}
        if self.landing is not None:
            out["landing_com_world_m"] = [round(v, 4) for v in self.landing.com_world_m]
            out["rest_position_error_m"] = round(self.landing.rest_position_error_m, 4)
            out["rest_yaw_error_rad"] = round(self.landing.rest_yaw_error_rad, 4)
        return out


@dataclass
class ExecutionResult:
    success: bool
    failure_reason: str | None
    jumps: list[JumpReport]
    n_jumps: int
    wall_time_s: float
    sim_time_s: float
    final_pose: PoseTuple
    stage_times_s: dict[str, float] = field(default_factory=dict)
    trace: Trace = field(default_factory=Trace)
    jump_windows_s: list[tuple[float, float]] = field(default_factory=list)  # sim time

    @property
    def jumps_ok(self) -> int:
        return sum(j.ok for j in self.jumps)

    def to_dict(self) -> dict[str, Any]:
        return {
            "success": self.success,
            "jumps_ok": self.jumps_ok,
            "jumps": self.n_jumps,
            "failure_reason": self.failure_reason,
            "wall_time_s": round(self.wall_time_s, 3),
            "sim_time_s": round(self.sim_time_s, 3),
            "final_pose": [round(v, 4) for v in self.final_pose],
            "stage_times_s": {k: round(v, 4) for k, v in self.stage_times_s.items()},
            "jump_details": [j.to_dict() for j in self.jumps],
        }


def _yaw(data: mujoco.MjData) -> float:
    return float(quat_to_rpy(data.qpos[3:7])[2])


class PlanExecutor:
    """Runs plans on one scene: `prepare` solves the plan's jumps, `execute` runs it all,
    `execute_jump` one jump from a (displaced) standing take-off pose."""

    def __init__(
        self,
        robot: Robot,
        scene: Scene,
        *,
        speed_mps: float = 0.25,
        trace_every: int = 10,
        sim_config: JumpSimConfig | None = None,
        problem: JumpProblem | None = None,
        step_back: bool = True,
        crouch_s: float = CROUCH_S,
    ) -> None:
        """``problem``: a `JumpProblem` of this robot to reuse (building one takes seconds);
        ``step_back``: a robot whose jump from the actual take-off cannot be solved steps back
        onto the planned take-off and tries once more (False: it does not jump);
        ``crouch_s``: how long it crouches into the jump stance before each take-off is
        re-optimised (0: it re-optimises from the walking stand, as before the crouch)."""
        if not (math.isfinite(crouch_s) and 0.0 <= crouch_s <= 5.0):
            raise InvalidInputError("crouch_s", crouch_s, "a duration in [0, 5] s")
        self.crouch_s = crouch_s

        self.robot = robot
        self.scene = scene
        self.speed_mps = speed_mps
        self.trace_every = trace_every
        self.sim_config = sim_config if sim_config is not None else JumpSimConfig()
        self.problem = problem if problem is not None else JumpProblem(robot)
        self.step_back = step_back
        self.warm = WarmStartModel.load()
        self.warm.check_problem(self.problem)
        self._nominal: dict[JumpParams, JumpTrajectory] = {}

    # ------------------------------------------------------------------ jumps
    def prepare(self, plan: Plan) -> float:
        """Solve every planned jump (from the learned warm start); the seconds it took."""
        t0 = time.perf_counter()
        for seg in plan.segments:
            if isinstance(seg, JumpSegment):
                self.nominal(seg.params)
        return time.perf_counter() - t0

    def nominal(self, params: JumpParams) -> JumpTrajectory:
        if params not in self._nominal:
            traj = self.problem.solve(params, initial_guess_x=self.warm.guess(params))
            if not traj.optimal:
                traj = self.problem.solve(params)  # the heuristic guess, as a second try
            self._nominal[params] = traj
        return self._nominal[params]

    def _world(self, friction_scale: float) -> tuple[mujoco.MjModel, mujoco.MjData]:
        friction = float(np.clip(ContactConfig().friction * friction_scale, 0.1, 1.5))
        model = build_scene(self.robot, self.scene.boxes, contact=ContactConfig(friction))
        return model, mujoco.MjData(model)

    def _jump(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        seg: JumpSegment,
        index: int,
        offset: PoseTuple,
        motor_scale: FloatArray,
        trace: Trace | None,
        square: bool = True,
    ) -> JumpReport:
        """Square up the stance (``square``: steps in place onto the take-off pose), displace
        the standing robot by ``offset``, let it settle, re-optimise the jump from its actual
        state (stepping back onto the planned take-off once if that fails, ``step_back``) and
        execute it."""
        robot = self.robot
        planned = seg.params
        z_s = self.scene.surface_height_m(seg.takeoff[0], seg.takeoff[1])
        if square:
            square_up(
                robot, model, data, seg.takeoff, ground_height_m=z_s, trace=trace,
                motor_scale=motor_scale,
            )  # fmt: skip
        if any(offset):
            _displace(model, data, robot, offset)
            _stand(robot, model, data, z_s, STAND_BEFORE_JUMP_S, trace, motor_scale)
        self._crouch(model, data, z_s, trace, motor_scale)
        params, frame, traj, solve_time, iters, warm = self._reoptimise(model, data, seg, z_s)
        stepped_back = False
        if not traj.optimal and self.step_back:
            # Too near the edge, or a jump the solver cannot find from here: a robot that
            # does not jump steps back onto the planned take-off, where the plan's jump was
            # solved, and tries once more from where it then stands.
            square_up(
                robot, model, data, seg.takeoff, ground_height_m=z_s, trace=trace,
                motor_scale=motor_scale,
            )  # fmt: skip
            self._crouch(model, data, z_s, trace, motor_scale)
            params, frame, traj, more_s, more_iters, warm = self._reoptimise(model, data, seg, z_s)
            solve_time, iters, stepped_back = solve_time + more_s, iters + more_iters, True
        if not traj.optimal:
            return JumpReport(
                index, planned, params, offset, traj.status, solve_time, iters, warm, None,
                f"jump {index + 1}: re-optimisation from the actual take-off failed "
                f"({traj.status}: {traj.info.reason}); the robot does not jump", stepped_back,
            )  # fmt: skip
        landing = run_jump(
            robot, model, data, traj, frame, self.scene.surface_height_m,
            config=self.sim_config, motor_scale=motor_scale, trace=trace,
        )  # fmt: skip
        reason = None if landing.landed else f"jump {index + 1}: {landing.failure_reason}"
        return JumpReport(
            index, planned, params, offset, traj.status, solve_time, iters, warm, landing, reason,
            stepped_back,
        )  # fmt: skip

    @functools.cached_property
    def stance_com_height_m(self) -> float:
        """The CoM's height above the take-off surface in the jump stance (the optimiser's
        initial state, `JumpProblem.initial_state`: the same for every jump)."""
        q0, _ = self.problem.initial_state(REFERENCE_JUMPS["forward"])
        return self.robot.rest_com_height_m(q0[6:])  # its joints; the base is q0[:6]

    def _crouch(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        z_s: float,
        trace: Trace | None,
        motor_scale: FloatArray,
    ) -> None:
        """Down from the walking stand into the jump stance (``crouch_s``)."""
        if self.crouch_s <= 0.0:
            return
        crouch(
            self.robot, model, data, self.stance_com_height_m, self.crouch_s,
            ground_height_m=z_s, trace=trace, motor_scale=motor_scale,
        )  # fmt: skip

    def _reoptimise(
        self, model: mujoco.MjModel, data: mujoco.MjData, seg: JumpSegment, z_s: float
    ) -> tuple[JumpParams, JumpFrame, JumpTrajectory, float, int, bool]:
        """The jump from the robot's actual standing state: its parameters, frame, solution,
        seconds, iterations and whether the solution was warm-started from the plan's jump
        (else from the learned guess, the second try)."""
        robot, planned = self.robot, seg.params
        com_x, com_y = (float(v) for v in data.subtree_com[robot.trunk_id][:2])
        # The plan's frame slid along the edge to the crossing of a jump from where the robot
        # stands (the jumps are perpendicular to the edge), on the scene's true take-off height.
        here = seg.frame.through(com_x, com_y)
        frame = replace(here, takeoff_height_m=z_s, landing_height_m=z_s + planned.h_obs_m)
        x_m, _, psi_i = frame.from_world_pose(com_x, com_y, _yaw(data))
        if not 0.0 < -x_m <= PHYSICAL_BOUNDS["d_i_m"][1]:
            # The CoM at or past the edge (a take-off drawn or pushed past it): no jump is
            # posed from here, and the robot does not jump (it steps back where allowed).
            cfg = self.problem.config
            terrain = SigmoidTerrain.canonical(planned.h_obs_m, cfg.terrain_gamma_per_m)
            reason = (
                f"the CoM stands {x_m:.3f} m past the edge"
                if x_m >= 0.0
                else f"the CoM stands {-x_m:.2f} m before the edge, beyond any jump's run-up"
            )
            failed = JumpTrajectory.failed(
                planned, terrain, cfg.mu, "invalid_initial_state", reason, 0.0
            )
            return planned, frame, failed, 0.0, 0, False
        params = replace(planned, d_i_m=-x_m, psi_i_rad=psi_i)
        qpos_c, qvel_c = states_from_world(frame, data.qpos.copy(), data.qvel.copy())
        # The simulator's feet sink a millimetre into the ground; the optimisation's stand
        # on it.
        feet_z = data.site_xpos[list(robot.foot_site_ids), 2] - z_s - robot.foot_radius_m
        qpos_c[2] -= float(np.mean(feet_z))
        q0, v0 = mujoco_to_euler(qpos_c, qvel_c)
        nominal = self.nominal(planned)
        traj = self.problem.solve(
            params, initial_state=(q0, v0), warm_start=nominal if nominal.optimal else None
        )
        solve_time, iters = traj.info.solve_time_s, traj.info.iterations
        if traj.optimal:
            return params, frame, traj, solve_time, iters, True
        retry = self.problem.solve(
            params, initial_state=(q0, v0), initial_guess_x=self.warm.guess(params)
        )
        return (
            params, frame, retry, solve_time + retry.info.solve_time_s,
            iters + retry.info.iterations, False,
        )  # fmt: skip

    def execute_jump(
        self, seg: JumpSegment, offset: PoseTuple, *, friction_scale: float = 1.0,
        motor_scale: FloatArray | None = None, index: int = 0,
    ) -> JumpReport:  # fmt: skip
        """The fast mode: the robot stands at the planned take-off displaced by ``offset``
        (no walk to it) and does the jump."""
        model, data = self._world(friction_scale)
        z_s = self.scene.surface_height_m(seg.takeoff[0], seg.takeoff[1])
        x, y, yaw = seg.takeoff
        pose = (x + offset[0], y + offset[1], yaw + offset[2])
        place_standing(self.robot, model, data, pose, z_s)
        scale = np.ones(12) if motor_scale is None else np.asarray(motor_scale)
        _stand(self.robot, model, data, z_s, STAND_BEFORE_JUMP_S, None, scale)
        return self._jump(model, data, seg, index, (0.0, 0.0, 0.0), scale, None, square=False)

    # ------------------------------------------------------------------ plans
    def start_run(
        self, start: PoseTuple, perturbation: Perturbation | None = None, *, max_jumps: int = 0
    ) -> ExecutionRun:
        """One simulation from ``start`` that runs segments as they are given (`ExecutionRun`):
        a plan's, or those of plans made as the run goes on. ``max_jumps``: how many take-off
        offsets to draw (later jumps take none)."""
        return ExecutionRun(self, start, perturbation or Perturbation(), max_jumps)

    def execute(
        self,
        plan: Plan,
        perturbation: Perturbation | None = None,
        *,
        log: Callable[[str], None] | None = None,
    ) -> ExecutionResult:
        """Run ``plan`` from its start in one simulation; stop at the first failure."""
        started = time.perf_counter()
        prepare_s = self.prepare(plan)
        run = self.start_run(plan.start, perturbation, max_jumps=plan.jumps)
        run.run_plan(plan, log=log)
        result = run.result(plan.goal, started, plan.jumps)
        result.stage_times_s = {"optimise_planned_jumps": prepare_s} | result.stage_times_s
        return result


class ExecutionRun:
    """The robot in one MuJoCo world, segment after segment (`PlanExecutor.start_run`)."""

    def __init__(
        self, executor: PlanExecutor, start: PoseTuple, perturbation: Perturbation, max_jumps: int
    ) -> None:
        self.executor = executor
        self.draw = draw_perturbation(perturbation, max_jumps, velocity=False)
        self.max_jumps = max_jumps
        self.model, self.data = executor._world(self.draw.friction_scale)
        self.motor_scale = np.asarray(self.draw.motor_scale)
        self.trace = Trace(every=executor.trace_every)
        z0 = executor.scene.surface_height_m(start[0], start[1])
        place_standing(executor.robot, self.model, self.data, start, z0)
        self.reports: list[JumpReport] = []
        self.windows: list[tuple[float, float]] = []
        self.failure: str | None = None
        self.times = {"walk_sim": 0.0, "reoptimise_jumps": 0.0, "jump_sim": 0.0}
        self.walks = 0
        self.last_walk = ""

    def pose(self) -> PoseTuple:
        """The robot's CoM (x, y) and yaw now (the simulator's state)."""
        com = self.data.subtree_com[self.executor.robot.trunk_id]
        return (float(com[0]), float(com[1]), _yaw(self.data))

    def walk(self, seg: WalkSegment, label: str = "") -> bool:
        """Walk ``seg``; False (and ``failure`` set) when the robot fell or did not arrive."""
        ex = self.executor
        run = walk_on(
            ex.robot, self.model, self.data, list(seg.waypoints), ex.speed_mps,
            ground_height_m=seg.height_m, settle_s=0.3 if self.walks == 0 else 0.0,
            trace=self.trace, motor_scale=self.motor_scale,
        )  # fmt: skip
        self.walks += 1
        self.times["walk_sim"] += run.wall_time_s
        if not run.done:
            self.failure = f"walk {label or self.walks}: " + (
                "the robot fell" if run.fallen else "did not reach its end in time"
            )
        self.last_walk = "done" if run.done else ("fell" if run.fallen else "did not arrive")
        return run.done

    def jump(self, seg: JumpSegment) -> JumpReport:
        """Square up, re-optimise and do the jump ``seg``; ``failure`` set if it failed."""
        k = len(self.reports)
        offset = self.draw.takeoff_offset(k) if k < self.max_jumps else (0.0, 0.0, 0.0)
        t0 = time.perf_counter()
        t_sim = float(self.data.time)
        report = self.executor._jump(
            self.model, self.data, seg, k, offset, self.motor_scale, self.trace
        )
        self.times["jump_sim"] += time.perf_counter() - t0 - report.solve_time_s
        self.times["reoptimise_jumps"] += report.solve_time_s
        self.windows.append((t_sim, float(self.data.time)))
        self.reports.append(report)
        if not report.ok:
            self.failure = report.failure_reason
        return report

    def run_plan(self, plan: Plan, *, log: Callable[[str], None] | None = None) -> bool:
        """Every segment of ``plan`` in turn; stops at the first failure."""
        say = log if log is not None else (lambda _msg: None)
        n = len(plan.segments)
        for i, seg in enumerate(plan.segments):
            if isinstance(seg, WalkSegment):
                ok = self.walk(seg, str(i + 1))
                x, y, yaw = self.pose()
                say(
                    f"walk {i + 1}/{n} on surface {seg.surface}: {self.last_walk}, at "
                    f"({x:.3f}, {y:.3f}, {yaw:+.3f} rad), t = {self.data.time:.1f} s"
                )
            else:
                report = self.jump(seg)
                ok = report.ok
                say(
                    f"jump {report.index + 1}/{plan.jumps}: re-optimised ({report.status}, "
                    f"{report.solve_time_s:.2f} s), "
                    + ("landed" if report.ok else f"failed: {report.failure_reason}")
                )
            if not ok:
                return False
        return True

    def result(
        self, goal: tuple[float, float], started_s: float, n_jumps: int | None = None
    ) -> ExecutionResult:
        """How the run ended against ``goal`` (``started_s``: its perf_counter start;
        ``n_jumps``: the jumps it was to make, default those it made)."""
        final = self.pose()
        reason = self.failure
        if reason is None and math.dist(final[:2], goal) > GOAL_TOLERANCE_M:
            reason = f"ended {math.dist(final[:2], goal):.3f} m from the goal"
        return ExecutionResult(
            success=reason is None, failure_reason=reason, jumps=list(self.reports),
            n_jumps=len(self.reports) if n_jumps is None else n_jumps,
            wall_time_s=time.perf_counter() - started_s, sim_time_s=float(self.data.time),
            final_pose=final, stage_times_s=dict(self.times), trace=self.trace,
            jump_windows_s=list(self.windows),
        )  # fmt: skip


def _displace(model: mujoco.MjModel, data: mujoco.MjData, robot: Robot, offset: PoseTuple) -> None:
    """Move the whole robot rigidly: yaw ``offset[2]`` about its CoM, then shift (x, y)."""
    cx, cy = data.subtree_com[robot.trunk_id][:2]
    qpos, qvel = displace_states(data.qpos, data.qvel, (cx, cy), offset)
    data.qpos[:], data.qvel[:] = qpos[0], qvel[0]
    mujoco.mj_forward(model, data)


def _stand(
    robot: Robot,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    ground_height_m: float,
    duration_s: float,
    trace: Trace | None,
    motor_scale: FloatArray,
) -> None:
    """Stand (the walking controller's stand) for ``duration_s``."""
    com = data.subtree_com[robot.trunk_id]
    here = (float(com[0]), float(com[1]), _yaw(data))
    walk_on(
        robot, model, data, [here], ground_height_m=ground_height_m,
        settle_s=duration_s, duration_s=0.0, trace=trace, motor_scale=motor_scale,
    )  # fmt: skip
