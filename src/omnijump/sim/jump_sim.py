"""A jump executed in MuJoCo: tracking controller, touchdown detection and success judgement.

Controller at the MJCF's 1 kHz step, on its torque actuators; every command passes the motor
model (clamp and torque-speed curve):

- push (until ``push_end_time_s``): feed-forward torques from the floating-base inverse
  dynamics of the planned motion and the planned contact forces (tau = ID - J^T f), plus
  feedback of the base's pose and velocity through the contact forces: the wanted base
  wrench given to the four feet by a small QP (``ContactQP``, OSQP: friction pyramid, a 1 N
  floor on every foot, torque limits) and mapped by -J^T;
- from the end of the push to the lift-off knot the feet still touch but the plan's forces
  are over: the legs follow the planned motion (its inverse dynamics, no ground force, no
  joint PD), so they do not push;
- flight: inverse-dynamics feed-forward and joint PD on the planned joints (the legs retract
  and reach as planned);
- landing, from the first contact of a foot with the landing surface after half the planned
  flight. With a landing phase in the plan (``traj.has_landing``) the planned landing runs
  with its time shifted to that actual touchdown, like the push: its inverse dynamics, its
  forces plus base pose and velocity feedback through the contact QP on the feet that touch
  (a foot not yet down follows its planned joints), then, after the plan, joint PD on its
  rest posture with the rest's feed-forward (the hand-over to the stand controller); with no
  contact by ``touchdown_late_s`` after the planned touchdown it starts then. Without a
  landing phase (format-1 plans): joint PD towards the landing posture from the end of the
  plan at the latest, which absorbs the impact and then holds the robot standing.

The reference is read from the plan as the leapfrog scheme that produced it: positions at the
knots, velocities of the intervals' middles, forces centred on the knots (see ``_schedule``).

Success, as in the paper's Section IV-B made precise, and landing where planned (issue 21):
``settle_s`` after touchdown the CoM is over the landing surface (past the edge by at least
``edge_margin_m``) at the landing height (``landing_height_tol_m`` around the plan's rest
CoM height, or the landing posture's), the trunk is upright (roll and pitch below
``tilt_max_rad``), the trunk never touched the terrain, and the rest pose is the plan's: the
CoM within ``rest_position_tol_m`` (8 cm) and the yaw within ``rest_yaw_tol_rad`` (0.15
rad) of the plan's last knot as the robot ran it (moved with the start offset it did not
know of).

A ``Perturbation`` (sim/perturbation.py) perturbs what the robot does not know: where it
really stands (the plan runs from the pose the robot believes it has), its initial velocity,
the ground's friction and each motor's strength. A seed fixes the draw, so a simulation is
deterministic.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.geometry import FloatArray, rpy_from_matrix, wrap_angle_rad
from omnijump.jump.trajectory import JumpTrajectory
from omnijump.robot import Robot
from omnijump.robot.kinematics import euler_to_mujoco_rows
from omnijump.robot.model import FOOT_SITE_NAMES
from omnijump.sim.contact_qp import ContactQP
from omnijump.sim.perturbation import Perturbation, PerturbationDraw, draw_perturbation
from omnijump.sim.scene import (
    ContactConfig,
    build_scene,
    jump_scene_boxes,
    jump_scene_ground_m,
    terrain_geom_ids,
)

# A foot contact counts as on the landing surface within this height of it: MuJoCo's contact
# points lie within a few millimetres of the surface (the penetration), and the next surface
# of a jump (the other side of the edge) is at least 5 cm away.
SURFACE_BAND_M = 0.02


@dataclass(frozen=True)
class JumpSimConfig:
    # Take-off: base pose and velocity feedback, per unit of the base's inertia (so 1/s^2 and
    # 1/s); the orientation three times stiffer, since its error at lift-off is carried
    # through the whole flight.
    takeoff_base_kp: float = 900.0
    takeoff_base_kd: float = 60.0
    takeoff_base_kp_rot: float = 2700.0
    takeoff_base_kd_rot: float = 180.0
    # Flight: joint PD on the planned legs.
    flight_kp_nm_per_rad: float = 60.0
    flight_kd_nms_per_rad: float = 2.0
    # Landing: joint PD from the plan's touchdown posture, blended over landing_blend_s to
    # the landing posture. The abad joints of that posture turn outwards: sliding sideways,
    # the feet's friction tips a robot whose half-width is below mu times its CoM height
    # (0.6 x 0.3 m against ~0.1 m standing); splayed 0.2-0.3 rad it rides out 1 m/s sideways
    # on flat ground (0.3 landed 3 more of 64 optimal core-region jumps than 0.2).
    landing_kp_nm_per_rad: float = 80.0
    landing_kd_nms_per_rad: float = 3.0
    landing_joints_rad: tuple[float, float, float] = (0.0, -0.8, 1.6)
    landing_abad_splay_rad: float = 0.3
    landing_blend_s: float = 0.3
    # A foot on the landing surface counts as touchdown only after this share of the planned
    # flight: earlier it is a foot grazing the step's top, not a landing.
    touchdown_after_flight_fraction: float = 0.5
    # With a landing phase: the landing starts when touchdown_min_feet feet touch the upper
    # surface (the plan puts all four down together; one foot on the step's top before the
    # others is mostly a graze in flight: with 2 instead of 1, 14 instead of 13 of the 18
    # noisy core jumps of `bench sim --samples 30 --seed 0` landed, the nominal ones all in
    # both), or touchdown_late_s after the planned touchdown if they have not by then.
    touchdown_late_s: float = 0.05
    touchdown_min_feet: int = 2
    # Landing phase: base pose and velocity feedback through the contact forces, per unit of
    # the base's inertia; the orientation's as in the take-off, the position's softer: with
    # the take-off's 900 / 60 the lateral-jump scene's re-optimised jump rolled over while
    # its feet hopped after the impact. 600 / 50 landed it, and on the 23 optimal jumps of
    # `bench sim --samples 30 --seed 0` as many as 900 / 60 (18 / 18 nominal, 13 / 18 with
    # typical noise; rest position error p95 0.013 against 0.025 m; 400 / 40 with the
    # orientation at 1200 / 120 landed one noisy jump fewer).
    landing_base_kp: float = 600.0
    landing_base_kd: float = 50.0
    landing_base_kp_rot: float = 2700.0
    landing_base_kd_rot: float = 180.0
    # The landing's forces through the contact QP (friction pyramid, torque limits; OSQP)
    # rather than the plain load-weighted least-norm share.
    landing_qp: bool = True
    # The same for the push (all four feet on the ground).
    takeoff_qp: bool = True
    # After the plan: keep balancing on the rest pose through the contact forces (True) or
    # hold the rest posture by joint PD (False).
    rest_balance: bool = False
    # Judgement.
    settle_s: float = 1.0
    edge_margin_m: float = 0.05
    landing_height_tol_m: float = 0.08
    tilt_max_rad: float = 0.35
    # Landing where planned (issue 21's targets): the rest CoM within the p95 target of the
    # rest position error (8 cm) of the plan's last knot, the yaw within its p95 target
    # (0.15 rad). Beyond them the jump is not the one whose margins were measured.
    rest_position_tol_m: float = 0.08
    rest_yaw_tol_rad: float = 0.15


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
    planned_liftoff_com_vel_mps: FloatArray
    # The rest pose against the plan's last knot as the robot ran it (moved with the start
    # offset it did not know of): horizontal CoM distance and |yaw difference|.
    rest_position_error_m: float = float("nan")
    rest_yaw_error_rad: float = float("nan")
    perturbation: PerturbationDraw = field(default_factory=PerturbationDraw.none)
    wall_time_s: float = 0.0
    t_s: FloatArray = field(default_factory=lambda: np.zeros(0))
    qpos: FloatArray = field(default_factory=lambda: np.zeros((0, 19)))
    com_m: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def liftoff_velocity_error_frac(self) -> float:
        """|v_liftoff - v_planned| / |v_planned| of the CoM (NaN if it never lifted off)."""
        planned = float(np.linalg.norm(self.planned_liftoff_com_vel_mps))
        miss = float(np.linalg.norm(self.liftoff_com_vel_mps - self.planned_liftoff_com_vel_mps))
        return miss / planned if planned > 0 else float("nan")

    def to_dict(self) -> dict[str, Any]:
        return {
            "sim_success": self.success,
            "failure_reason": self.failure_reason,
            "sim_touchdown_time_s": self.touchdown_time_s,
            "sim_landing_pose_error": self.landing_pose_error,
            "sim_peak_torque_nm": [float(x) for x in self.peak_torque_nm],
            "sim_liftoff_com_vel_mps": [float(x) for x in self.liftoff_com_vel_mps],
            "sim_planned_liftoff_com_vel_mps": [float(x) for x in self.planned_liftoff_com_vel_mps],
            "sim_liftoff_velocity_error_frac": self.liftoff_velocity_error_frac,
            "sim_rest_position_error_m": self.rest_position_error_m,
            "sim_rest_yaw_error_rad": self.rest_yaw_error_rad,
            "sim_noise": asdict(self.perturbation),
            "sim_wall_time_s": self.wall_time_s,
        }


def _leapfrog_breakpoints(t_knots: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Times and values of the plan's velocities as the leapfrog scheme means them.

    The optimiser's velocity after a step (``v[k+1]``) is the mean over the interval, the
    velocity at its middle; the first knot's is the true initial velocity (the first step is
    a half kick). Between these points the velocity is linear: constant accelerations, the
    kicks of the planned forces, each centred on its knot.
    """
    mids = 0.5 * (t_knots[:-1] + t_knots[1:])
    times = np.concatenate([[t_knots[0]], mids, [t_knots[-1]]])
    values = np.vstack([v[:1], v[1:], v[-1:]])
    return times, values


