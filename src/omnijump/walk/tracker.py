"""The high-level tracking controller: a path of CoM poses turned into velocity commands.

In the manner of Wooden et al. (2010), the path is a polyline of (x, y, yaw) waypoints
(a `Plan`'s walk). Along a leg the robot is commanded the leg's direction at the walking
speed (slowing within the last ``k_pos`` seconds of it) plus a proportional correction of
its cross-track error, and the leg's yaw; at a waypoint that only changes the yaw it turns in
place, holding its position. At the last waypoint it servoes position and yaw until within
``stop_tol_m`` and ``stop_tol_rad`` and slower than 4 cm/s, and then stands. Commands are
body-frame velocities for `WalkController`, clipped to the gait's limits.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from omnijump.geometry import FloatArray, PoseTuple, quat_to_rpy, wrap_angle_rad
from omnijump.robot.model import Robot
from omnijump.sim.scene import build_scene
from omnijump.walk.controller import Command, WalkController

MAX_SPEED_MPS = 0.6
MAX_YAW_RATE_RPS = 0.8
STOP_SPEED_MPS = 0.04  # it stands only once it has (nearly) stopped: no momentum to drift


@dataclass
class PathTracker:
    waypoints: list[PoseTuple]
    speed_mps: float = 0.25
    k_pos: float = 2.0  # 1/s
    k_yaw: float = 2.0  # 1/s
    stop_tol_m: float = 0.015
    stop_tol_rad: float = 0.03
    leg: int = field(default=0)
    done: bool = field(default=False)

    def command(self, x: float, y: float, yaw: float, speed_mps: float = 0.0) -> Command:
        w = self.waypoints
        if self.done or len(w) < 2:
            self.done = True
            return Command(gait="stand")
        while self.leg < len(w) - 1:
            a, b = np.array(w[self.leg][:2]), np.array(w[self.leg + 1][:2])
            d = b - a
            length = float(np.linalg.norm(d))
            last = self.leg == len(w) - 2
            yaw_goal = w[self.leg + 1][2]
            e_yaw = wrap_angle_rad(yaw_goal - yaw)
            p = np.array([x, y])
            if length < 1e-6:  # turn in place at a
                vw = self.k_pos * (a - p)
                if abs(e_yaw) < (self.stop_tol_rad if last else 0.05) and not last:
                    self.leg += 1
                    continue
                if (
                    last
                    and abs(e_yaw) < self.stop_tol_rad
                    and np.linalg.norm(a - p) < self.stop_tol_m
                    and speed_mps < STOP_SPEED_MPS
                ):
                    self.done = True
                    return Command(gait="stand")
                return self._body(vw, self.k_yaw * e_yaw, yaw)
            u = d / length
            s = float((p - a) @ u)
            if s >= length - 0.02 and not last:
                self.leg += 1
                continue
            remaining = length - s
            if last and remaining < 0.1:  # servo onto the end pose
                err = b - p
                if (
                    np.linalg.norm(err) < self.stop_tol_m
                    and abs(e_yaw) < self.stop_tol_rad
                    and speed_mps < STOP_SPEED_MPS
                ):
                    self.done = True
                    return Command(gait="stand")
                return self._body(self.k_pos * err, self.k_yaw * e_yaw, yaw)
            along = min(self.speed_mps, self.k_pos * remaining) if last else self.speed_mps
            cross = p - (a + s * u)
            vw = along * u - self.k_pos * cross
            return self._body(vw, self.k_yaw * e_yaw, yaw)
        self.done = True
        return Command(gait="stand")

    @staticmethod
    def _body(v_world: FloatArray, yaw_rate: float, yaw: float) -> Command:
        speed = float(np.linalg.norm(v_world))
        if speed > MAX_SPEED_MPS:
            v_world = v_world * (MAX_SPEED_MPS / speed)
        c, s = math.cos(yaw), math.sin(yaw)
        vx = c * v_world[0] + s * v_world[1]
        vy = -s * v_world[0] + c * v_world[1]
        return Command(
            float(vx), float(vy), float(np.clip(yaw_rate, -MAX_YAW_RATE_RPS, MAX_YAW_RATE_RPS))
        )


def distance_to_path(p: FloatArray, waypoints: list[PoseTuple]) -> float:
    pts = np.array([w[:2] for w in waypoints])
    best = float(np.linalg.norm(p - pts[0]))
    for a, b in itertools.pairwise(pts):
        d = b - a
        ll = float(d @ d)
        t = 0.0 if ll < 1e-12 else float(np.clip((p - a) @ d / ll, 0.0, 1.0))
        best = min(best, float(np.linalg.norm(p - (a + t * d))))
    return best


@dataclass(frozen=True)
class WalkResult:
    reached: bool
    final_pose_error_m: float
    final_yaw_error_rad: float
    tracking_rms_m: float
    real_time_factor: float
    sim_time_s: float
    wall_time_s: float
    t_s: FloatArray
    com_xy: FloatArray
    qpos: FloatArray

    def to_dict(self) -> dict[str, float | bool]:
        return {
            "reached": bool(self.reached),
            "final_pose_error_m": round(float(self.final_pose_error_m), 5),
            "final_yaw_error_rad": round(float(self.final_yaw_error_rad), 5),
            "tracking_rms_m": round(self.tracking_rms_m, 5),
            "real_time_factor": round(self.real_time_factor, 3),
            "sim_time_s": round(self.sim_time_s, 3),
        }


@dataclass
class Trace:
    """States of a simulation every ``every`` physics steps: times, CoM (x, y), qpos rows."""

    every: int = 10
    t_s: list[float] = field(default_factory=list)
    com_xy: list[FloatArray] = field(default_factory=list)
    qpos: list[FloatArray] = field(default_factory=list)

    def record(self, data: mujoco.MjData, trunk: int, nq: int) -> None:
        self.t_s.append(float(data.time))
        self.com_xy.append(data.subtree_com[trunk][:2].copy())
        self.qpos.append(data.qpos[:nq].copy())


@dataclass(frozen=True)
class WalkRun:
    """How walking on a running simulation ended (see `walk_on`)."""

    done: bool  # the tracker reached the last pose and the robot stood still after it
    fallen: bool
    path_errors_m: tuple[float, ...]  # distance to the path at each control update
    wall_time_s: float


def _advance(
    robot: Robot,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    tau: FloatArray,
    motor_scale: FloatArray | None,
    trace: Trace | None,
    step: int,
) -> int:
    """Apply the torques (scaled by the motors' strengths), step, record; the next step."""
    data.ctrl[:] = tau if motor_scale is None else tau * motor_scale
    mujoco.mj_step(model, data)
    if trace is not None and (step + 1) % trace.every == 0:
        trace.record(data, robot.trunk_id, robot.model.nq)
    return step + 1


def walk_time_limit_s(waypoints: list[PoseTuple], speed_mps: float) -> float:
    """Simulated time a walk may take: twice the time at ``speed_mps`` plus turns and 3 s."""
    length = sum(math.dist(a[:2], b[:2]) for a, b in itertools.pairwise(waypoints))
    turns = sum(abs(wrap_angle_rad(b[2] - a[2])) for a, b in itertools.pairwise(waypoints))
    return 3.0 + 2.0 * length / max(speed_mps, 1e-3) + 2.0 * turns / 0.5


def walk_on(
    robot: Robot,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    waypoints: list[PoseTuple],
    speed_mps: float = 0.25,
    *,
    ground_height_m: float = 0.0,
    settle_s: float = 0.0,
    duration_s: float | None = None,
    trace: Trace | None = None,
    push: tuple[float, FloatArray] | None = None,  # (time, impulse N s on the trunk, world)
    motor_scale: FloatArray | None = None,
) -> WalkRun:
    """Walk the robot of a running simulation along ``waypoints`` on a surface at
    ``ground_height_m``: stand ``settle_s`` first, stop when it has stood still for 0.5 s
    after the last pose, when it falls, or after ``duration_s`` (default
    `walk_time_limit_s`) of simulated time. ``motor_scale`` (12,) scales the motors'
    torques (a weaker or stronger robot)."""
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    ctl = WalkController(robot, model, ground_height_m=ground_height_m)
    tracker = PathTracker(list(waypoints), speed_mps)
    t_begin = float(data.time)
    limit = (
        t_begin
        + settle_s
        + (duration_s if duration_s is not None else walk_time_limit_s(waypoints, speed_mps))
    )
    dt = model.opt.timestep
    ctl_every = max(1, round(0.03 / dt))
    cmd = Command(gait="stand")
    errs: list[float] = []
    t_wall = time.perf_counter()
    step = 0
    stood = 0.0
    pushed = False
    fallen = False
    while data.time < limit:
        com = data.subtree_com[trunk]
        if step % ctl_every == 0:
            yaw = quat_to_rpy(data.qpos[3:7])[2]
            speed = float(np.linalg.norm(data.qvel[0:2]))
            settling = data.time < t_begin + settle_s
            cmd = Command(gait="stand") if settling else tracker.command(com[0], com[1], yaw, speed)
            if not settling and not tracker.done:
                errs.append(distance_to_path(com[:2].copy(), waypoints))
        if push is not None and not pushed and data.time >= push[0]:
            data.qvel[0:3] += np.asarray(push[1]) / robot.total_mass_kg
            pushed = True
        step = _advance(robot, model, data, ctl.torques(data, cmd), motor_scale, trace, step)
        if tracker.done:
            stood += dt
            if stood >= 0.5:  # settled in the stand after stopping
                break
        if data.qpos[2] - ground_height_m < 0.12:
            fallen = True
            break
    return WalkRun(tracker.done and not fallen, fallen, tuple(errs), time.perf_counter() - t_wall)


def square_up(
    robot: Robot,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    pose: PoseTuple,
    *,
    ground_height_m: float = 0.0,
    k_pos: float = 2.0,
    trace: Trace | None = None,
    motor_scale: FloatArray | None = None,
) -> None:
    """Two trot cycles in place servoing the CoM onto ``pose``, then a 0.5 s stand.

    A walk ends with the feet where its last steps put them, aimed ahead by the speed, and
    the body then servoed over them: not the symmetric stance jumps start from. Steps at
    rest land under the shoulders.
    """
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    ctl = WalkController(robot, model, ground_height_m=ground_height_m)
    t_end = float(data.time) + 2 * ctl.gait_period_s
    t_stand = t_end + 0.5
    dt = model.opt.timestep
    ctl_every = max(1, round(0.03 / dt))
    cmd = Command(gait="stand")
    step = 0
    while data.time < t_stand:
        if step % ctl_every == 0:
            if data.time < t_end:
                com = data.subtree_com[trunk]
                yaw = quat_to_rpy(data.qpos[3:7])[2]
                err = np.array(pose[:2]) - com[:2]
                cmd = PathTracker._body(k_pos * err, 2.0 * wrap_angle_rad(pose[2] - yaw), yaw)
            else:
                cmd = Command(gait="stand")
        step = _advance(robot, model, data, ctl.torques(data, cmd), motor_scale, trace, step)


def crouch(
    robot: Robot,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    body_height_m: float,
    duration_s: float,
    *,
    ground_height_m: float = 0.0,
    trace: Trace | None = None,
    motor_scale: FloatArray | None = None,
) -> None:
    """Stand for ``duration_s`` with the CoM at ``body_height_m`` above the surface, where
    it is in xy: the walking controller's stand (the convex MPC on the feet where they
    are) at another height, e.g. from the walking stand down into a jump's stance."""
    ctl = WalkController(robot, model, body_height_m=body_height_m, ground_height_m=ground_height_m)
    t_end = float(data.time) + duration_s
    step = 0
    while data.time < t_end:
        tau = ctl.torques(data, Command(gait="stand"))
        step = _advance(robot, model, data, tau, motor_scale, trace, step)


def place_standing(
    robot: Robot,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    pose: PoseTuple,
    ground_height_m: float,
) -> None:
    """Put the robot in its stand keyframe with its CoM at ``pose`` on a surface at
    ``ground_height_m``, at rest."""
    x0, y0, yaw0 = pose
    qpos = robot.stand_qpos.copy()
    qpos[0], qpos[1] = x0, y0
    qpos[2] += ground_height_m
    qpos[3:7] = (math.cos(yaw0 / 2), 0.0, 0.0, math.sin(yaw0 / 2))
    data.qpos[: robot.model.nq] = qpos
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    # Poses are CoM poses: place the robot so that its CoM (not its trunk) is on the pose.
    data.qpos[0] += x0 - data.subtree_com[trunk][0]
    data.qpos[1] += y0 - data.subtree_com[trunk][1]
    mujoco.mj_forward(model, data)


def walk_path(
    robot: Robot,
    waypoints: list[PoseTuple],
    speed_mps: float = 0.25,
    *,
    model: mujoco.MjModel | None = None,
    settle_s: float = 0.5,
    timeout_s: float | None = None,
    push: tuple[float, FloatArray] | None = None,  # (time, impulse N s on the trunk, world)
) -> WalkResult:
    """Walk the robot along ``waypoints`` (the first is where it starts) in MuJoCo."""
    model = model if model is not None else build_scene(robot)
    data = mujoco.MjData(model)
    place_standing(robot, model, data, waypoints[0], 0.0)
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    trace = Trace()
    duration = None if timeout_s is None else max(0.0, timeout_s - settle_s)
    run = walk_on(
        robot, model, data, waypoints, speed_mps,
        settle_s=settle_s, duration_s=duration, trace=trace, push=push,
    )  # fmt: skip
    com = data.subtree_com[trunk]
    yaw = quat_to_rpy(data.qpos[3:7])[2]
    gx, gy, gyaw = waypoints[-1]
    pos_err = math.hypot(com[0] - gx, com[1] - gy)
    yaw_err = abs(wrap_angle_rad(yaw - gyaw))
    reached = run.done and pos_err <= 0.03 and yaw_err <= math.radians(5) and data.qpos[2] > 0.2
    errs = run.path_errors_m
    rms = float(np.sqrt(np.mean(np.square(errs)))) if errs else 0.0
    return WalkResult(
        reached, pos_err, yaw_err, rms, data.time / max(run.wall_time_s, 1e-9), float(data.time),
        run.wall_time_s, np.array(trace.t_s), np.array(trace.com_xy), np.array(trace.qpos),
    )  # fmt: skip


__all__ = [
    "PathTracker",
    "Trace",
    "WalkResult",
    "WalkRun",
    "place_standing",
    "square_up",
    "walk_on",
    "walk_path",
    "walk_time_limit_s",
]
