"""Symbolic kinematics and centroidal momentum of the robot, as CasADi functions.

The kinematic tree, link offsets, joint axes, masses and inertias are read from MuJoCo's
compiled model of the MJCF (never retyped), and the forward pass follows MuJoCo's own
``mj_kinematics`` so the two agree to rounding error. The functions are built once on SX
graphs and can be called with numbers, SX or MX inside an optimisation.

Two layouts of the floating base are offered:

- ``"quaternion"`` (MuJoCo's): ``q`` = [position (3), quaternion w x y z (4), joints (12)],
  ``v`` = [linear velocity, world frame (3), angular velocity, trunk frame (3), joint rates].
  The quaternion is normalised inside, as MuJoCo does.
- ``"euler"`` (for trajectory optimisation): ``q`` = [position (3), roll pitch yaw (3),
  joints (12)] with R = Rz(yaw) Ry(pitch) Rx(roll); ``v`` = [linear velocity, world frame (3),
  roll pitch yaw rates (3), joint rates]. This ``v`` is the time derivative of ``q``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Any

import casadi as ca
import mujoco
import numpy as np

from omnijump.errors import InvalidInputError, RobotModelError
from omnijump.geometry import FloatArray, rpy_from_matrix
from omnijump.robot.model import (
    FOOT_SITE_NAMES,
    LEG_NAMES,
    N_JOINTS,
    NQ_BASE,
    NV_BASE,
    TRUNK_GEOM_NAME,
    Robot,
)

Expr = Any
"""A CasADi expression: SX, MX or DM (CasADi ships no type information)."""


class BaseLayout(StrEnum):
    QUATERNION = "quaternion"
    EULER = "euler"


@dataclass(frozen=True)
class _Link:
    """One body of the tree, in the numbers MuJoCo compiled."""

    body_id: int
    parent: int  # index into the link list; -1 for the trunk (whose pose is the base)
    pos_parent: FloatArray  # body origin in the parent frame
    rot_parent: FloatArray  # 3x3 body orientation in the parent frame
    joint_index: int | None  # 0..11 into the joint vector, None when welded to its parent
    joint_axis: FloatArray  # unit axis in the body frame (hinges only)
    joint_anchor: FloatArray  # anchor in the body frame (hinges only)
    joint_ref: float  # qpos0 of the hinge (MuJoCo rotates by q - qpos0)
    mass_kg: float
    com_local: FloatArray
    inertia_local: FloatArray  # 3x3 about the link CoM, body frame


def _fuse(link: _Link, mass: float, com: FloatArray, inertia: FloatArray) -> _Link:
    """``link`` with a rigidly attached body (mass, CoM and inertia about it, link frame)."""
    total = link.mass_kg + mass
    com_total = (link.mass_kg * link.com_local + mass * com) / total

    def shifted(m: float, c: FloatArray, inertia_c: FloatArray) -> FloatArray:
        d = c - com_total
        return inertia_c + m * (float(d @ d) * np.eye(3) - np.outer(d, d))

    return replace(
        link,
        mass_kg=total,
        com_local=com_total,
        inertia_local=shifted(link.mass_kg, link.com_local, link.inertia_local)
        + shifted(mass, com, inertia),
    )


def _quat_to_rot_np(quat: FloatArray) -> FloatArray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=float))
    return mat.reshape(3, 3)


def _axis_rotation(axis: FloatArray, angle: Expr) -> Expr:
    """Rodrigues' formula for a fixed numeric axis."""
    K = ca.DM(np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]))
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def rotation_from_quaternion(quat_wxyz: Expr) -> Expr:
    """Rotation matrix of a quaternion (w, x, y, z), normalised first as MuJoCo does."""
    n = quat_wxyz / ca.norm_2(quat_wxyz)
    w, x, y, z = n[0], n[1], n[2], n[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def rotation_from_rpy(rpy: Expr) -> Expr:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for rpy = (roll, pitch, yaw)."""
    ex, ey, ez = np.eye(3)
    return _axis_rotation(ez, rpy[2]) @ _axis_rotation(ey, rpy[1]) @ _axis_rotation(ex, rpy[0])


def angular_velocity_from_rpy_rates(rpy: Expr, rpy_rates: Expr) -> Expr:
    """World-frame angular velocity of R = Rz Ry Rx given (roll, pitch, yaw) rates."""
    ex, ey, ez = np.eye(3)
    Rz = _axis_rotation(ez, rpy[2])
    Ry = _axis_rotation(ey, rpy[1])
    return ez * rpy_rates[2] + (Rz @ ey) * rpy_rates[1] + (Rz @ Ry @ ex) * rpy_rates[0]


class SymbolicKinematics:
    """CasADi functions of the whole robot, built from its MuJoCo model.

    Attributes (all ``casadi.Function``):

    - ``com_pos(q) -> (3,)`` whole-robot centre of mass, world frame.
    - ``com_vel(q, v) -> (3,)`` its velocity.
    - ``foot_pos(q) -> (3, 4)`` foot-centre positions (sites ``FR_foot`` .. ``HL_foot``).
    - ``foot_vel(q, v) -> (3, 4)``.
    - ``foot_jacobian(q) -> (12, nv)`` rows 3k..3k+2 map ``v`` to foot k's world velocity.
    - ``leg_jacobian(q) -> (12, 3)`` rows 3k..3k+2: d foot_k / d (its 3 joint angles), world
      frame; joint torques for a force f on foot k are ``J_k.T @ f``.
    - ``collision_points(q) -> (3, K)`` trunk-box corners, trunk bottom-edge points, knees;
      see :attr:`collision_point_names` (and ``collision_point_bodies`` /
      ``collision_point_local_m`` for where each sits on the robot).
    - ``centroidal_momentum(q, v) -> (3,)`` angular momentum of every link about the
      whole-robot CoM, world frame (MuJoCo's ``subtree_angmom`` of the trunk).
    - ``linear_momentum(q, v) -> (3,)``.
    """

    def __init__(self, robot: Robot, base: BaseLayout | str = BaseLayout.QUATERNION) -> None:
        try:
            self.base = BaseLayout(base)
        except ValueError:
            raise InvalidInputError("base", base, "'quaternion' or 'euler'") from None
        self.robot = robot
        self.total_mass_kg = robot.total_mass_kg
        self.nq = NQ_BASE + N_JOINTS if self.base is BaseLayout.QUATERNION else 6 + N_JOINTS
        self.nv = NV_BASE + N_JOINTS
        self._links, self._frame_of = self._read_tree(robot)
        self._build()

    # ------------------------------------------------------------------ model reading
    @staticmethod
    def _read_tree(
        robot: Robot,
    ) -> tuple[list[_Link], dict[int, tuple[int, FloatArray, FloatArray]]]:
        """The links of the robot, with jointless bodies (the rotors) fused into their parents.

        Fusing is exact for rigidly attached bodies and halves the size of the graphs. Returns
        the links and, for every body id, (link index, R, p): the body frame in its link's.
        """
        m = robot.model
        trunk = robot.trunk_id
        frame_of: dict[int, tuple[int, FloatArray, FloatArray]] = {}
        links: list[_Link] = []
        # MuJoCo numbers bodies so that a parent always precedes its children.
        for b in range(trunk, m.nbody):
            parent_body = int(m.body_parentid[b])
            if b != trunk and parent_body not in frame_of:
                continue  # not part of the robot's tree
            R_inertial = _quat_to_rot_np(m.body_iquat[b])
            mass = float(m.body_mass[b])
            com = np.array(m.body_ipos[b], dtype=float)
            inertia = R_inertial @ np.diag(m.body_inertia[b]) @ R_inertial.T
            if b == trunk:
                links.append(
                    _Link(
                        b,
                        -1,
                        np.zeros(3),
                        np.eye(3),
                        None,
                        np.zeros(3),
                        np.zeros(3),
                        0.0,
                        mass,
                        com,
                        inertia,
                    )
                )
                frame_of[b] = (0, np.eye(3), np.zeros(3))
                continue
            if m.body_jntnum[b] > 1:
                raise RobotModelError(f"body {m.body(b).name!r}: at most one joint supported")
            parent_link, R_pl, p_pl = frame_of[parent_body]
            R = R_pl @ _quat_to_rot_np(m.body_quat[b])
            p = p_pl + R_pl @ np.array(m.body_pos[b], dtype=float)
            if m.body_jntnum[b] == 0:
                links[parent_link] = _fuse(links[parent_link], mass, p + R @ com, R @ inertia @ R.T)
                frame_of[b] = (parent_link, R, p)
                continue
            j = int(m.body_jntadr[b])
            if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                raise RobotModelError(f"body {m.body(b).name!r}: only hinge joints supported")
            links.append(
                _Link(
                    body_id=b,
                    parent=parent_link,
                    pos_parent=p,
                    rot_parent=R,
                    joint_index=int(m.jnt_qposadr[j]) - NQ_BASE,
                    joint_axis=np.array(m.jnt_axis[j], dtype=float),
                    joint_anchor=np.array(m.jnt_pos[j], dtype=float),
                    joint_ref=float(m.qpos0[m.jnt_qposadr[j]]),
                    mass_kg=mass,
                    com_local=com,
                    inertia_local=inertia,
                )
            )
            frame_of[b] = (len(links) - 1, np.eye(3), np.zeros(3))
        return links, frame_of

    def _collision_points_local(self) -> tuple[list[tuple[int, FloatArray]], list[str]]:
        """(link index, point in link frame): trunk-box corners, bottom edges, knees, hips, thighs.

        The bottom-edge points (at -1/2, 0 and +1/2 of the half length) keep a terrain edge
        from passing between two corners of a pitched trunk.
        """
        m = self.robot.model
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, TRUNK_GEOM_NAME)
        half = np.array(m.geom_size[gid], dtype=float)
        centre = np.array(m.geom_pos[gid], dtype=float)
        R_geom = _quat_to_rot_np(m.geom_quat[gid])
        trunk_index = 0
        points: list[tuple[int, FloatArray]] = []
        names: list[str] = []

        def sign(s: float) -> str:
            return "+" if s > 0 else "-"

        for sx, sy, sz in itertools.product((1, -1), repeat=3):
            points.append((trunk_index, centre + R_geom @ (half * np.array([sx, sy, sz]))))
            names.append(f"trunk_corner_{sign(sx)}{sign(sy)}{sign(sz)}")
        for fx, sy in itertools.product((0.5, 0.0, -0.5), (1, -1)):
            points.append((trunk_index, centre + R_geom @ (half * np.array([fx, sy, -1.0]))))
            names.append(f"trunk_bottom_{fx:+.1f}{sign(sy)}")
        for leg in LEG_NAMES:
            i, _, p_bl = self._frame_of[self.robot.body_id(f"{leg}_shank")]
            points.append((i, p_bl))
            names.append(f"{leg}_knee")
        # The hips and the thighs' middles: a crouching robot near a step's face touches it
        # with a thigh first (seen in simulation when only the knees were checked).
        for leg in LEG_NAMES:
            i, R_bl, p_bl = self._frame_of[self.robot.body_id(f"{leg}_thigh")]
            knee_local = np.array(m.body_pos[self.robot.body_id(f"{leg}_shank")], dtype=float)
            points.append((i, p_bl))
            names.append(f"{leg}_hip")
            points.append((i, p_bl + R_bl @ (0.5 * knee_local)))
            names.append(f"{leg}_thigh_mid")
        self.collision_point_bodies = [self._links[i].body_id for i, _ in points]
        self.collision_point_local_m = [pt for _, pt in points]
        return points, names

    # ------------------------------------------------------------------ graph
    def _base_state(self, q: Expr, v: Expr) -> tuple[Expr, Expr, Expr]:
        p = q[0:3]
        if self.base is BaseLayout.QUATERNION:
            R = rotation_from_quaternion(q[3:7])
            omega_world = R @ v[3:6]
        else:
            R = rotation_from_rpy(q[3:6])
            omega_world = angular_velocity_from_rpy_rates(q[3:6], v[3:6])
        return p, R, omega_world

    def _build(self) -> None:
        q = ca.SX.sym("q", self.nq)
        v = ca.SX.sym("v", self.nv)
        qj = q[self.nq - N_JOINTS :]
        vj = v[NV_BASE:]
        p_base, R_base, omega_base = self._base_state(q, v)
        omega_trunk = R_base.T @ omega_base

        # The tree is walked in the trunk frame (trunk at the origin, at rest but turning at
        # omega_trunk) and only the results are moved to the world: p = p_base + R p_trunk,
        # v = v_base + R v_trunk, h = R h_trunk. Each expression then depends on the base
        # pose through one rotation only, which keeps the optimiser's Hessians small.
        pos: list[Expr] = []
        rot: list[Expr] = []
        lin: list[Expr] = []
        ang: list[Expr] = []
        for link in self._links:
            if link.parent < 0:
                p, R, vo, w = ca.SX.zeros(3), ca.SX.eye(3), ca.SX.zeros(3), omega_trunk
            else:
                pp, Rp, vp, wp = (
                    pos[link.parent],
                    rot[link.parent],
                    lin[link.parent],
                    ang[link.parent],
                )
                R = Rp @ ca.DM(link.rot_parent)
                p = pp + Rp @ ca.DM(link.pos_parent)
                vo, w = vp + ca.cross(wp, p - pp), wp
                if link.joint_index is not None:
                    anchor = p + R @ ca.DM(link.joint_anchor)
                    angle = qj[link.joint_index] - link.joint_ref
                    R = R @ _axis_rotation(link.joint_axis, angle)
                    p = anchor - R @ ca.DM(link.joint_anchor)
                    w = wp + (R @ ca.DM(link.joint_axis)) * vj[link.joint_index]
                    # The anchor moves with the parent; the child turns about it.
                    vo = vp + ca.cross(wp, anchor - pp) + ca.cross(w, p - anchor)
            pos.append(p)
            rot.append(R)
            lin.append(vo)
            ang.append(w)

        def to_world(point_trunk: Expr) -> Expr:
            return p_base + R_base @ point_trunk

        def vel_to_world(vel_trunk: Expr) -> Expr:
            return v[0:3] + R_base @ vel_trunk

        mass = ca.DM([link.mass_kg for link in self._links])
        com_links = [pos[i] + rot[i] @ ca.DM(lk.com_local) for i, lk in enumerate(self._links)]
        vel_links = [
            lin[i] + ca.cross(ang[i], com_links[i] - pos[i]) for i in range(len(self._links))
        ]
        total = float(ca.sum1(mass))
        com_t = (
            sum((mass[i] * com_links[i] for i in range(len(self._links))), ca.SX.zeros(3)) / total
        )
        com_vel_t = (
            sum((mass[i] * vel_links[i] for i in range(len(self._links))), ca.SX.zeros(3)) / total
        )
        # About the CoM: sum_i m_i (c_i - c) x v_i = sum_i m_i c_i x v_i - M c x v_c. The right
        # side keeps each link's term a function of its own leg only (sparser derivatives).
        angular_t = -total * ca.cross(com_t, com_vel_t)
        for i, link in enumerate(self._links):
            inertia = rot[i] @ ca.DM(link.inertia_local) @ rot[i].T
            angular_t += mass[i] * ca.cross(com_links[i], vel_links[i]) + inertia @ ang[i]
        com = to_world(com_t)
        com_vel = vel_to_world(com_vel_t)
        linear_momentum = total * com_vel
        angular = R_base @ angular_t

        m = self.robot.model
        feet_p: list[Expr] = []
        feet_v: list[Expr] = []
        for name in FOOT_SITE_NAMES:
            sid = self.robot.site_id(name)
            i, R_bl, p_bl = self._frame_of[int(m.site_bodyid[sid])]
            site_local = ca.DM(p_bl + R_bl @ np.array(m.site_pos[sid], dtype=float))
            fp = pos[i] + rot[i] @ site_local
            feet_p.append(to_world(fp))
            feet_v.append(vel_to_world(lin[i] + ca.cross(ang[i], fp - pos[i])))
        foot_pos = ca.horzcat(*feet_p)
        foot_vel = ca.horzcat(*feet_v)
        foot_vel_stacked = ca.vertcat(*feet_v)
        foot_jac = ca.jacobian(foot_vel_stacked, v)
        leg_jac = ca.vertcat(
            *[ca.jacobian(feet_p[k], qj[3 * k : 3 * k + 3]) for k in range(len(LEG_NAMES))]
        )

        points, self.collision_point_names = self._collision_points_local()
        coll = ca.horzcat(*[to_world(pos[i] + rot[i] @ ca.DM(pt)) for i, pt in points])

        self.com_pos = ca.Function("com_pos", [q], [com], ["q"], ["com_pos_world"])
        self.com_vel = ca.Function("com_vel", [q, v], [com_vel], ["q", "v"], ["com_vel_world"])
        self.foot_pos = ca.Function("foot_pos", [q], [foot_pos], ["q"], ["foot_pos_world"])
        self.foot_vel = ca.Function("foot_vel", [q, v], [foot_vel], ["q", "v"], ["foot_vel_world"])
        self.foot_jacobian = ca.Function("foot_jacobian", [q], [foot_jac], ["q"], ["J_foot"])
        self.leg_jacobian = ca.Function("leg_jacobian", [q], [leg_jac], ["q"], ["J_leg"])
        self.collision_points = ca.Function(
            "collision_points", [q], [coll], ["q"], ["collision_pos_world"]
        )
        self.centroidal_momentum = ca.Function(
            "centroidal_momentum", [q, v], [angular], ["q", "v"], ["h_world"]
        )
        self.linear_momentum = ca.Function(
            "linear_momentum", [q, v], [linear_momentum], ["q", "v"], ["p_world"]
        )


def euler_to_mujoco(q: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Euler-layout (q, v) -> MuJoCo (qpos, qvel) for the same state."""
    qpos, qvel = euler_to_mujoco_rows(np.asarray(q)[None, :], np.asarray(v)[None, :])
    return qpos[0], qvel[0]


def euler_to_mujoco_rows(q: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Rows of Euler-layout states (n, 18) -> MuJoCo (qpos (n, 19), qvel (n, 18)), in numpy.

    The same maps as ``rotation_from_rpy`` and ``angular_velocity_from_rpy_rates`` (a test
    holds them together); numpy because the simulator converts every control step of a plan
    and the CasADi versions cost 1.6 ms a state.
    """
    roll, pitch, yaw = q[:, 3], q[:, 4], q[:, 5]
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    # Quaternion of Rz(yaw) Ry(pitch) Rx(roll), w first.
    hr, hp, hy = 0.5 * roll, 0.5 * pitch, 0.5 * yaw
    c1, s1, c2, s2, c3, s3 = np.cos(hr), np.sin(hr), np.cos(hp), np.sin(hp), np.cos(hy), np.sin(hy)
    quat = np.column_stack(
        [
            c3 * c2 * c1 + s3 * s2 * s1,
            c3 * c2 * s1 - s3 * s2 * c1,
            c3 * s2 * c1 + s3 * c2 * s1,
            s3 * c2 * c1 - c3 * s2 * s1,
        ]
    )
    rr, pr, yr = v[:, 3], v[:, 4], v[:, 5]
    # omega_world = ez yr + Rz ey pr + Rz Ry ex rr
    omega = np.column_stack([-sy * pr + cy * cp * rr, cy * pr + sy * cp * rr, yr - sp * rr])
    # R = Rz Ry Rx, rows of R^T omega (the body-frame rates MuJoCo's free joint uses).
    R = np.empty((q.shape[0], 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = -sp, cp * sr, cp * cr
    omega_body = np.einsum("nji,nj->ni", R, omega)
    qpos = np.column_stack([q[:, :3], quat, q[:, 6:]])
    qvel = np.column_stack([v[:, :3], omega_body, v[:, 6:]])
    return qpos, qvel


def mujoco_to_euler(qpos: FloatArray, qvel: FloatArray) -> tuple[FloatArray, FloatArray]:
    """MuJoCo (qpos, qvel) -> Euler-layout (q, v): roll, pitch, yaw with R = Rz Ry Rx."""
    R_flat = np.zeros(9)
    mujoco.mju_quat2Mat(R_flat, qpos[3:7] / np.linalg.norm(qpos[3:7]))
    R = R_flat.reshape(3, 3)
    rpy = rpy_from_matrix(R)
    omega_world = R @ qvel[3:6]
    # omega_world = E(rpy) rpy_rates; E's columns are the images of the unit rates.
    E = np.column_stack(
        [np.array(angular_velocity_from_rpy_rates(ca.DM(rpy), ca.DM(e))).ravel() for e in np.eye(3)]
    )
    rates = np.linalg.solve(E, omega_world)
    return np.concatenate([qpos[:3], rpy, qpos[7:]]), np.concatenate([qvel[:3], rates, qvel[6:]])