def push_end_time_s(traj: JumpTrajectory) -> float:
    """When the planned push ends: half an interval before the lift-off knot.

    The last force's kick spans its knot +- half an interval; after it the body is ballistic
    (its velocity falls at g from the last interval's mean to the first flight interval's)
    while the unloaded feet still touch the ground until the lift-off knot.
    """
    i_lo = traj.liftoff_index
    return float(0.5 * (traj.t_s[i_lo - 1] + traj.t_s[i_lo]))


def _reference(
    traj: JumpTrajectory,
    first: int,
    last: int,
    t: FloatArray,
    v_first: FloatArray,
    hold_base_from: int | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The plan's knots ``first..last`` read as leapfrog at times ``t`` (held after the last):
    Euler-layout positions and velocities, and MuJoCo-layout accelerations of the smooth
    leapfrog velocities (rows of ``t``).

    ``v_first`` is the true velocity at the first knot (the leapfrog mean velocities start
    half an interval later). ``hold_base_from``: from the interval that ends at this knot on,
    the base's velocities are the leapfrog ones, without the correction that would carry
    them through the knots (see ``_schedule``); its positions still pass through the knots.
    """
    t_knots = traj.t_s[first : last + 1]
    q_knots = traj.q[first : last + 1]
    times, values = _leapfrog_breakpoints(
        t_knots, np.vstack([v_first, traj.v[first + 1 : last + 1]])
    )
    # Integrate on a fine grid (exact for piecewise-linear velocity), then take out the drift
    # at the knots (where accelerations change within an interval the integral misses the
    # next knot by up to (a_k+1 - a_k) dt^2 / 8, which adds up to centimetres at the feet
    # in flight) by a constant velocity correction per interval.
    t_fine = np.union1d(times, np.linspace(t_knots[0], t_knots[-1], 4 * t.size + 1))
    v_fine = _interp_columns(t_fine, times, values, hold=True)
    steps = 0.5 * (v_fine[1:] + v_fine[:-1]) * np.diff(t_fine)[:, None]
    q_fine = q_knots[0] + np.vstack([np.zeros((1, v_fine.shape[1])), np.cumsum(steps, axis=0)])
    drift = q_knots - _interp_columns(t_knots, t_fine, q_fine, hold=True)
    t_plan = np.clip(t, t_knots[0], t_knots[-1])
    q = _interp_columns(t_plan, t_fine, q_fine, hold=True) + _interp_columns(
        t_plan, t_knots, drift, hold=True
    )
    interval = np.clip(np.searchsorted(t_knots, t_plan, side="right") - 1, 0, t_knots.size - 2)
    qd_leapfrog = _interp_columns(t_plan, times, values, hold=True)
    correction = np.diff(drift, axis=0) / np.diff(t_knots)[:, None]
    if hold_base_from is not None:
        correction[hold_base_from - first - 1 :, :6] = 0.0
    qd = qd_leapfrog + correction[interval]
    if t_plan.size and t_plan[-1] >= t_knots[-1]:
        qd[t_plan >= t_knots[-1]] = qd_leapfrog[t_plan >= t_knots[-1]]
    qvel_leapfrog = euler_to_mujoco_rows(q, qd_leapfrog)[1]
    # Accelerations of the smooth leapfrog velocities: the drift correction steps at the knots
    # and its derivative would put torque spikes of 3x the clamp into the feed-forward.
    qacc = np.gradient(qvel_leapfrog, t, axis=0) if t.size > 1 else np.zeros_like(qvel_leapfrog)
    return q, qd, qacc


def _inverse_dynamics(
    model: mujoco.MjModel,
    qpos: FloatArray,
    qvel: FloatArray,
    qacc: FloatArray,
    f_plan: FloatArray,
    grounded: np.ndarray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per row: the joint torques of the floating-base inverse dynamics (mj_rne, no
    contact), the feet's forces (12,), the planned ones corrected by the least change that
    makes them produce exactly the base's acceleration (rows where ``grounded``; zero
    elsewhere), and their joint torques J^T f at the reference."""
    ref = mujoco.MjData(model)
    rne = np.zeros(model.nv)
    jac = np.zeros((12, model.nv))
    sites = [model.site(name).id for name in FOOT_SITE_NAMES]
    tau_id = np.zeros((qpos.shape[0], 12))
    force = np.zeros((qpos.shape[0], 12))
    jtf = np.zeros((qpos.shape[0], 12))
    for i in range(qpos.shape[0]):
        ref.qpos[:] = qpos[i]
        ref.qvel[:] = qvel[i]
        ref.qacc[:] = qacc[i]
        mujoco.mj_fwdPosition(model, ref)
        mujoco.mj_fwdVelocity(model, ref)
        mujoco.mj_rne(model, ref, 1, rne)
        tau_id[i] = rne[6:]
        if grounded[i]:
            _foot_jacobians(model, ref, sites, jac)
            load = f_plan[i].reshape(4, 3)[:, 2]
            force[i] = f_plan[i] + _spread_wrench(jac, rne[:6] - jac[:, :6].T @ f_plan[i], load)
            jtf[i] = jac[:, 6:].T @ force[i]
    return tau_id, force, jtf


def _schedule(model: mujoco.MjModel, traj: JumpTrajectory, t: FloatArray) -> Schedule:
    """Take-off and flight (knots up to touchdown) at times ``t``.

    They depend on time only, so they are computed once before the loop. The reference reads
    the plan as the leapfrog scheme that produced it: velocities linear between the interval
    middles (``_leapfrog_breakpoints``), positions their integral from the initial pose
    (corrected to pass through the knots), forces constant over each knot's kick and zero after
    the push (``push_end_time_s``). So positions, velocities, accelerations and forces agree
    with each other. The feed-forward is the floating-base inverse dynamics of that motion
    (mj_rne) minus the contact torques J^T f, with f the planned forces corrected by the least
    change that makes them produce exactly the base's planned acceleration.

    From the last push interval on, the base's velocities are the leapfrog ones, without the
    constant correction that carries the integral through the next knot: over that interval
    the leapfrog plan cannot match both (its integral misses the lift-off knot by
    (a_push + g) dt^2 / 8, about 9 mm upwards and 0.014 rad of yaw for a turning jump), and
    the correction made the base's velocity reference leave the ground 0.26 m/s (12 %)
    faster upwards and 10 % faster in yaw than the plan's lift-off velocity. The flight
    multiplies a velocity error by its duration; the base's positions still pass through
    the knots (the position feedback pulls the last millimetres), and the joints' references
    are unchanged (the feet must clear the step).
    """
    td = traj.touchdown_index
    n_lo = traj.liftoff_index
    t_push = push_end_time_s(traj)
    q, qd, qacc = _reference(traj, 0, td, t, traj.v[0], hold_base_from=n_lo)
    qpos, qvel = euler_to_mujoco_rows(q, qd)
    # Force k over its kick [mid_{k-1}, mid_k] (the first from t_0), none after the push.
    mids = 0.5 * (traj.t_s[:-1] + traj.t_s[1:])
    kick = np.clip(np.searchsorted(mids, t, side="right"), 0, n_lo)
    f_plan = np.zeros((t.size, 12))
    pushing = t < t_push
    f_plan[pushing] = traj.grf_n[kick[pushing]].reshape(-1, 12)
    tau_id, force, jtf = _inverse_dynamics(model, qpos, qvel, qacc, f_plan, pushing)
    return Schedule(qpos, qvel, tau_id, force, jtf, f_plan.reshape(-1, 4, 3)[:, :, 2])


@dataclass(frozen=True)
class Schedule:
    """A stretch of the plan at every control step: state references (MuJoCo layout), the
    inverse-dynamics joint torques without contact, the planned feet's forces (corrected to
    give the base's planned acceleration; zero where none are planned), their joint torques
    J^T f at the reference, and the planned normal loads."""

    qpos: FloatArray  # (n, 19)
    qvel: FloatArray  # (n, 18)
    tau_id_nm: FloatArray  # (n, 12): mj_rne's joint part
    force_n: FloatArray  # (n, 12)
    jtf_nm: FloatArray  # (n, 12)
    load_n: FloatArray  # (n, 4)

    @property
    def tau_ff_nm(self) -> FloatArray:
        """Feed-forward joint torques at the reference, ID - J^T f."""
        return np.asarray(self.tau_id_nm - self.jtf_nm, dtype=float)


def landing_schedule(model: mujoco.MjModel, traj: JumpTrajectory, t: FloatArray) -> Schedule:
    """The landing phase (knots touchdown..rest) at plan times ``t`` (>= the touchdown knot's;
    held after rest).

    The touchdown velocity is the flight's extrapolated half an interval (the last flight
    velocity is that interval's mean; the base falls at g). Force k acts over its kick,
    [mid_{k-1}, mid_k] (from touchdown for the first), the last one on to rest and after it:
    it holds the robot up.
    """
    td, n = traj.touchdown_index, traj.n_knots
    v_td = traj.v[td] + 0.5 * (traj.v[td] - traj.v[td - 1])
    q, qd, qacc = _reference(traj, td, n - 1, t, v_td)
    qpos, qvel = euler_to_mujoco_rows(q, qd)
    mids = 0.5 * (traj.t_s[:-1] + traj.t_s[1:])
    kick = np.clip(np.searchsorted(mids, t, side="right"), td, n - 2)
    f_plan = traj.grf_n[kick].reshape(-1, 12)
    grounded = np.ones(t.size, dtype=bool)
    tau_id, force, jtf = _inverse_dynamics(model, qpos, qvel, qacc, f_plan, grounded)
    return Schedule(qpos, qvel, tau_id, force, jtf, f_plan.reshape(-1, 4, 3)[:, :, 2])


def standing_height_m(robot: Robot, traj: JumpTrajectory, cfg: JumpSimConfig) -> float:
    """The CoM height above the landing surface a landed robot stands at: the plan's rest,
    or (no landing phase) the landing posture's."""
    if traj.has_landing:
        return float(traj.com_pos_m[-1, 2]) - traj.params.h_obs_m
    return robot.rest_com_height_m(landing_posture(cfg))


def rest_off_plan(position_error_m: float, yaw_error_rad: float, cfg: JumpSimConfig) -> str | None:
    """Why a rest this far from the plan's is no landing where planned (None: it is one)."""
    if position_error_m > cfg.rest_position_tol_m:
        return (
            f"rest off the plan ({position_error_m:.3f} m from the planned rest, "
            f"tolerance {cfg.rest_position_tol_m:.3f} m)"
        )
    if yaw_error_rad > cfg.rest_yaw_tol_rad:
        return (
            f"rest yaw off the plan ({yaw_error_rad:.3f} rad from the planned yaw, "
            f"tolerance {cfg.rest_yaw_tol_rad:.3f} rad)"
        )
    return None


def landing_posture(cfg: JumpSimConfig) -> FloatArray:
    """The landing controller's joint targets (12,), right legs' abad out to -y, left to +y."""
    q = np.tile(cfg.landing_joints_rad, 4)
    q[0::3] += cfg.landing_abad_splay_rad * np.array([-1.0, 1.0, -1.0, 1.0])  # FR FL HR HL
    return q


def _interp_columns(
    t: FloatArray, t_knots: FloatArray, values: FloatArray, hold: bool = False
) -> FloatArray:
    """Piecewise-linear interpolation of each column; after the last knot zero or held."""
    right = None if hold else 0.0
    return np.column_stack(
        [np.interp(t, t_knots, values[:, j], right=right) for j in range(values.shape[1])]
    )


def _perturbed(
    qpos: FloatArray, qvel: FloatArray, pivot_xy: FloatArray, draw: PerturbationDraw
) -> tuple[FloatArray, FloatArray]:
    """Rows of (qpos, qvel) moved by the draw's rigid offset: yaw about the pivot, then shift.

    The shift is along (x) and across (y) the jump line of the canonical frame.
    """
    dx, dy, dyaw = draw.takeoff_offset(0)
    c, s = math.cos(dyaw), math.sin(dyaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    turn = np.array([math.cos(0.5 * dyaw), 0.0, 0.0, math.sin(0.5 * dyaw)])
    qpos, qvel = np.array(qpos, copy=True), np.array(qvel, copy=True)
    pivot = np.array([pivot_xy[0], pivot_xy[1], 0.0])
    qpos[:, :3] = (qpos[:, :3] - pivot) @ rot.T + pivot
    qpos[:, :2] += [dx, dy]
    for row in qpos:
        mujoco.mju_mulQuat(row[3:7], turn, row[3:7].copy())
    qvel[:, :3] = qvel[:, :3] @ rot.T  # world-frame linear velocity; angular is body-frame
    return qpos, qvel


def _placed_rest(
    traj: JumpTrajectory, pivot_xy: FloatArray, draw: PerturbationDraw
) -> tuple[FloatArray, float]:
    """The plan's last knot (CoM xy, yaw) as the robot runs it: moved like ``_perturbed``.

    The robot does not know its start offset, so its whole plan, rest pose included, moves
    with it; what is left is the controller's error. Without a landing phase the last knot is
    the touchdown, whose CoM the optimiser puts over (d_f, 0) with yaw psi_f; with one it is
    the rest, at the same (d_f, 0), psi_f.
    """
    dx, dy, dyaw = draw.takeoff_offset(0)
    c, s = math.cos(dyaw), math.sin(dyaw)
    rel = traj.com_pos_m[-1, :2] - pivot_xy
    xy = np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]]) + pivot_xy + [dx, dy]
    return xy, float(traj.q[-1, 5]) + dyaw


