"""A planned jump run on the robot of a running world simulation, and its landing judged.

The control law is the jump simulator's (``omnijump.sim.jump_sim``: take-off feed-forward
with base feedback through the contact forces, flight joint PD on the planned legs, landing
joint PD to the landing posture), here applied to a trajectory of the canonical jump frame
placed in the world: rotated by the edge normal's yaw and moved to the crossing point and
the take-off surface's height. The references are computed from the canonical trajectory
(``_schedule``, gravity is the same in both frames) and moved rigidly, so feed-forward
torques need no change.

The landing is judged on the scene's true geometry: the criteria of the jump simulator (trunk
never on the terrain, upright, CoM past the edge at the landing height) and, since the robot
walks on afterwards, every foot on the landing surface.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from omnijump.jump.trajectory import JumpTrajectory
from omnijump.robot import Robot
from omnijump.robot.kinematics import rpy_from_matrix
from omnijump.robot.model import FOOT_SITE_NAMES, FloatArray
from omnijump.sim.jump_sim import (
    JumpSimConfig,
    _foot_contacts,
    _foot_jacobians,
    _schedule,
    _spread_wrench,
    landing_posture,
    push_end_time_s,
)
from omnijump.sim.scene import terrain_geom_ids
from omnijump.terrain.scene_file import wrap_angle_rad
from omnijump.walk.tracker import Trace

HeightAt = Callable[[float, float], float]

FOOT_ON_SURFACE_TOL_M = 0.03


@dataclass(frozen=True)
class JumpFrame:
    """Where the canonical jump frame lies in the world: its origin (the crossing point on
    the edge, at the take-off surface's height) and the yaw of its x axis (the edge normal,
    towards the landing surface)."""

    origin_world_m: tuple[float, float, float]
    yaw_rad: float

    def to_world_xy(self, xy: FloatArray) -> FloatArray:
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        p = np.atleast_2d(xy)
        out = np.column_stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]])
        return np.asarray(out + np.asarray(self.origin_world_m[:2]), dtype=np.float64)

    def from_world_xy(self, xy: FloatArray) -> FloatArray:
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        p = np.atleast_2d(xy) - np.asarray(self.origin_world_m[:2])
        return np.column_stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]])

    def qpos_to_world(self, qpos: FloatArray, qvel: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Rows of MuJoCo (qpos, qvel) of the canonical frame moved into the world."""
        qpos, qvel = np.array(qpos, dtype=float, ndmin=2), np.array(qvel, dtype=float, ndmin=2)
        qpos[:, :2] = self.to_world_xy(qpos[:, :2])
        qpos[:, 2] += self.origin_world_m[2]
        turn = np.array([math.cos(0.5 * self.yaw_rad), 0.0, 0.0, math.sin(0.5 * self.yaw_rad)])
        for row in qpos:
            mujoco.mju_mulQuat(row[3:7], turn, row[3:7].copy())
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        vx, vy = qvel[:, 0].copy(), qvel[:, 1].copy()
        qvel[:, 0], qvel[:, 1] = c * vx - s * vy, s * vx + c * vy  # angular: body frame
        return qpos, qvel

    def qpos_from_world(self, qpos: FloatArray, qvel: FloatArray) -> tuple[FloatArray, FloatArray]:
        """One MuJoCo state of the world expressed in the canonical frame (the inverse)."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        ox, oy, oz = self.origin_world_m
        back = JumpFrame((-(c * ox + s * oy), s * ox - c * oy, -oz), -self.yaw_rad)
        q, v = back.qpos_to_world(qpos, qvel)
        return q[0], v[0]


@dataclass(frozen=True)
class Landing:
    """How a jump ended, judged on the scene (``failure_reason`` None when it landed)."""

    failure_reason: str | None
    touchdown_time_s: float | None
    com_world_m: tuple[float, float, float]
    yaw_rad: float
    d_f_m: float  # realised: the CoM's distance past the edge
    psi_f_rad: float  # realised: the yaw relative to the edge normal
    peak_torque_nm: float

    @property
    def landed(self) -> bool:
        return self.failure_reason is None


def run_jump(
    robot: Robot,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    traj: JumpTrajectory,
    frame: JumpFrame,
    surface_height_world_m: HeightAt,
    *,
    config: JumpSimConfig | None = None,
    motor_scale: FloatArray | None = None,
    trace: Trace | None = None,
) -> Landing:
    """Execute ``traj`` (canonical frame, starting at the robot's present state moved by
    ``frame``) on ``data``, hold the landing posture ``settle_s`` (as the dataset's jumps
    were judged) and judge it.

    ``surface_height_world_m(x, y)`` is the scene's true terrain height (for the judgement);
    ``trace``, a `walk.tracker.Trace`, records the states.
    """
    cfg = config if config is not None else JumpSimConfig()
    scale = np.ones(12) if motor_scale is None else np.asarray(motor_scale, dtype=float)
    h = traj.params.h_obs_m
    land_z = frame.origin_world_m[2] + h
    dt = model.opt.timestep
    t0 = float(data.time)
    t_knots = traj.t_s
    t_liftoff = float(t_knots[traj.liftoff_index])
    t_end = float(t_knots[-1])
    n_plan = int(np.ceil(t_end / dt))
    t_push = push_end_time_s(traj)
    qpos_c, qvel_c, tau_ff, load_ref = _schedule(model, traj, dt * np.arange(n_plan))
    qpos_ref, qvel_ref = frame.qpos_to_world(qpos_c, qvel_c)

    sites = [model.site(name).id for name in FOOT_SITE_NAMES]
    jac = np.zeros((12, model.nv))
    terrain = terrain_geom_ids(model)
    feet = np.array([model.geom(n).id for n in FOOT_SITE_NAMES])
    trunk_geom = model.geom("trunk_box").id
    nominal_landing_q = landing_posture(cfg)
    touchdown_q = np.array(traj.q[-1, 6:])
    kp_base = np.array([cfg.takeoff_base_kp] * 3 + [cfg.takeoff_base_kp_rot] * 3)
    kd_base = np.array([cfg.takeoff_base_kd] * 3 + [cfg.takeoff_base_kd_rot] * 3)
    mass_matrix = np.zeros((model.nv, model.nv))
    err = np.zeros(model.nv)
    nq = robot.model.nq

    touchdown: float | None = None
    trunk_hit_at: str | None = None
    peak = 0.0
    n_steps = round((t_end + cfg.settle_s + 0.2) / dt)
    for step in range(n_steps):
        mujoco.mj_step1(model, data)
        t = float(data.time) - t0
        qj, vj = data.qpos[7:nq], data.qvel[6 : 6 + 12]
        if touchdown is None and (
            step >= n_plan
            or (
                t > t_liftoff + cfg.touchdown_after_flight_fraction * (t_end - t_liftoff)
                and _foot_contacts(data, feet, terrain, land_z - 0.01).any()
            )
        ):
            touchdown = t
        if touchdown is None and t < t_push:
            q_ref, v_ref = qpos_ref[step], qvel_ref[step]
            mujoco.mj_differentiatePos(model, err, 1.0, data.qpos, q_ref)
            mujoco.mj_fullM(model, data, mass_matrix)
            accel = kp_base * err[:6] + kd_base * (v_ref[:6] - data.qvel[:6])
            _foot_jacobians(model, data, sites, jac)
            df = _spread_wrench(jac, mass_matrix[:6, :6] @ accel, load_ref[step])
            tau = tau_ff[step] - jac[:, 6:].T @ df
        elif touchdown is None:
            q_ref, v_ref = qpos_ref[step], qvel_ref[step]
            tau = (
                cfg.flight_kp_nm_per_rad * (q_ref[7:] - qj)
                + cfg.flight_kd_nms_per_rad * (v_ref[6:] - vj)
                + tau_ff[step]
            )
        else:
            blend = min(1.0, (t - touchdown) / cfg.landing_blend_s)
            landing_q = touchdown_q + blend * (nominal_landing_q - touchdown_q)
            tau = cfg.landing_kp_nm_per_rad * (landing_q - qj) - cfg.landing_kd_nms_per_rad * vj
        tau = robot.motor.saturate(tau, vj) * scale
        peak = max(peak, float(np.abs(tau).max()))
        data.ctrl[:] = tau
        mujoco.mj_step2(model, data)
        hits = np.any(data.contact.geom[: data.ncon] == trunk_geom, axis=1)
        if trunk_hit_at is None and hits.any():
            x, y, z = data.contact.pos[int(np.flatnonzero(hits)[0])]
            when = "before touchdown" if touchdown is None else "after touchdown"
            trunk_hit_at = f"{when}, at ({x:+.2f}, {y:+.2f}, {z:.2f}) m"
        if trace is not None and step % trace.every == 0:
            trace.record(data, robot.trunk_id, nq)
        if touchdown is not None and t >= touchdown + cfg.settle_s:
            break
    mujoco.mj_forward(model, data)
    return _judge(
        robot, data, traj, frame, surface_height_world_m, cfg, touchdown, trunk_hit_at, peak
    )


def _judge(
    robot: Robot,
    data: mujoco.MjData,
    traj: JumpTrajectory,
    frame: JumpFrame,
    height_at: HeightAt,
    cfg: JumpSimConfig,
    touchdown: float | None,
    trunk_hit_at: str | None,
    peak: float,
) -> Landing:
    h = traj.params.h_obs_m
    land_z = frame.origin_world_m[2] + h
    com = data.subtree_com[robot.trunk_id].copy()
    rpy = rpy_from_matrix(data.xmat[robot.trunk_id].reshape(3, 3))
    along = float(frame.from_world_xy(com[:2])[0, 0])
    psi_f = wrap_angle_rad(float(rpy[2]) - frame.yaw_rad)
    nominal_height = robot.rest_com_height_m(landing_posture(cfg))
    foot_r = robot.foot_radius_m
    reason: str | None = None
    under = float(height_at(float(com[0]), float(com[1])))
    if trunk_hit_at is not None:
        reason = f"trunk touched the terrain ({trunk_hit_at})"
    elif max(abs(rpy[0]), abs(rpy[1])) > cfg.tilt_max_rad:
        reason = f"not upright (roll {rpy[0]:+.2f}, pitch {rpy[1]:+.2f} rad)"
    elif along < cfg.edge_margin_m or abs(under - land_z) > 0.01:
        reason = f"CoM not over the landing surface ({along:+.3f} m past the edge)"
    elif abs(com[2] - land_z - nominal_height) > cfg.landing_height_tol_m:
        reason = (
            f"CoM at {com[2] - land_z:.3f} m above the landing surface, "
            f"expected {nominal_height:.3f} m"
        )
    else:
        for name in FOOT_SITE_NAMES:
            p = data.site_xpos[robot.model.site(name).id]
            if abs(p[2] - foot_r - land_z) > FOOT_ON_SURFACE_TOL_M:
                reason = f"foot {name} not on the landing surface (z {p[2] - foot_r:.3f} m)"
                break
    return Landing(
        failure_reason=reason,
        touchdown_time_s=touchdown,
        com_world_m=(float(com[0]), float(com[1]), float(com[2])),
        yaw_rad=float(rpy[2]),
        d_f_m=along,
        psi_f_rad=psi_f,
        peak_torque_nm=peak,
    )
