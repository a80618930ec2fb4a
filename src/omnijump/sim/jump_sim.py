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
from omnijump.robot import Robot
from omnijump.robot.kinematics import rpy_from_matrix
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


def _interp(t: FloatArray, t_knots: FloatArray, values: FloatArray) -> FloatArray:
    """Piecewise-linear interpolation of each column of ``values`` at the times ``t``."""
    return np.column_stack([np.interp(t, t_knots, values[:, j]) for j in range(values.shape[1])])


def _schedule(
    model: mujoco.MjModel,
    traj: JumpTrajectory,
    t: FloatArray,
    cfg: JumpSimConfig,
    t_liftoff: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Joint references and feed-forward torques at every control step of the plan.

    They depend on time only, so they are computed once before the loop: the planned contact
    torques -J^T f on the take-off intervals and, when enabled, the whole-body inverse
    dynamics (mj_rne) of the planned motion, its state interpolated in MuJoCo's layout.
    """
    t_knots = traj.t_s
    q_ref = _interp(t, t_knots, traj.q[:, 6:])
    v_ref = _interp(t, t_knots, traj.v[:, 6:])
    interval = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, len(t_knots) - 2)
    tau_ff = np.where((t < t_liftoff)[:, None], traj.joint_torque_nm[interval], 0.0)
    if cfg.inverse_dynamics_feedforward:
        accel = np.diff(traj.qvel, axis=0) / np.diff(t_knots)[:, None]
        qpos = _interp(t, t_knots, traj.qpos)
        qpos[:, 3:7] /= np.linalg.norm(qpos[:, 3:7], axis=1, keepdims=True)
        qvel = _interp(t, t_knots, traj.qvel)
        ref = mujoco.MjData(model)
        rne = np.zeros(model.nv)
        for i in range(t.size):
            ref.qpos[:] = qpos[i]
            ref.qvel[:] = qvel[i]
            ref.qacc[:] = accel[interval[i]]
            mujoco.mj_fwdPosition(model, ref)
            mujoco.mj_fwdVelocity(model, ref)
            mujoco.mj_rne(model, ref, 1, rne)
            tau_ff[i] += rne[6:]
    return q_ref, v_ref, tau_ff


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
    data.qpos[:] = traj.qpos[0]
    data.qvel[:] = traj.qvel[0]
    mujoco.mj_forward(model, data)

    t_knots = traj.t_s
    t_liftoff = float(t_knots[np.flatnonzero(traj.phase == 0)[-1]])
    t_end = float(t_knots[-1])
    terrain = terrain_geom_ids(model)
    feet = np.array([model.geom(n).id for n in FOOT_SITE_NAMES])
    trunk_geom = model.geom("trunk_box").id
    landing_q = np.tile(cfg.landing_joints_rad, 4)
    dt = model.opt.timestep
    n_steps = round((t_end + cfg.settle_s + 0.2) / dt)
    n_plan = int(np.ceil(t_end / dt))
    q_ref, v_ref, tau_ff = _schedule(model, traj, dt * np.arange(n_plan), cfg, t_liftoff)

    touchdown: float | None = None
    trunk_hit = False
    peak = np.zeros(12)
    liftoff_vel = np.full(3, np.nan)
    trace_t, trace_q, trace_com = [], [], []
    for step in range(n_steps):
        t = data.time
        qj, vj = data.qpos[7:], data.qvel[6:]
        if touchdown is None and t > t_liftoff + 0.5 * (t_end - t_liftoff):
            pairs = data.contact.geom[: data.ncon]
            foot_on_terrain = (np.isin(pairs[:, 0], feet) & np.isin(pairs[:, 1], terrain)) | (
                np.isin(pairs[:, 1], feet) & np.isin(pairs[:, 0], terrain)
            )
            if foot_on_terrain.any():
                touchdown = t
        if touchdown is None and step < n_plan:
            tau = (
                cfg.kp_nm_per_rad * (q_ref[step] - qj)
                + cfg.kd_nms_per_rad * (v_ref[step] - vj)
                + tau_ff[step]
            )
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
        if not trunk_hit and np.any(data.contact.geom[: data.ncon] == trunk_geom):
            trunk_hit = True
        if step % trace_every == 0:
            trace_t.append(data.time)
            trace_q.append(data.qpos.copy())
            trace_com.append(data.subtree_com[robot.trunk_id].copy())
        if touchdown is not None and data.time >= touchdown + cfg.settle_s:
            break

    com = data.subtree_com[robot.trunk_id].copy()
    rpy = rpy_from_matrix(data.xmat[robot.trunk_id].reshape(3, 3))
    nominal_height = robot.rest_com_height_m(landing_q)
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