def _foot_contacts(
    data: mujoco.MjData, foot_geoms: np.ndarray, terrain: np.ndarray, surface_z_m: float
) -> np.ndarray:
    """Which feet touch the landing surface now, (4,) bools in FOOT_SITE_NAMES order.

    Only contacts on a walkable face count (normal within ~45 deg of vertical) within
    ``SURFACE_BAND_M`` of the landing surface's height ``surface_z_m``: a foot brushing the
    step's face, still on the lower ground of a jump up or on the platform a jump down
    leaves, is no touchdown.
    """
    touching = np.zeros(4, dtype=bool)
    for i in range(data.ncon):
        a, b = data.contact.geom[i]
        if a in terrain and b in foot_geoms:
            foot = b
        elif b in terrain and a in foot_geoms:
            foot = a
        else:
            continue
        on_surface = abs(data.contact.pos[i][2] - surface_z_m) <= SURFACE_BAND_M
        if abs(data.contact.frame[i][2]) > 0.7 and on_surface:
            touching |= foot_geoms == foot
    return touching


def _spread_wrench(
    jac: FloatArray, wrench: FloatArray, load_n: FloatArray, active: np.ndarray | None = None
) -> FloatArray:
    """The change of the four feet's forces (12,) that adds ``wrench`` to the base.

    Least norm weighted by each foot's load (``load_n``, the planned normal forces): a
    lightly loaded foot gets little of the correction, so it neither slips nor lifts off
    (with the plain least-norm share the unloading front foot of a yawed take-off slid 5 cm).
    ``active`` (4 bools): only these feet share it.
    """
    weight = np.repeat(np.maximum(load_n, 0.0) + 5.0, 3)
    if active is not None:
        weight = weight * np.repeat(active, 3)
    A = jac[:, :6].T * weight  # columns scaled: f = W g, A W g = wrench
    g = np.linalg.lstsq(A, wrench, rcond=None)[0]
    return np.asarray(weight * g, dtype=np.float64)


