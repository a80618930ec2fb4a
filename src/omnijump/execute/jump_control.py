"""A planned jump run on the robot of a running world simulation, and its landing judged.

The jump runs through the jump simulator's controller (``omnijump.sim.jump_sim.control_jump``:
take-off feed-forward with base feedback through the contact forces, flight joint PD on the
planned legs, landing joint PD to the landing posture), the very code the dataset's jumps ran
through, here with the canonical jump frame placed in the world: rotated by the edge normal's
yaw and moved to the crossing point and the take-off surface's height. The references are
computed in the canonical frame (gravity is the same in both) and moved rigidly, so the
feed-forward torques need no change.

The landing is judged on the scene's true geometry: the criteria of the jump simulator (trunk
never on the terrain, upright, CoM past the edge at the landing height, at rest within
``rest_position_tol_m`` and ``rest_yaw_tol_rad`` of the plan's rest pose) and, since the
robot walks on afterwards, every foot on the landing surface.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import mujoco
import numpy as np

from omnijump.geometry import FloatArray, JumpFrame, rpy_from_matrix, wrap_angle_rad
from omnijump.jump.trajectory import JumpTrajectory
from omnijump.robot import Robot
from omnijump.robot.model import FOOT_SITE_NAMES
from omnijump.sim.frames import states_to_world
from omnijump.sim.jump_sim import JumpSimConfig, control_jump, rest_off_plan, standing_height_m
from omnijump.walk.tracker import Trace

HeightAt = Callable[[float, float], float]

FOOT_ON_SURFACE_TOL_M = 0.03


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
    # Where it came to rest against the plan's rest pose (the trajectory's last knot).
    rest_position_error_m: float = float("nan")
    rest_yaw_error_rad: float = float("nan")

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
    nq = robot.model.nq

    def record(step: int, data: mujoco.MjData) -> None:
        if trace is not None and step % trace.every == 0:
            trace.record(data, robot.trunk_id, nq)

    run = control_jump(
        robot,
        model,
        data,
        traj,
        partial(states_to_world, frame),
        land_z_m=frame.takeoff_height_m + traj.params.h_obs_m,
        config=cfg,
        motor_scale=np.ones(12) if motor_scale is None else np.asarray(motor_scale, dtype=float),
        on_step=record,
    )
    trunk_hit_at = None
    if run.trunk_hit is not None:
        x, y, z = run.trunk_hit.pos_m
        when = "before touchdown" if run.trunk_hit.after_touchdown_s is None else "after touchdown"
        trunk_hit_at = f"{when}, at ({x:+.2f}, {y:+.2f}, {z:.2f}) m"
    mujoco.mj_forward(model, data)
    return _judge(
        robot,
        data,
        traj,
        frame,
        surface_height_world_m,
        cfg,
        run.touchdown_time_s,
        trunk_hit_at,
        float(run.peak_torque_nm.max()),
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
    land_z = frame.takeoff_height_m + h
    com = data.subtree_com[robot.trunk_id].copy()
    rpy = rpy_from_matrix(data.xmat[robot.trunk_id].reshape(3, 3))
    along = float(frame.from_world_xy(com[:2])[0, 0])
    psi_f = wrap_angle_rad(float(rpy[2]) - frame.yaw_rad)
    rest_xy = frame.to_world_xy(np.asarray(traj.com_pos_m[-1:, :2], dtype=float))[0]
    rest_error = float(np.linalg.norm(com[:2] - rest_xy))
    yaw_error = abs(wrap_angle_rad(psi_f - float(traj.q[-1, 5])))
    nominal_height = standing_height_m(robot, traj, cfg)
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
        reason = rest_off_plan(rest_error, yaw_error, cfg)
    if reason is None:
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
        rest_position_error_m=rest_error,
        rest_yaw_error_rad=yaw_error,
    )
