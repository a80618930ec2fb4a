"""Trotting and standing in MuJoCo: gait schedule, convex MPC for stance, swing legs.

Stance legs apply tau = -J^T f (f the MPC's ground-reaction force on the robot); swing legs
follow a foot trajectory (smooth-step across, a 7 cm parabola up) to a Raibert foothold: the
hip's position when the foot lands, ahead by half a stance of the velocity, plus 0.03 s times
the velocity error, by Cartesian PD, tau = J^T F. The MPC is re-solved every 30 ms of
simulated time (33 Hz); torques are set every physics step (1 kHz), through the motors'
torque-speed curve and the actuators' ranges. The state is read from the simulator (no
estimator). The trot's period is 0.30 s, half of it in stance; a stand holds the spot where
it began at the stand keyframe's CoM height (0.29 m; the jump stance, where the jump
optimisation starts, is 6 cm lower: the executor crouches into it, `walk.tracker.crouch`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from omnijump.geometry import FloatArray, quat_to_rpy
from omnijump.robot import LEG_SIDE_SIGN
from omnijump.robot.model import FOOT_SITE_NAMES, NV_BASE, Robot
from omnijump.walk.mpc import ConvexMpc, MpcConfig

# Single-rigid-body inertia of the Mini Cheetah about its CoM (body frame), the values the
# MIT controller uses for the whole robot with its legs.
BODY_INERTIA = np.diag([0.07, 0.26, 0.242])
TROT_OFFSETS = np.array([0.0, 0.5, 0.5, 0.0])  # FR, FL, HR, HL: diagonal pairs


@dataclass
class Command:
    vx_mps: float = 0.0  # body frame
    vy_mps: float = 0.0
    yaw_rate_rps: float = 0.0
    gait: str = "trot"  # "trot" or "stand"


@dataclass
class WalkController:
    robot: Robot
    model: mujoco.MjModel  # the scene (robot, floor, boxes) being simulated
    body_height_m: float | None = None  # above the ground; default: the stand keyframe's
    ground_height_m: float = 0.0  # the surface walked on (world z of its top)
    gait_period_s: float = 0.30
    stance_fraction: float = 0.5
    swing_height_m: float = 0.07
    kp_swing: float = 1500.0  # stiff enough to land within ~5 mm of the foothold
    kd_swing: float = 25.0
    mpc_config: MpcConfig = field(default_factory=MpcConfig)
    _mpc: ConvexMpc = field(init=False)
    _forces: FloatArray = field(init=False)
    _last_mpc_t: float = field(init=False, default=-1.0)
    _liftoff: FloatArray = field(init=False)
    _was_stance: np.ndarray = field(init=False)
    _phase_t0: float = field(init=False, default=0.0)
    _hold_xy: FloatArray | None = field(init=False, default=None)
    _active: str = field(init=False, default="stand")

    def __post_init__(self) -> None:
        if self.body_height_m is None:
            # Standing at the stand keyframe's height (not the jump stance's, which is lower).
            data = mujoco.MjData(self.robot.model)
            data.qpos[:] = self.robot.stand_qpos
            mujoco.mj_fwdPosition(self.robot.model, data)
            self.body_height_m = float(data.subtree_com[self.robot.trunk_id][2])
        self._mpc = ConvexMpc(self.robot.total_mass_kg, BODY_INERTIA, self.mpc_config)
        self._forces = np.zeros((4, 3))
        self._liftoff = np.zeros((4, 3))
        self._was_stance = np.ones(4, dtype=bool)
        m = self.model
        self._sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n) for n in FOOT_SITE_NAMES]
        self._hip_body = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_abad")
            for leg in ("FR", "FL", "HR", "HL")
        ]
        self._trunk = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        self._jacp = np.zeros((3, m.nv))
        self._lo = m.actuator_ctrlrange[:, 0].copy()
        self._hi = m.actuator_ctrlrange[:, 1].copy()
        self._foot_r = self.robot.foot_radius_m
        # Footholds under the shoulders, not the abad joints: each foot sits out by the
        # leg's lateral offsets (the stance the jump optimisation starts from). Aimed at the
        # abad joints, the feet ended a walk up to 4 cm inside that stance.
        lateral = self.robot.abad_offset_m + self.robot.knee_offset_y_m
        self._foot_offset_body = np.array([[0.0, side * lateral, 0.0] for side in LEG_SIDE_SIGN])

    # ------------------------------------------------------------------ gait
    def stance(self, t: float, cmd: Command) -> np.ndarray:
        if cmd.gait == "stand":
            return np.ones(4, dtype=bool)
        phase: FloatArray = ((t - self._phase_t0) / self.gait_period_s + TROT_OFFSETS) % 1.0
        return phase < self.stance_fraction

    def swing_progress(self, t: float) -> FloatArray:
        phase: FloatArray = ((t - self._phase_t0) / self.gait_period_s + TROT_OFFSETS) % 1.0
        return np.clip((phase - self.stance_fraction) / (1 - self.stance_fraction), 0.0, 1.0)

    def _transition(self, t: float, cmd: Command) -> Command:
        """The gait actually run: a stand asked for mid-swing waits, trotting in place, until
        the swinging pair touches down (a stance on feet still in the air would drop it)."""
        if cmd.gait == "trot":
            if self._active != "trot":
                self._phase_t0 = t  # start the cycle cleanly: one pair lifts now
            self._active = "trot"
            return cmd
        if self._active == "trot":
            swinging = ~self.stance(t, Command())
            if swinging.any() and float(self.swing_progress(t)[swinging].max()) < 0.95:
                return Command(gait="trot")
            self._active = "stand"
        return cmd

    # ------------------------------------------------------------------ control
    def torques(self, data: mujoco.MjData, cmd: Command) -> FloatArray:
        m = self.model
        t = float(data.time)
        cmd = self._transition(t, cmd)
        q = data.qpos
        rpy = quat_to_rpy(q[3:7])
        rot9 = np.empty(9)
        mujoco.mju_quat2Mat(rot9, q[3:7])
        rot = rot9.reshape(3, 3)
        com = data.subtree_com[self._trunk].copy()
        v = data.qvel[0:3].copy()
        w_world = rot @ data.qvel[3:6]
        yaw = rpy[2]
        c, s = math.cos(yaw), math.sin(yaw)
        v_des = np.array([c * cmd.vx_mps - s * cmd.vy_mps, s * cmd.vx_mps + c * cmd.vy_mps, 0.0])
        feet = np.array([data.site_xpos[i] for i in self._sites])
        stance = self.stance(t, cmd)
        # Standing holds the spot where the stand began; walking follows the velocity.
        if cmd.gait == "stand":
            if self._hold_xy is None:
                self._hold_xy = com[:2].copy()
        else:
            self._hold_xy = None
        dt = self.mpc_config.dt_s
        if self._last_mpc_t < 0 or t - self._last_mpc_t >= dt - 1e-9:
            self._last_mpc_t = t
            n = self.mpc_config.horizon
            x0 = np.concatenate([rpy, com, w_world, v, [9.81]])
            ref = np.zeros((n, 13))
            for k in range(n):
                tk = (k + 1) * dt
                ref[k, 0:3] = (0.0, 0.0, yaw + cmd.yaw_rate_rps * tk)
                ref[k, 3:5] = (
                    self._hold_xy if self._hold_xy is not None else com[:2] + v_des[:2] * tk
                )
                ref[k, 5] = self.ground_height_m + float(self.body_height_m or 0.0)
                ref[k, 8] = cmd.yaw_rate_rps
                ref[k, 9:12] = v_des
                ref[k, 12] = 9.81
            contact = np.array([self.stance(t + k * dt, cmd) for k in range(n)])
            self._forces = self._mpc.solve(x0, ref, feet - com, contact)
        tau = np.zeros(12)
        progress = self.swing_progress(t)
        t_stance = self.gait_period_s * self.stance_fraction
        t_swing = self.gait_period_s - t_stance
        for i in range(4):
            mujoco.mj_jacSite(m, data, self._jacp, None, self._sites[i])
            cols = slice(NV_BASE + 3 * i, NV_BASE + 3 * i + 3)
            j = self._jacp[:, cols]
            if stance[i]:
                tau[3 * i : 3 * i + 3] = -j.T @ self._forces[i]
            else:
                if self._was_stance[i]:
                    self._liftoff[i] = feet[i]
                hip = data.xpos[self._hip_body[i]].copy()
                left = (1.0 - progress[i]) * t_swing
                shoulder = hip + rot @ self._foot_offset_body[i]
                target = shoulder + v * left + v * (0.5 * t_stance) + 0.03 * (v - v_des)
                ground = self.ground_height_m + self._foot_r
                target[2] = ground
                sp = progress[i]
                blend = sp * sp * (3 - 2 * sp)
                p_des = self._liftoff[i] + blend * (target - self._liftoff[i])
                p_des[2] = ground + self.swing_height_m * 4 * sp * (1 - sp)
                # The reference's own velocity in the damping: against the body's velocity
                # alone the foot trailed its descent (1.9 m/s at the end) by kd/kp x v ~ 3 cm
                # and was still 5 cm up when its stance began, to be slammed down off target.
                blend_rate = 6.0 * sp * (1.0 - sp) / t_swing
                v_ref = blend_rate * (target - self._liftoff[i]) + blend * v
                v_ref[2] = self.swing_height_m * 4.0 * (1.0 - 2.0 * sp) / t_swing
                v_foot = j @ data.qvel[cols] + (self._jacp[:, :NV_BASE] @ data.qvel[:NV_BASE])
                force = self.kp_swing * (p_des - feet[i]) + self.kd_swing * (v_ref - v_foot)
                tau[3 * i : 3 * i + 3] = j.T @ force
            self._was_stance[i] = stance[i]
        # The motors' torque-speed curve and the actuators' ranges (what the robot can give).
        tau = self.robot.motor.saturate(tau, data.qvel[NV_BASE : NV_BASE + 12])
        return np.clip(tau, self._lo, self._hi)