def _placing_rotation(qpos_plan: FloatArray, qpos_placed: FloatArray) -> FloatArray:
    """The rotation (3, 3) that placing a reference row applied: placed base orientation
    times the plan's transposed."""
    plan, placed = np.zeros(9), np.zeros(9)
    mujoco.mju_quat2Mat(plan, qpos_plan[3:7])
    mujoco.mju_quat2Mat(placed, qpos_placed[3:7])
    return np.asarray(placed.reshape(3, 3) @ plan.reshape(3, 3).T, dtype=float)


def _turned_forces(force_n: FloatArray, rotation: FloatArray) -> FloatArray:
    """Rows of the four feet's forces (n, 12) turned by ``rotation``."""
    return np.asarray((force_n.reshape(-1, 4, 3) @ rotation.T).reshape(-1, 12), dtype=float)


def _landing_torques(
    jac: FloatArray,
    wrench: FloatArray,
    force_n: FloatArray,
    load_n: FloatArray,
    tau_id_nm: FloatArray,
    contact: np.ndarray,
    swing_pd_nm: FloatArray,
    qp: ContactQP | None = None,
) -> FloatArray:
    """Joint torques (12,) of the landing: the planned forces plus the base feedback
    ``wrench``, carried by the feet on the ground and mapped by the actual -J^T, on top of the
    plan's inverse dynamics; a foot not yet down follows its planned joints (``swing_pd_nm``)
    and its planned force goes to the others. With ``qp`` the forces are then bounded by the
    friction pyramid and the torque limits (``ContactQP``).
    """
    mask = np.repeat(contact, 3)
    if not contact.any():
        return tau_id_nm + swing_pd_nm
    carried = np.where(mask, force_n, 0.0)
    missing = jac[:, :6].T @ (force_n - carried)
    f = carried + _spread_wrench(jac, wrench + missing, load_n, contact)
    if qp is not None:
        wanted = jac[:, :6].T @ force_n + wrench
        f = qp.solve(jac[:, :6], jac[:, 6:], wanted, f, tau_id_nm, contact)
    tau = tau_id_nm - jac[:, 6:].T @ f
    return np.where(mask, tau, tau_id_nm + swing_pd_nm)


