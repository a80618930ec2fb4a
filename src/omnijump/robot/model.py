"""The Mini Cheetah robot model: the packaged MJCF, loaded and checked, with its numbers.

Everything here is read from MuJoCo's compiled model, never retyped, so that the simulator
and the optimiser always agree with the one MJCF file.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from omnijump.errors import InvalidInputError, RobotModelError
from omnijump.geometry import FloatArray
from omnijump.robot.actuator import MotorModel

LEG_NAMES: tuple[str, ...] = ("FR", "FL", "HR", "HL")
"""Leg order of the model, the joint vector and every per-leg array."""

LEG_SIDE_SIGN: tuple[int, ...] = (-1, 1, -1, 1)
"""+1 for left legs, -1 for right legs (body y of the leg)."""

JOINT_KINDS: tuple[str, ...] = ("abad", "hip", "knee")
"""Joints of one leg, in order."""

JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{kind}" for leg in LEG_NAMES for kind in JOINT_KINDS)
FOOT_SITE_NAMES: tuple[str, ...] = tuple(f"{leg}_foot" for leg in LEG_NAMES)
TRUNK_BODY_NAME = "trunk"
TRUNK_GEOM_NAME = "trunk_box"

NQ_BASE = 7  # free joint: position (3) + quaternion w x y z (4)
NV_BASE = 6  # free joint: linear velocity (world) + angular velocity (trunk frame)
N_JOINTS = len(JOINT_NAMES)


def default_mjcf_path() -> Path:
    """Absolute path of the Mini Cheetah MJCF shipped with the package."""
    path = resources.files("omnijump.robot") / "assets" / "mini_cheetah.xml"
    return Path(str(path)).resolve()


@dataclass(frozen=True)
class RobotSummary:
    """Published-style figures of the model, as the CLI reports them."""

    mjcf_path: str
    total_mass_kg: float
    trunk_mass_kg: float
    thigh_length_m: float
    shank_length_m: float
    abad_offset_m: float
    knee_offset_y_m: float
    hip_pos_trunk_m: list[list[float]]
    joint_names: list[str]
    joint_range_rad: list[list[float]]
    torque_limit_nm: list[float]
    no_load_speed_rad_s: list[float]
    gear_ratio: list[float]
    armature_kgm2: list[float]
    foot_radius_m: float
    stand_height_m: float
    stand_foot_below_hip_m: float
    keyframes: list[str]

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def format_summary(s: RobotSummary) -> str:
    """The summary as the CLI and the demo report print it."""

    def triple(values: list[float], fmt: str) -> str:
        return " / ".join(format(v, fmt) for v in values)

    ranges = ", ".join(
        f"{kind} [{lo:+.2f}, {hi:+.2f}]"
        for kind, (lo, hi) in zip(("abad", "hip", "knee"), s.joint_range_rad, strict=True)
    )
    hips = ", ".join(f"({x:+.3f}, {y:+.3f}, {z:+.3f})" for x, y, z in s.hip_pos_trunk_m)
    lines = [
        "Mini Cheetah",
        f"  model file          {s.mjcf_path}",
        f"  total mass          {s.total_mass_kg:.3f} kg (trunk {s.trunk_mass_kg:.3f} kg)",
        f"  abad offset         {s.abad_offset_m:.3f} m",
        f"  thigh / shank       {s.thigh_length_m:.3f} m / {s.shank_length_m:.3f} m "
        f"(foot {s.knee_offset_y_m:.3f} m outward, radius {s.foot_radius_m:.3f} m)",
        f"  abad joints (trunk) {hips}  [FR, FL, HR, HL]",
        f"  joint limits        {ranges} rad",
        f"  torque limits       {triple(s.torque_limit_nm, '.1f')} N m (abad / hip / knee)",
        f"  gear ratios         {triple(s.gear_ratio, '.2f')}",
        f"  no-load speed       {triple(s.no_load_speed_rad_s, '.1f')} rad/s",
        f"  rotor armature      {triple(s.armature_kgm2, '.6f')} kg m^2",
        f"  stand               trunk at {s.stand_height_m:.4f} m, "
        f"feet {s.stand_foot_below_hip_m:.3f} m below the hips",
        f"  poses               {', '.join(s.keyframes)}",
    ]
    return "\n".join(lines)


class Robot:
    """The Mini Cheetah as MuJoCo compiles it from one MJCF file.

    Use :func:`load_robot` to build one. The raw ``mujoco.MjModel`` is available as
    :attr:`model`; treat it as read-only (build a scene from the MJCF to simulate).
    """

    def __init__(self, model: mujoco.MjModel, mjcf_path: Path) -> None:
        self.model = model
        self.mjcf_path = mjcf_path
        self._check_structure()

    # ------------------------------------------------------------------ structure
    def _check_structure(self) -> None:
        m = self.model
        trunk = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, TRUNK_BODY_NAME)
        if trunk < 0:
            raise RobotModelError(f"{self.mjcf_path}: no body named {TRUNK_BODY_NAME!r}")
        if (
            m.body_jntnum[trunk] != 1
            or m.jnt_type[m.body_jntadr[trunk]] != mujoco.mjtJoint.mjJNT_FREE
        ):
            raise RobotModelError(
                f"{self.mjcf_path}: body 'trunk' must have exactly one free joint"
            )
        if m.jnt_qposadr[m.body_jntadr[trunk]] != 0:
            raise RobotModelError(
                f"{self.mjcf_path}: the trunk's free joint must come first in qpos"
            )
        if m.nq != NQ_BASE + N_JOINTS or m.nv != NV_BASE + N_JOINTS:
            raise RobotModelError(
                f"{self.mjcf_path}: expected nq={NQ_BASE + N_JOINTS}, nv={NV_BASE + N_JOINTS}, "
                f"got nq={m.nq}, nv={m.nv}"
            )
        for i, name in enumerate(JOINT_NAMES):
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise RobotModelError(f"{self.mjcf_path}: no joint named {name!r}")
            if m.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE:
                raise RobotModelError(f"{self.mjcf_path}: joint {name!r} must be a hinge")
            if m.jnt_qposadr[jid] != NQ_BASE + i or m.jnt_dofadr[jid] != NV_BASE + i:
                raise RobotModelError(
                    f"{self.mjcf_path}: joint {name!r} must be number {i} of the legs' joints "
                    f"(order {', '.join(JOINT_NAMES)})"
                )
            aid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            if aid != i or m.actuator_trnid[aid, 0] != jid:
                raise RobotModelError(
                    f"{self.mjcf_path}: actuator {i} must be named {name!r} "
                    f"and drive joint {name!r}"
                )
        for name in FOOT_SITE_NAMES:
            if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name) < 0:
                raise RobotModelError(f"{self.mjcf_path}: no site named {name!r}")
            if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name) < 0:
                raise RobotModelError(f"{self.mjcf_path}: no foot geom named {name!r}")
        if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, TRUNK_GEOM_NAME) < 0:
            raise RobotModelError(f"{self.mjcf_path}: no geom named {TRUNK_GEOM_NAME!r}")
        if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "stand") < 0:
            raise RobotModelError(f"{self.mjcf_path}: no keyframe named 'stand'")

    def body_id(self, name: str) -> int:
        bid = int(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name))
        if bid < 0:
            raise InvalidInputError("body", name, "a body name of the robot model")
        return bid

    def site_id(self, name: str) -> int:
        sid = int(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name))
        if sid < 0:
            raise InvalidInputError("site", name, "a site name of the robot model")
        return sid

    # ------------------------------------------------------------------ numbers
    @property
    def total_mass_kg(self) -> float:
        return float(mujoco.mj_getTotalmass(self.model))

    @property
    def trunk_id(self) -> int:
        return self.body_id(TRUNK_BODY_NAME)

    @property
    def foot_site_ids(self) -> tuple[int, ...]:
        return tuple(self.site_id(n) for n in FOOT_SITE_NAMES)

    def _leg_body(self, leg: str, part: str) -> int:
        return self.body_id(f"{leg}_{part}")

    @property
    def hip_pos_trunk_m(self) -> FloatArray:
        """Abad joint positions in the trunk frame, one row per leg (FR, FL, HR, HL)."""
        return np.array([self.model.body_pos[self._leg_body(leg, "abad")] for leg in LEG_NAMES])

    @property
    def abad_offset_m(self) -> float:
        """Lateral distance from the abad axis to the hip joint (the abad link length)."""
        return float(abs(self.model.body_pos[self._leg_body("FL", "thigh"), 1]))

    @property
    def thigh_length_m(self) -> float:
        """Hip to knee distance (Cheetah-Software's hip link length)."""
        return float(np.linalg.norm(self.model.body_pos[self._leg_body("FL", "shank")]))

    @property
    def shank_length_m(self) -> float:
        """Knee to foot-centre distance along the shank (Cheetah-Software's knee link length)."""
        return float(-self.model.site_pos[self.site_id("FL_foot"), 2])

    @property
    def knee_offset_y_m(self) -> float:
        """Outward lateral offset of the foot from the shank's plane (kneeLinkY_offset)."""
        return float(abs(self.model.site_pos[self.site_id("FL_foot"), 1]))

    @property
    def foot_radius_m(self) -> float:
        gid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "FL_foot")
        return float(self.model.geom_size[gid, 0])

    @property
    def shank_radius_m(self) -> float:
        """The shank's collision capsule's radius (FL's; the legs are alike)."""
        gid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "FL_shank")
        return float(self.model.geom_size[gid, 0])

    @property
    def joint_range_rad(self) -> FloatArray:
        """(12, 2) lower and upper joint limits, joint order of :data:`JOINT_NAMES`."""
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        return np.array(self.model.jnt_range[ids], dtype=float)

    @property
    def torque_limit_nm(self) -> FloatArray:
        """(12,) joint torque limits (the robot's software clamp), from actuator ctrlrange."""
        return np.array(self.model.actuator_ctrlrange[:, 1], dtype=float)

    @property
    def armature_kgm2(self) -> FloatArray:
        return np.array(self.model.dof_armature[NV_BASE:], dtype=float)

    @cached_property
    def motor(self) -> MotorModel:
        return MotorModel.from_mujoco(self.model)

    @property
    def keyframe_names(self) -> list[str]:
        return [self.model.key(i).name for i in range(self.model.nkey)]

    def keyframe_qpos(self, name: str) -> FloatArray:
        """qpos (19,) of a keyframe of the MJCF, e.g. ``"stand"``."""
        kid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, name)
        if kid < 0:
            raise InvalidInputError("pose", name, f"one of {', '.join(self.keyframe_names)}")
        return np.array(self.model.key_qpos[kid], dtype=float)

    @property
    def stand_qpos(self) -> FloatArray:
        """The stand pose (0, -0.8, 1.6 per leg) with the feet resting on z = 0."""
        return self.keyframe_qpos("stand")

    def site_positions_world(
        self, qpos: FloatArray, names: tuple[str, ...] = FOOT_SITE_NAMES
    ) -> FloatArray:
        """World positions of sites at ``qpos`` by MuJoCo's own kinematics, one row each."""
        qpos = np.asarray(qpos, dtype=float)
        if qpos.shape != (self.model.nq,):
            raise InvalidInputError("qpos", qpos.shape, f"shape ({self.model.nq},)")
        data = mujoco.MjData(self.model)
        data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, data)
        return np.array([data.site_xpos[self.site_id(n)] for n in names])

    def rest_com_height_m(self, joints_rad: FloatArray) -> float:
        """CoM height above the ground of a joint posture (12,) standing level on its feet."""
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.stand_qpos
        data.qpos[NQ_BASE:] = joints_rad
        mujoco.mj_fwdPosition(self.model, data)  # positions and subtree CoMs
        feet_z = float(min(data.site_xpos[sid][2] for sid in self.foot_site_ids))
        return float(data.subtree_com[self.trunk_id][2]) - (feet_z - self.foot_radius_m)

    def summary(self) -> RobotSummary:
        stand = self.stand_qpos
        feet = self.site_positions_world(stand)
        data = mujoco.MjData(self.model)
        data.qpos[:] = stand
        mujoco.mj_kinematics(self.model, data)
        hips_z = [data.xpos[self._leg_body(leg, "thigh"), 2] for leg in LEG_NAMES]
        return RobotSummary(
            mjcf_path=str(self.mjcf_path),
            total_mass_kg=self.total_mass_kg,
            trunk_mass_kg=float(self.model.body_mass[self.trunk_id]),
            thigh_length_m=self.thigh_length_m,
            shank_length_m=self.shank_length_m,
            abad_offset_m=self.abad_offset_m,
            knee_offset_y_m=self.knee_offset_y_m,
            hip_pos_trunk_m=self.hip_pos_trunk_m.tolist(),
            joint_names=list(JOINT_NAMES),
            joint_range_rad=self.joint_range_rad[:3].tolist(),
            torque_limit_nm=self.torque_limit_nm[:3].tolist(),
            no_load_speed_rad_s=self.motor.no_load_speed_rad_s.tolist(),
            gear_ratio=self.motor.gear_ratio.tolist(),
            armature_kgm2=self.armature_kgm2[:3].tolist(),
            foot_radius_m=self.foot_radius_m,
            stand_height_m=float(stand[2]),
            stand_foot_below_hip_m=float(np.mean(np.array(hips_z) - feet[:, 2])),
            keyframes=self.keyframe_names,
        )


def load_robot(mjcf_path: str | Path | None = None) -> Robot:
    """Load and check the robot model; by default the Mini Cheetah shipped with omnijump."""
    path = default_mjcf_path() if mjcf_path is None else Path(mjcf_path).expanduser().resolve()
    if not path.is_file():
        raise RobotModelError(f"robot model file not found: {path}")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:  # MuJoCo reports XML and compile errors as ValueError
        raise RobotModelError(f"{path}: MuJoCo could not load the model: {exc}") from exc
    return Robot(model, path)


def mjcf_sha256(mjcf_path: str | Path | None = None) -> str:
    """SHA-256 of a robot MJCF file (default: the shipped Mini Cheetah): what datasets and
    model files record, so that nothing trained on one robot is used with another."""
    path = default_mjcf_path() if mjcf_path is None else Path(mjcf_path)
    return hashlib.sha256(path.read_bytes()).hexdigest()
