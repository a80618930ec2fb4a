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

from omnijump.robot.model import Robot
from omnijump.terrain.scene_file import wrap_angle_rad
from omnijump.walk.controller import Command, WalkController, quat_to_rpy
from omnijump.walk.mpc import FloatArray

Pose = tuple[float, float, float]
MAX_SPEED_MPS = 0.6
MAX_YAW_RATE_RPS = 0.8
STOP_SPEED_MPS = 0.04  # it stands only once it has (nearly) stopped: no momentum to drift


@dataclass
class PathTracker:
    waypoints: list[Pose]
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


def distance_to_path(p: FloatArray, waypoints: list[Pose]) -> float:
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

    def summary(self) -> dict[str, float | bool]:
        return {
            "reached": bool(self.reached),
            "final_pose_error_m": round(float(self.final_pose_error_m), 5),
            "final_yaw_error_rad": round(float(self.final_yaw_error_rad), 5),
            "tracking_rms_m": round(self.tracking_rms_m, 5),
            "real_time_factor": round(self.real_time_factor, 3),
            "sim_time_s": round(self.sim_time_s, 3),
        }


def walk_path(
    robot: Robot,
    waypoints: list[Pose],
    speed_mps: float = 0.25,
    *,
    model: mujoco.MjModel | None = None,
    settle_s: float = 0.5,
    timeout_s: float | None = None,
    push: tuple[float, FloatArray] | None = None,  # (time, impulse N s on the trunk, world)
) -> WalkResult:
    """Walk the robot along ``waypoints`` (the first is where it starts) in MuJoCo."""
    from omnijump.sim.scene import build_scene

    model = model if model is not None else build_scene(robot)
    data = mujoco.MjData(model)
    x0, y0, yaw0 = waypoints[0]
    qpos = robot.stand_qpos.copy()
    qpos[0], qpos[1] = x0, y0
    qpos[3:7] = (math.cos(yaw0 / 2), 0.0, 0.0, math.sin(yaw0 / 2))
    data.qpos[: robot.model.nq] = qpos
    mujoco.mj_forward(model, data)
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    # Waypoints are CoM poses: place the robot so that its CoM (not its trunk) is on the first.
    data.qpos[0] += x0 - data.subtree_com[trunk][0]
    data.qpos[1] += y0 - data.subtree_com[trunk][1]
    mujoco.mj_forward(model, data)
    ctl = WalkController(robot, model)
    tracker = PathTracker(list(waypoints), speed_mps)
    length = sum(math.dist(a[:2], b[:2]) for a, b in itertools.pairwise(waypoints))
    turns = sum(abs(wrap_angle_rad(b[2] - a[2])) for a, b in itertools.pairwise(waypoints))
    limit = timeout_s or (settle_s + 3.0 + 2.0 * length / max(speed_mps, 1e-3) + 2.0 * turns / 0.5)
    dt = model.opt.timestep
    ctl_every = max(1, round(0.03 / dt))
    cmd = Command(gait="stand")
    log_t: list[float] = []
    log_xy: list[FloatArray] = []
    log_q: list[FloatArray] = []
    errs: list[float] = []
    t_wall = time.perf_counter()
    step = 0
    stood = 0.0
    pushed = False
    while data.time < limit:
        com = data.subtree_com[trunk]
        if step % ctl_every == 0:
            yaw = quat_to_rpy(data.qpos[3:7])[2]
            speed = float(np.linalg.norm(data.qvel[0:2]))
            cmd = (
                Command(gait="stand")
                if data.time < settle_s
                else tracker.command(com[0], com[1], yaw, speed)
            )
            if data.time >= settle_s and not tracker.done:
                errs.append(distance_to_path(com[:2].copy(), waypoints))
        if push is not None and not pushed and data.time >= push[0]:
            data.qvel[0:3] += np.asarray(push[1]) / robot.total_mass_kg
            pushed = True
        data.ctrl[:] = ctl.torques(data, cmd)
        mujoco.mj_step(model, data)
        step += 1
        if step % 10 == 0:
            log_t.append(data.time)
            log_xy.append(data.subtree_com[trunk][:2].copy())
            log_q.append(data.qpos[: robot.model.nq].copy())
        if tracker.done:
            stood += dt
            if stood >= 0.5:  # settled in the stand after stopping
                break
        if data.qpos[2] < 0.12:  # fallen
            break
    wall = time.perf_counter() - t_wall
    com = data.subtree_com[trunk]
    yaw = quat_to_rpy(data.qpos[3:7])[2]
    gx, gy, gyaw = waypoints[-1]
    pos_err = math.hypot(com[0] - gx, com[1] - gy)
    yaw_err = abs(wrap_angle_rad(yaw - gyaw))
    reached = tracker.done and pos_err <= 0.03 and yaw_err <= math.radians(5) and data.qpos[2] > 0.2
    rms = float(np.sqrt(np.mean(np.square(errs)))) if errs else 0.0
    return WalkResult(
        reached, pos_err, yaw_err, rms, data.time / max(wall, 1e-9), float(data.time), wall,
        np.array(log_t), np.array(log_xy), np.array(log_q),
    )  # fmt: skip


__all__ = ["PathTracker", "WalkResult", "walk_path"]