@dataclass(frozen=True)
class TrunkHit:
    """The first contact of the trunk with the terrain: where, and when after touchdown
    (``None``: before it)."""

    pos_m: tuple[float, float, float]
    after_touchdown_s: float | None


@dataclass(frozen=True)
class ControlledJump:
    """What ``control_jump`` saw: touchdown time (from the start of the plan), the trunk's
    first terrain contact, each motor's peak torque and the CoM velocity at lift-off."""

    touchdown_time_s: float | None
    trunk_hit: TrunkHit | None
    peak_torque_nm: FloatArray
    liftoff_com_vel_mps: FloatArray
    liftoff_angmom: FloatArray = field(default_factory=lambda: np.full(3, np.nan))


PlaceRefs = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]


def control_jump(
    robot: Robot,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    traj: JumpTrajectory,
    place: PlaceRefs,
    *,
    land_z_m: float,
    config: JumpSimConfig,
    motor_scale: FloatArray,
    on_step: Callable[[int, mujoco.MjData], None] | None = None,
) -> ControlledJump:
    """Run the jump controller (module doc) on ``data`` from its present state until
    ``settle_s`` after touchdown.

    ``traj`` is in the canonical jump frame; ``place(qpos_rows, qvel_rows)`` moves its
    references to where the robot runs them (the dataset's noise offset, or the world frame
    of an executed plan). ``land_z_m``: the landing surface's height in ``data``'s frame (a
    foot touching at or above it, 1 cm tolerance, is the touchdown). Every jump this library
    simulates, in the dataset and when executing a plan, runs through here.
    """
    cfg = config
    ctl = _JumpController(robot, model, traj, place, land_z_m, cfg)
    t0 = float(data.time)
    dt = model.opt.timestep
    n_steps = round((ctl.t_end + cfg.settle_s + 0.2) / dt)
    trunk_geom = model.geom("trunk_box").id
    scale = np.asarray(motor_scale, dtype=float)

    touchdown: float | None = None
    trunk_hit: TrunkHit | None = None
    peak = np.zeros(12)
    liftoff_vel = np.full(3, np.nan)
    liftoff_angmom = np.full(3, np.nan)
    for step in range(n_steps):
        mujoco.mj_step1(model, data)  # kinematics and dynamics terms of the current state
        t = float(data.time) - t0
        if touchdown is None and ctl.touched_down(data, t):
            touchdown = t  # first foot on the ground (or the plan ended: land now)
        tau = ctl.torque(data, step, t, touchdown)
        tau = robot.motor.saturate(tau, data.qvel[6 : 6 + 12]) * scale
        peak = np.maximum(peak, np.abs(tau))
        data.ctrl[:] = tau
        mujoco.mj_step2(model, data)
        if np.isnan(liftoff_vel[0]) and float(data.time) - t0 >= ctl.t_liftoff:
            mujoco.mj_subtreeVel(model, data)
            liftoff_vel = data.subtree_linvel[robot.trunk_id].copy()
            liftoff_angmom = data.subtree_angmom[robot.trunk_id].copy()
        hits = np.any(data.contact.geom[: data.ncon] == trunk_geom, axis=1)
        if trunk_hit is None and hits.any():
            x, y, z = data.contact.pos[int(np.flatnonzero(hits)[0])]
            after = None if touchdown is None else float(data.time) - t0 - touchdown
            trunk_hit = TrunkHit((float(x), float(y), float(z)), after)
        if on_step is not None:
            on_step(step, data)
        if touchdown is not None and float(data.time) - t0 >= touchdown + cfg.settle_s:
            break
    return ControlledJump(touchdown, trunk_hit, peak, liftoff_vel, liftoff_angmom)


