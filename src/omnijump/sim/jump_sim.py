"""A jump executed in MuJoCo: tracking controller, touchdown detection and success judgement.

Controller at the MJCF's 1 kHz step, on its torque actuators:

- take-off: feed-forward torques from the whole-body inverse dynamics of the planned motion
  (``mj_rne`` at the planned state and acceleration) plus the planned contact torques
  tau = -J^T f, and joint PD on the planned joint trajectory;
- flight: inverse-dynamics feed-forward and joint PD on the planned joints (the legs retract
  and reach as planned);
- landing, from the first contact of a foot with the terrain after half the planned flight
  (or from the end of the plan, whichever comes first): joint PD towards the landing posture,
  which absorbs the impact and then holds the robot standing.

Every command passes the motor model (clamp and torque-speed curve).

Success, as in the paper's Section IV-B made precise: ``settle_s`` after touchdown the CoM is
over the upper surface (past the edge by at least ``edge_margin_m``) at the landing height
(``landing_height_tol_m`` around the landing posture's CoM height), the trunk is upright
(roll and pitch below ``tilt_max_rad``), and the trunk never touched the terrain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.jump.trajectory import JumpTrajectory
from omnijump.robot import Robot, euler_to_mujoco
from omnijump.robot.model import FOOT_SITE_NAMES, FloatArray
from omnijump.sim.scene import ContactParams, build_scene, jump_scene_boxes, terrain_geom_ids


@dataclass(frozen=True)
class JumpSimConfig:
    kp_nm_per_rad: float = 60.0
    kd_nms_per_rad: float = 2.0
    landing_kp_nm_per_rad: float = 80.0
    landing_kd_nms_per_rad: float = 3.0
    landing_joints_rad: tuple[float, float, float] = (0.0, -0.8, 1.6)
    settle_s: float = 1.0
    edge_margin_m: float = 0.05
    landing_height_tol_m: float = 0.08
    tilt_max_rad: float = 0.35
    inverse_dynamics_feedforward: bool = True


@dataclass
class SimResult:
    """Outcome of one simulated jump, with the reason for any failure and the trace."""

    success: bool
    failure_reason: str | None
    touchdown_time_s: float | None
    landing_pose_error: dict[str, float]
    peak_torque_nm: FloatArray
    final_com_m: FloatArray
    final_rpy_rad: FloatArray
    trunk_touched_terrain: bool
    liftoff_com_vel_mps: FloatArray
    t_s: FloatArray = field(default_factory=lambda: np.zeros(0))
    qpos: FloatArray = field(default_factory=lambda: np.zeros((0, 19)))
    com_m: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))

    def summary(self) -> dict[str, Any]:
        return {
            "sim_success": self.success,
            "failure_reason": self.failure_reason,
            "sim_touchdown_time_s": self.touchdown_time_s,
            "sim_landing_pose_error": self.landing_pose_error,
            "sim_peak_torque_nm": [float(x) for x in self.peak_torque_nm],
            "sim_liftoff_com_vel_mps": [float(x) for x in self.liftoff_com_vel_mps],
        }


def _rpy(R: FloatArray) -> FloatArray:
    return np.array(
        [
            math.atan2(R[2, 1], R[2, 2]),
            math.asin(max(-1.0, min(1.0, -R[2, 0]))),
            math.atan2(R[1, 0], R[0, 0]),
        ]
    )


def _interp(t: float, t_knots: FloatArray, values: FloatArray) -> FloatArray:
    return np.array([np.interp(t, t_knots, values[:, j]) for j in range(values.shape[1])])


def simulate_jump(
    robot: Robot,
    traj: JumpTrajectory,
    *,
    contact: ContactParams | None = None,
    config: JumpSimConfig | None = None,
    trace_every: int = 10,
) -> SimResult:
    """Run ``traj`` (canonical jump frame) on the simulated robot and judge the outcome."""
    cfg = config if config is not None else JumpSimConfig()
    if traj.n_knots == 0:
        raise InvalidInputError("trajectory", traj.status, "a solved trajectory with knots")
    h = traj.params.h_obs_m
    model = build_scene(robot, jump_scene_boxes(h), contact=contact)
    data = mujoco.MjData(model)
    ref = mujoco.MjData(model)
    data.qpos[:] = traj.qpos[0]
    data.qvel[:] = traj.qvel[0]
    mujoco.mj_forward(model, data)

    t_knots = traj.t_s
    t_liftoff = float(t_knots[np.flatnonzero(traj.phase == 0)[-1]])
    t_end = float(t_knots[-1])
    accel = np.diff(traj.qvel, axis=0) / np.diff(t_knots)[:, None]
    terrain = set(int(g) for g in terrain_geom_ids(model))
    feet = {model.geom(n).id for n in FOOT_SITE_NAMES}
    trunk_geom = model.geom("trunk_box").id
    landing_q = np.tile(cfg.landing_joints_rad, 4)
    dt = model.opt.timestep
    n_steps = round((t_end + cfg.settle_s + 0.2) / dt)
    rne = np.zeros(model.nv)

    touchdown: float | None = None
    trunk_hit = False
    peak = np.zeros(12)
    liftoff_vel = np.full(3, np.nan)
    trace_t, trace_q, trace_com = [], [], []
    for step in range(n_steps):
        t = data.time
        qj, vj = data.qpos[7:], data.qvel[6:]
        if touchdown is None and t > t_liftoff + 0.5 * (t_end - t_liftoff):
            for c in data.contact[: data.ncon]:
                pair = {int(c.geom1), int(c.geom2)}
                if pair & feet and pair & terrain:
                    touchdown = t
                    break
        if touchdown is None and t < t_end:
            q_ref = _interp(t, t_knots, traj.q)
            v_ref = _interp(t, t_knots, traj.v)
            tau = cfg.kp_nm_per_rad * (q_ref[6:] - qj) + cfg.kd_nms_per_rad * (v_ref[6:] - vj)
            k = min(int(np.searchsorted(t_knots, t, side="right")) - 1, len(t_knots) - 2)
            if cfg.inverse_dynamics_feedforward:
                ref.qpos[:], ref.qvel[:] = euler_to_mujoco(q_ref, v_ref)
                ref.qacc[:] = accel[k]
                mujoco.mj_fwdPosition(model, ref)
                mujoco.mj_fwdVelocity(model, ref)
                mujoco.mj_rne(model, ref, 1, rne)
                tau = tau + rne[6:]
            if t < t_liftoff:
                tau = tau + traj.joint_torque_nm[k]
        else:
            if touchdown is None:
                touchdown = t  # the plan ended before any contact: land now
            tau = cfg.landing_kp_nm_per_rad * (landing_q - qj) - cfg.landing_kd_nms_per_rad * vj
        tau = robot.motor.saturate(tau, vj)
        peak = np.maximum(peak, np.abs(tau))
        data.ctrl[:] = tau
        mujoco.mj_step(model, data)
        if np.isnan(liftoff_vel[0]) and data.time >= t_liftoff:
            mujoco.mj_subtreeVel(model, data)
            liftoff_vel = data.subtree_linvel[robot.trunk_id].copy()
        for c in data.contact[: data.ncon]:
            if trunk_geom in (c.geom1, c.geom2):
                trunk_hit = True
        if step % trace_every == 0:
            trace_t.append(data.time)
            trace_q.append(data.qpos.copy())
            trace_com.append(data.subtree_com[robot.trunk_id].copy())
        if touchdown is not None and data.time >= touchdown + cfg.settle_s:
            break

    com = data.subtree_com[robot.trunk_id].copy()
    rpy = _rpy(data.xmat[robot.trunk_id].reshape(3, 3))
    nominal_height = _landing_com_height(robot, landing_q)
    p = traj.params
    yaw_err = math.atan2(math.sin(rpy[2] - p.psi_f_rad), math.cos(rpy[2] - p.psi_f_rad))
    error = {"d_f_m": float(com[0] - p.d_f_m), "y_m": float(com[1]), "psi_f_rad": yaw_err}
    reason: str | None = None
    if trunk_hit:
        reason = "trunk touched the terrain"
    elif max(abs(rpy[0]), abs(rpy[1])) > cfg.tilt_max_rad:
        reason = f"not upright (roll {rpy[0]:+.2f}, pitch {rpy[1]:+.2f} rad)"
    elif com[0] < cfg.edge_margin_m:
        reason = f"CoM not over the upper surface (x {com[0]:+.3f} m)"
    elif abs(com[2] - h - nominal_height) > cfg.landing_height_tol_m:
        reason = f"CoM at {com[2] - h:.3f} m above the surface, expected {nominal_height:.3f} m"
    return SimResult(
        success=reason is None,
        failure_reason=reason,
        touchdown_time_s=touchdown,
        landing_pose_error=error,
        peak_torque_nm=peak,
        final_com_m=com,
        final_rpy_rad=rpy,
        trunk_touched_terrain=trunk_hit,
        liftoff_com_vel_mps=liftoff_vel,
        t_s=np.array(trace_t),
        qpos=np.array(trace_q),
        com_m=np.array(trace_com),
    )


def _landing_com_height(robot: Robot, landing_q: FloatArray) -> float:
    """CoM height above the ground of the landing posture with its feet on the ground."""
    data = mujoco.MjData(robot.model)
    data.qpos[:] = robot.stand_qpos
    data.qpos[7:] = landing_q
    mujoco.mj_fwdPosition(robot.model, data)  # positions and subtree CoMs
    feet_z = float(min(data.site_xpos[robot.site_id(n)][2] for n in FOOT_SITE_NAMES))
    return float(data.subtree_com[robot.trunk_id][2]) - (feet_z - robot.foot_radius_m)
