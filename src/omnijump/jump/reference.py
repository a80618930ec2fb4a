"""Heuristic references and the initial guess of the jump optimisation.

As in the paper: a ballistic CoM trajectory and a yaw interpolated linearly from the initial
to the final orientation. The take-off CoM reference is a cubic from rest to the lift-off
state; joints go from the initial posture to the landing posture over the flight. With a
landing phase the flight touches down short of the rest point by the distance a cubic from
the touchdown velocity to rest covers (half the landing time at the touchdown speed), and a
cubic brings the CoM to rest over (d_f, 0).

Physics only: the guess comes back as named quantities (``DecisionValues``); where they sit
in the decision vector is ``DecisionLayout``'s business.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omnijump.geometry import FloatArray
from omnijump.jump.config import JumpConfig
from omnijump.jump.layout import DecisionValues, force_intervals
from omnijump.jump.params import JumpParams
from omnijump.jump.terrain import SigmoidTerrain
from omnijump.robot import SymbolicKinematics

G = 9.81
LIFTOFF_RISE_M = 0.10  # CoM rise from the stance to lift-off (legs extending)
EDGE_CLEARANCE_M = 0.27  # CoM height above the step at the apex, enough to tuck the legs over


@dataclass(frozen=True)
class JumpReference:
    com_m: FloatArray  # (N, 3)
    yaw_rad: FloatArray  # (N,)
    joints_rad: FloatArray  # (N, 12)
    com_vel_mps: FloatArray  # (N, 3), the CoM path's velocity (for the initial guess)
    flight_time_s: float


def _hermite(
    p0: FloatArray, v0: FloatArray, p1: FloatArray, v1: FloatArray, T: float, s: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Cubic Hermite position and velocity at fractions ``s`` of duration ``T``."""
    s = s[:, None]
    h00, h10, h01, h11 = (
        2 * s**3 - 3 * s**2 + 1,
        s**3 - 2 * s**2 + s,
        -2 * s**3 + 3 * s**2,
        s**3 - s**2,
    )
    pos = h00 * p0 + h10 * T * v0 + h01 * p1 + h11 * T * v1
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    vel = (d00 * p0 + d10 * T * v0 + d01 * p1 + d11 * T * v1) / T
    return pos, vel


def build_reference(
    cfg: JumpConfig,
    kin: SymbolicKinematics,
    landing_com_height_m: float,
    params: JumpParams,
    q0: FloatArray,
    terrain: SigmoidTerrain,
) -> JumpReference:
    """CoM path, yaw and joint references from the stance ``q0`` to the landing set."""
    n_to = cfg.n_takeoff
    com0 = np.array(kin.com_pos(q0)).ravel()
    landing_joints = np.tile(cfg.landing_joints_rad, 4)
    z_land = terrain.a_m + landing_com_height_m

    # Ballistic flight from lift-off to touchdown over an apex that clears the step.
    lift = np.array([com0[0] + 0.03, 0.0, com0[2] + LIFTOFF_RISE_M])
    rest = np.array([params.d_f_m, 0.0, z_land])
    touch = rest.copy()
    # A jump down descends below the take-off platform before it touches down, so its
    # trailing feet must be past the edge by then: the CoM touches down no nearer to the
    # edge than the stance's trailing foot is behind the CoM (turned to the landing yaw),
    # plus the landing set's margin. (Short of that, the guess's trailing legs ran through
    # the platform and IPOPT spent 40-200 iterations getting them out.) A jump up needs no
    # such bound: its trailing feet are over the lower ground, and the guess brakes over
    # the whole distance the landing allows.
    touch_min_x = -np.inf
    if terrain.a_m < 0:
        offsets = np.array(kin.foot_pos(q0)) - com0[:, None]
        turn = params.psi_f_rad - float(q0[5])
        along = math.cos(turn) * offsets[0] - math.sin(turn) * offsets[1]
        touch_min_x = terrain.b_m + float(np.max(-along)) + cfg.edge_margin_m + 0.01
    for _ in range(3 if cfg.n_landing else 1):  # the braking distance depends on the speed
        # The edge's corner is the higher of the two surfaces (z = 0 for a jump down).
        apex = max(lift[2] + 0.03, touch[2] + 0.03, max(terrain.a_m, 0.0) + EDGE_CLEARANCE_M)
        vz = math.sqrt(2 * G * (apex - lift[2]))
        t_fl = vz / G + math.sqrt(2 * (apex - touch[2]) / G)
        t_fl = float(np.clip(t_fl, cfg.flight_time_min_s + 1e-3, cfg.flight_time_max_s - 1e-3))
        v_lift = (touch - lift - 0.5 * np.array([0, 0, -G]) * t_fl**2) / t_fl
        if cfg.n_landing:
            brake = min(0.5 * cfg.landing_time_s * v_lift[0], 0.8 * cfg.landing_travel_max_m)
            touch = rest - np.array([max(brake, 0.0), 0.0, 0.0])
            touch[0] = min(max(touch[0], touch_min_x), rest[0])

    s_to = np.linspace(0.0, 1.0, n_to)
    com_to, vel_to = _hermite(com0, np.zeros(3), lift, v_lift, cfg.takeoff_time_s, s_to)
    t_flight = np.linspace(0.0, t_fl, cfg.n_flight + 1)[1:]
    com_fl = lift + v_lift * t_flight[:, None] + 0.5 * np.array([0, 0, -G]) * t_flight[:, None] ** 2
    vel_fl = v_lift + np.array([0, 0, -G]) * t_flight[:, None]
    com = np.vstack([com_to, com_fl])
    com_vel = np.vstack([vel_to, vel_fl])
    if cfg.n_landing:
        s_land = np.linspace(0.0, 1.0, cfg.n_landing + 1)[1:]
        com_la, vel_la = _hermite(
            com[-1], com_vel[-1], rest, np.zeros(3), cfg.landing_time_s, s_land
        )
        com, com_vel = np.vstack([com, com_la]), np.vstack([com_vel, vel_la])

    yaw0 = q0[5]
    yaw = np.concatenate(
        [
            np.full(n_to, yaw0),
            np.linspace(yaw0, params.psi_f_rad, cfg.n_flight + 1)[1:],
            np.full(cfg.n_landing, params.psi_f_rad),
        ]
    )
    blend = np.concatenate(
        [np.zeros(n_to), np.linspace(0.0, 1.0, cfg.n_flight + 1)[1:], np.ones(cfg.n_landing)]
    )
    joints = (1 - blend)[:, None] * q0[6:] + blend[:, None] * landing_joints

    return JumpReference(
        com_m=com, yaw_rad=yaw, joints_rad=joints, com_vel_mps=com_vel, flight_time_s=t_fl
    )