class _JumpController:
    """``control_jump``'s references, computed once, and its torques at each step."""

    def __init__(
        self,
        robot: Robot,
        model: mujoco.MjModel,
        traj: JumpTrajectory,
        place: PlaceRefs,
        land_z_m: float,
        cfg: JumpSimConfig,
    ) -> None:
        self.robot, self.model, self.cfg, self.land_z_m = robot, model, cfg, land_z_m
        t_knots = traj.t_s
        self.t_liftoff = float(t_knots[traj.liftoff_index])
        t_td = float(t_knots[traj.touchdown_index])
        self.t_end = float(t_knots[-1])
        self.landing_phase = traj.has_landing
        self.dt = dt = model.opt.timestep
        self.n_plan = int(np.ceil(t_td / dt))  # take-off and flight
        self.t_push = push_end_time_s(traj)
        self.lift = lift = _schedule(model, traj, dt * np.arange(self.n_plan))
        self.qpos_ref, self.qvel_ref = place(lift.qpos, lift.qvel)
        # The planned forces are in the plan's frame: turned as ``place`` turns the references
        # (joint torques need no change, the placing is rigid and keeps gravity's direction).
        turn = _placing_rotation(lift.qpos[0], self.qpos_ref[0])
        self.lift_force = _turned_forces(lift.force_n, turn)
        self.takeoff_qp = ContactQP(traj.mu, robot.torque_limit_nm) if cfg.takeoff_qp else None
        if self.landing_phase:
            self.n_land = int(np.ceil((self.t_end - t_td) / dt)) + 1
            self.land = land = landing_schedule(model, traj, t_td + dt * np.arange(self.n_land))
            self.land_qpos, self.land_qvel = place(land.qpos, land.qvel)
            self.land_force = _turned_forces(land.force_n, turn)
            self.rest_q = np.array(traj.q[-1, 6:])
            self.qp = ContactQP(traj.mu, robot.torque_limit_nm) if cfg.landing_qp else None
        self.latest_touchdown = t_td + cfg.touchdown_late_s if self.landing_phase else t_td
        self.earliest_touchdown = self.t_liftoff + cfg.touchdown_after_flight_fraction * (
            t_td - self.t_liftoff
        )
        self.sites = [model.site(name).id for name in FOOT_SITE_NAMES]
        self.jac = np.zeros((12, model.nv))
        self.terrain = terrain_geom_ids(model)
        self.feet = np.array([model.geom(n).id for n in FOOT_SITE_NAMES])
        self.nominal_landing_q = landing_posture(cfg)
        self.touchdown_q = np.array(traj.q[traj.touchdown_index, 6:])
        self.kp_base = np.array([cfg.takeoff_base_kp] * 3 + [cfg.takeoff_base_kp_rot] * 3)
        self.kd_base = np.array([cfg.takeoff_base_kd] * 3 + [cfg.takeoff_base_kd_rot] * 3)
        self.kp_land = np.array([cfg.landing_base_kp] * 3 + [cfg.landing_base_kp_rot] * 3)
        self.kd_land = np.array([cfg.landing_base_kd] * 3 + [cfg.landing_base_kd_rot] * 3)
        self.mass_matrix = np.zeros((model.nv, model.nv))
        self.err = np.zeros(model.nv)

    def touched_down(self, data: mujoco.MjData, t: float) -> bool:
        """Touchdown now: enough feet on the landing surface after the earliest time, or the
        latest time reached."""
        cfg = self.cfg
        if t >= self.latest_touchdown:
            return True
        if t <= self.earliest_touchdown:
            return False
        need = cfg.touchdown_min_feet if self.landing_phase else 1
        on = _foot_contacts(data, self.feet, self.terrain, self.land_z_m)
        return bool(on.sum() >= need)

    def torque(
        self, data: mujoco.MjData, step: int, t: float, touchdown: float | None
    ) -> FloatArray:
        """The joint torques commanded at this step (before the motor model)."""
        cfg, lift = self.cfg, self.lift
        nq = self.robot.model.nq
        qj, vj = data.qpos[7:nq], data.qvel[6 : 6 + 12]
        i = min(step, self.n_plan - 1)
        if touchdown is None and t < self.t_push:
            return self._push_torque(data, i)
        if touchdown is None and t < self.t_liftoff:
            # The push is over but the feet still touch until the lift-off knot: the legs
            # follow the planned motion (its inverse dynamics, no ground force) without
            # pushing. Joint PD here, on legs almost stretched, pushed the robot off 0.3 m/s
            # too fast.
            return np.array(lift.tau_ff_nm[i], copy=True)
        if touchdown is None:
            q_ref, v_ref = self.qpos_ref[i], self.qvel_ref[i]
            return np.asarray(
                cfg.flight_kp_nm_per_rad * (q_ref[7:] - qj)
                + cfg.flight_kd_nms_per_rad * (v_ref[6:] - vj)
                + lift.tau_ff_nm[i]
            )
        if self.landing_phase:
            return self._landing_torque(data, t, touchdown, qj, vj)
        # From the plan's touchdown posture (where the optimiser put the feet for this
        # landing) to the standing one: a step change of targets at impact made the legs
        # kick the robot over.
        blend = min(1.0, (t - touchdown) / cfg.landing_blend_s)
        landing_q = self.touchdown_q + blend * (self.nominal_landing_q - self.touchdown_q)
        return np.asarray(
            cfg.landing_kp_nm_per_rad * (landing_q - qj) - cfg.landing_kd_nms_per_rad * vj
        )

    def _push_torque(self, data: mujoco.MjData, i: int) -> FloatArray:
        # Base pose and velocity feedback through the contact forces: the least change of
        # the four forces that adds the wanted base wrench, mapped by -J^T. Better
        # conditioned than joint PD near the stretched legs at lift-off, where a small
        # joint error means a large force.
        model, jac, lift = self.model, self.jac, self.lift
        q_ref, v_ref = self.qpos_ref[i], self.qvel_ref[i]
        mujoco.mj_differentiatePos(model, self.err, 1.0, data.qpos, q_ref)
        mujoco.mj_fullM(model, data, self.mass_matrix)
        accel = self.kp_base * self.err[:6] + self.kd_base * (v_ref[:6] - data.qvel[:6])
        _foot_jacobians(model, data, self.sites, jac)
        wrench = self.mass_matrix[:6, :6] @ accel
        df = _spread_wrench(jac, wrench, lift.load_n[i])
        if self.takeoff_qp is None:
            return np.asarray(lift.tau_ff_nm[i] - jac[:, 6:].T @ df)
        f = self.takeoff_qp.solve(
            jac[:, :6],
            jac[:, 6:],
            jac[:, :6].T @ self.lift_force[i] + wrench,
            self.lift_force[i] + df,
            lift.tau_id_nm[i],
            np.ones(4, dtype=bool),
        )
        return np.asarray(lift.tau_id_nm[i] - jac[:, 6:].T @ f)

    def _landing_torque(
        self, data: mujoco.MjData, t: float, touchdown: float, qj: FloatArray, vj: FloatArray
    ) -> FloatArray:
        cfg, model, jac, land = self.cfg, self.model, self.jac, self.land
        j = min(round((t - touchdown) / self.dt), self.n_land - 1)
        _foot_jacobians(model, data, self.sites, jac)
        if j < self.n_land - 1 or cfg.rest_balance:
            contact = _foot_contacts(data, self.feet, self.terrain, self.land_z_m)
            mujoco.mj_differentiatePos(model, self.err, 1.0, data.qpos, self.land_qpos[j])
            mujoco.mj_fullM(model, data, self.mass_matrix)
            accel = self.kp_land * self.err[:6] + self.kd_land * (
                self.land_qvel[j, :6] - data.qvel[:6]
            )
            return _landing_torques(
                jac,
                self.mass_matrix[:6, :6] @ accel,
                self.land_force[j],
                land.load_n[j],
                land.tau_id_nm[j],
                contact,
                cfg.flight_kp_nm_per_rad * (self.land_qpos[j, 7:] - qj)
                + cfg.flight_kd_nms_per_rad * (self.land_qvel[j, 6:] - vj),
                self.qp,
            )
        # The plan is over: hold its rest posture (joint PD on its last joints, with the
        # rest's feed-forward), the hand-over to the stand controller.
        return np.asarray(
            land.tau_id_nm[j]
            - jac[:, 6:].T @ self.land_force[j]
            + cfg.landing_kp_nm_per_rad * (self.rest_q - qj)
            - cfg.landing_kd_nms_per_rad * vj
        )


def _sway_on_planted_feet(model: mujoco.MjModel, data: mujoco.MjData, vel_mps: FloatArray) -> None:
    """Give the body the initial velocity ``vel_mps`` with the feet planted: the joints move
    so that the feet stay put."""
    sites = [model.site(name).id for name in FOOT_SITE_NAMES]
    jac = np.zeros((12, model.nv))
    kick = np.zeros(model.nv)
    kick[:3] = vel_mps
    _foot_jacobians(model, data, sites, jac)
    kick[6:] = np.linalg.lstsq(jac[:, 6:], -jac[:, :6] @ kick[:6], rcond=None)[0]
    data.qvel[:] += kick
    mujoco.mj_forward(model, data)


def simulate_jump(
    robot: Robot,
    traj: JumpTrajectory,
    *,
    perturbation: Perturbation | None = None,
    contact: ContactConfig | None = None,
    config: JumpSimConfig | None = None,
    trace_every: int = 10,
) -> SimResult:
    """Run ``traj`` (canonical jump frame) on the simulated robot and judge the outcome."""
    started = time.perf_counter()
    cfg = config if config is not None else JumpSimConfig()
    if traj.n_knots == 0:
        raise InvalidInputError("trajectory", traj.status, "a solved trajectory with knots")
    if not (isinstance(trace_every, int) and trace_every >= 1):
        raise InvalidInputError("trace_every", trace_every, "a positive integer")
    draw = PerturbationDraw.none()
    if perturbation is not None:
        draw = draw_perturbation(perturbation)
    nominal = contact if contact is not None else ContactConfig()
    friction = float(np.clip(nominal.friction * draw.friction_scale, 0.1, 1.5))
    ground = ContactConfig(friction, nominal.timeconst_s, nominal.dampratio)
    h = traj.params.h_obs_m
    model = build_scene(
        robot, jump_scene_boxes(h), ground_height_m=jump_scene_ground_m(h), contact=ground
    )
    data = mujoco.MjData(model)

    # The robot stands where it really is and runs the plan from where it believes it is: its
    # references are moved with it.
    pivot = traj.qpos[0, :2]
    start_qpos, start_qvel = _perturbed(traj.qpos[:1], traj.qvel[:1], pivot, draw)
    data.qpos[:] = start_qpos[0]
    data.qvel[:] = start_qvel[0]
    mujoco.mj_forward(model, data)
    if any(draw.vel_mps[0]):
        _sway_on_planted_feet(model, data, np.asarray(draw.vel_mps[0], dtype=float))

    trace_t, trace_q, trace_com = [], [], []

    def record(step: int, data: mujoco.MjData) -> None:
        if step % trace_every == 0:
            trace_t.append(data.time)
            trace_q.append(data.qpos.copy())
            trace_com.append(data.subtree_com[robot.trunk_id].copy())

    run = control_jump(
        robot,
        model,
        data,
        traj,
        lambda qpos, qvel: _perturbed(qpos, qvel, pivot, draw),
        land_z_m=h,
        config=cfg,
        motor_scale=np.asarray(draw.motor_scale),
        on_step=record,
    )
    touchdown, trunk_hit = run.touchdown_time_s, run.trunk_hit is not None
    trunk_hit_at = ""
    if run.trunk_hit is not None:
        x, _, z = run.trunk_hit.pos_m
        after = run.trunk_hit.after_touchdown_s
        when = "before touchdown" if after is None else f"{after:.2f} s after touchdown"
        trunk_hit_at = f" ({when}, at x {x:+.2f} m, z {z:.2f} m)"
    peak, liftoff_vel = run.peak_torque_nm, run.liftoff_com_vel_mps
    t_knots = traj.t_s
    t_liftoff = float(t_knots[traj.liftoff_index])
    mujoco.mj_forward(model, data)
    com = data.subtree_com[robot.trunk_id].copy()
    rpy = rpy_from_matrix(data.xmat[robot.trunk_id].reshape(3, 3))
    nominal_height = standing_height_m(robot, traj, cfg)
    rest_xy, rest_yaw = _placed_rest(traj, pivot, draw)
    rest_position_error = float(np.linalg.norm(com[:2] - rest_xy))
    rest_yaw_error = abs(wrap_angle_rad(float(rpy[2]) - rest_yaw))
    p = traj.params
    yaw_err = math.atan2(math.sin(rpy[2] - p.psi_f_rad), math.cos(rpy[2] - p.psi_f_rad))
    error = {"d_f_m": float(com[0] - p.d_f_m), "y_m": float(com[1]), "psi_f_rad": yaw_err}
    reason: str | None = None
    if trunk_hit:
        reason = "trunk touched the terrain" + trunk_hit_at
    elif max(abs(rpy[0]), abs(rpy[1])) > cfg.tilt_max_rad:
        reason = f"not upright (roll {rpy[0]:+.2f}, pitch {rpy[1]:+.2f} rad)"
    elif com[0] < cfg.edge_margin_m:
        reason = f"CoM not over the landing surface (x {com[0]:+.3f} m)"
    elif abs(com[2] - h - nominal_height) > cfg.landing_height_tol_m:
        reason = f"CoM at {com[2] - h:.3f} m above the surface, expected {nominal_height:.3f} m"
    else:
        reason = rest_off_plan(rest_position_error, rest_yaw_error, cfg)
    times, values = _leapfrog_breakpoints(t_knots, traj.com_vel_mps)
    planned_liftoff = _interp_columns(np.array([t_liftoff]), times, values, hold=True)[0]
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
        planned_liftoff_com_vel_mps=planned_liftoff,
        rest_position_error_m=rest_position_error,
        rest_yaw_error_rad=rest_yaw_error,
        perturbation=draw,
        wall_time_s=time.perf_counter() - started,
        t_s=np.array(trace_t),
        qpos=np.array(trace_q),
        com_m=np.array(trace_com),
    )


def _foot_jacobians(
    model: mujoco.MjModel, data: mujoco.MjData, sites: list[int], out: FloatArray
) -> None:
    """The four feet's translational Jacobians stacked into ``out`` (12, nv)."""
    for j, site in enumerate(sites):
        mujoco.mj_jacSite(model, data, out[3 * j : 3 * j + 3], None, site)