def _plant_landing(kin: SymbolicKinematics, q: FloatArray, com: FloatArray, touchdown: int) -> None:
    """The landing knots of the guess (in place) with the feet where the rest posture puts
    them: each leg's joints by Newton steps on its 3 x 3 Jacobian, the base moved so that
    the CoM stays on its reference. (With the postures alone the guess's feet slid with the
    body, against the landing's first constraint, and the solver spent iterations on it.)"""
    feet = np.array(kin.foot_pos(q[-1]))  # (3, 4) world
    for k in range(touchdown, q.shape[0] - 1):
        qk = q[k].copy()
        for _ in range(2):
            for _ in range(4):
                err = feet - np.array(kin.foot_pos(qk))
                if np.abs(err).max() < 1e-5:
                    break
                jac = np.array(kin.leg_jacobian(qk))
                for leg in range(4):
                    rows = slice(3 * leg, 3 * leg + 3)
                    step = np.linalg.lstsq(jac[rows], err[:, leg], rcond=None)[0]
                    qk[6 + 3 * leg : 9 + 3 * leg] += step
            qk[:3] += com[k] - np.array(kin.com_pos(qk)).ravel()
        q[k] = qk


def initial_guess(
    cfg: JumpConfig,
    kin: SymbolicKinematics,
    ref: JumpReference,
    q0: FloatArray,
    v0: FloatArray,
) -> DecisionValues:
    """The optimiser's heuristic start: postures on the references, forces from the CoM path."""
    N = cfg.n_knots
    com, com_vel, yaw, joints = ref.com_m, ref.com_vel_mps, ref.yaw_rad, ref.joints_rad
    t_fl = ref.flight_time_s
    dt = cfg.interval_lengths_s(t_fl)
    q = np.zeros((N, q0.size))
    q[0] = q0
    for k in range(1, N):
        qk = np.concatenate([q0[:3], [0.0, 0.0, yaw[k]], joints[k]])
        # Place the base so that the CoM of this posture sits on the reference.
        offset = np.array(kin.com_pos(qk)).ravel() - qk[:3]
        qk[:3] = com[k] - offset
        q[k] = qk
    if cfg.n_landing:
        _plant_landing(kin, q, com, cfg.touchdown_index)
    v = np.zeros_like(q)
    v[1:] = np.diff(q, axis=0) / dt[:, None]  # backward differences, as the integration
    v[0] = v0
    weight_share = np.tile([0.0, 0.0, 0.25], 4)
    intervals = force_intervals(cfg.n_takeoff, cfg.n_flight, cfg.n_landing)
    grf_bw = np.zeros((len(intervals), 12))
    for i, k in enumerate(intervals):
        acc = (com_vel[k + 1] - com_vel[k]) / (0.5 * dt[k] if k == 0 else dt[k])  # half kick
        total_bw = (acc + np.array([0.0, 0.0, 9.81])) / 9.81
        total_bw[2] = max(total_bw[2], 0.0)  # the ground only pushes
        grf_bw[i] = np.tile(total_bw / 4.0, 4) if np.all(np.isfinite(total_bw)) else weight_share
    return DecisionValues(
        q=q,
        v=v,
        com_pos_m=com,
        com_vel_mps=com_vel,
        ang_mom=np.array([np.array(kin.centroidal_momentum(q[k], v[k])).ravel() for k in range(N)]),
        foot_pos_m=np.array([np.array(kin.foot_pos(q[k])).T for k in range(N)]),
        grf_bw=grf_bw.reshape(-1, 4, 3),
        flight_time_s=t_fl,
    )
