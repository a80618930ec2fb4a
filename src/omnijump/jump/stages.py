"""The jump optimisation's physics, one stage at a time: the functions of a stage kind.

Stage k of the optimisation holds w_k = (x_k, u_k) (``StageLayout``): the state x_k = (q_k,
v_k, r_k, rd_k, h_k, T_FL) and, but on the last stage, the control u_k = (v_{k+1}, f_k). A
stage contributes three things, each a function of w_k and the stage's parameters alone:

- ``F``: the next state x_{k+1} predicted by the semi-implicit Euler step (the problem's
  step constraint is x_{k+1} - F = 0);
- ``G``: its own constraints (agreement, feet fixed in take-off, friction, torque and
  torque-speed limits, clearance, the landing set), with constant bounds;
- its share of the cost.

Stages that are built alike (the first take-off interval, the others, lift-off, flight,
touchdown) share one set of CasADi functions, so that their derivatives (``jac``, ``hess``)
are generated, and compiled, once per kind instead of once per knot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from omnijump.geometry import FloatArray
from omnijump.jump.config import JumpConfig
from omnijump.jump.layout import N_FORCE, NQ, NV, STAGE_NX
from omnijump.jump.terrain import sigmoid_height
from omnijump.robot import Robot, SymbolicKinematics
from omnijump.robot.model import LEG_NAMES, N_JOINTS

GRAVITY = np.array([0.0, 0.0, -9.81])
# A stage's parameters: terrain (a, b, d, gamma), friction, the stance's feet (3 x 4,
# column-major), and this knot's references: CoM, yaw, joints.
N_STAGE_PARAMS = 4 + 1 + 12 + 3 + 1 + N_JOINTS


@dataclass(frozen=True)
class StageKind:
    """What a stage holds; stages of one kind share their functions."""

    first: bool  # k == 0: the step from the true initial velocity is a half kick
    takeoff: bool  # interval k is on the ground before lift-off: forces, friction, torques
    feet_fixed: bool  # 1 <= k < n_takeoff: the feet stay where they stand
    knot_clearance: bool  # k >= 1: the body clear of the terrain at the knot
    feet_clearance: bool  # in flight before touchdown: the feet clear too
    midpoint: bool  # clearance half-way to the next knot
    shank_clearance: bool  # a jump down from lift-off on: the legs clear along their length
    last: bool  # no control and no step: rest (touchdown without a landing phase)
    touchdown: bool = False  # the landing set on the feet, and their speed as they touch
    landing: bool = False  # interval k is after touchdown: forces, limits, feet kept still

    @classmethod
    def of(cls, cfg: JumpConfig, k: int, down: bool = False) -> StageKind:
        """Stage k's kind; ``down``: of a jump down, whose legs also keep clear of the
        platform's rim along their length (``shank_clearance``)."""
        n, td = cfg.n_knots, cfg.touchdown_index
        return cls(
            first=k == 0,
            takeoff=k < cfg.n_takeoff - 1,
            feet_fixed=1 <= k < cfg.n_takeoff,
            knot_clearance=k >= 1,
            feet_clearance=cfg.n_takeoff <= k < td,
            midpoint=cfg.clearance_midpoints and k < n - 1,
            shank_clearance=down and k >= cfg.n_takeoff - 1,
            last=k == n - 1,
            touchdown=k == td,
            landing=td <= k < n - 1,
        )

    @property
    def name(self) -> str:
        """The stage functions' name (unique per kind: compiled together, they share a
        library)."""
        return self._phase + ("_down" if self.shank_clearance else "")

    @property
    def _phase(self) -> str:
        if self.touchdown:
            return "touchdown"
        if self.last:
            return "rest"
        if self.landing:
            return "land"
        if self.takeoff:
            return "push_first" if self.first else "push"
        return "liftoff" if self.feet_fixed else "flight"

    @property
    def grounded(self) -> bool:
        """Forces act over the interval (take-off or landing)."""
        return self.takeoff or self.landing

    @property
    def n_control(self) -> int:
        if self.last:
            return 0
        return NV + (N_FORCE if self.grounded else 0)


@dataclass(frozen=True)
class StageFunctions:
    """The CasADi functions of one stage kind and the bounds of its constraints.

    ``eval(w, p) -> (F, G, cost)``; ``jac(w, p) -> (dF/dw, dG/dw)``; ``grad(w, p) ->
    (cost, dcost/dw)``; ``hess(w, p, lam_f, lam_F, lam_G) -> (dL/dw, d2L/dw2)`` of
    L = lam_f cost - lam_F . F + lam_G . G (the step constraint's x_{k+1} is linear).
    """

    kind: StageKind
    n_w: int
    n_next: int  # the next state's size (0 on the last stage)
    n_g: int
    g_lb: FloatArray
    g_ub: FloatArray
    eval: ca.Function
    jac: ca.Function
    grad: ca.Function
    hess: ca.Function

    @property
    def functions(self) -> tuple[ca.Function, ...]:
        return (self.eval, self.jac, self.grad, self.hess)


class _Rows:
    """A stage's constraint rows with their bounds."""

    def __init__(self) -> None:
        self.parts: list[Any] = []
        self.lb: list[FloatArray] = []
        self.ub: list[FloatArray] = []

    def add(self, expr: Any, lb: Any, ub: Any) -> None:
        n = int(expr.numel())
        self.parts.append(ca.vec(expr))
        self.lb.append(np.broadcast_to(np.asarray(lb, dtype=float), (n,)).copy())
        self.ub.append(np.broadcast_to(np.asarray(ub, dtype=float), (n,)).copy())

    def vector(self) -> Any:
        return ca.vertcat(*self.parts) if self.parts else ca.SX(0, 1)

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        if not self.lb:
            return np.zeros(0), np.zeros(0)
        return np.concatenate(self.lb), np.concatenate(self.ub)


@dataclass(frozen=True)
class _StageSymbols:
    q: Any
    v: Any
    r: Any
    rd: Any
    h: Any
    t_fl: Any
    v_next: Any
    f: Any
    terrain: Any
    mu_pyr: Any
    feet0: Any
    com_ref: Any
    yaw_ref: Any
    joint_ref: Any
    terrain_clear: Any


class StageBuilder:
    """Builds the functions of each stage kind for one robot and configuration."""

    def __init__(self, robot: Robot, kin: SymbolicKinematics, config: JumpConfig) -> None:
        self.robot, self.kin, self.config = robot, kin, config
        self.mass_kg = robot.total_mass_kg
        self.weight_n = self.mass_kg * 9.81
        self.foot_radius_m = robot.foot_radius_m

    def build(self, kind: StageKind) -> StageFunctions:
        n_w = STAGE_NX + kind.n_control
        w = ca.SX.sym("w", n_w)
        p = ca.SX.sym("p", N_STAGE_PARAMS)
        s = self._symbols(kind, w, p)
        rows = _Rows()
        self._add_agreement(rows, s)
        if kind.feet_fixed:
            rows.add(ca.vec(self.kin.foot_pos(s.q)) - s.feet0, 0, 0)
        if kind.grounded:
            self._add_takeoff_limits(rows, s)
        if kind.landing:
            # The feet stay where they touched: the same at the next knot as at this one.
            feet_next = ca.vec(self.kin.foot_pos(self._q_next(s, kind)))
            rows.add(feet_next - ca.vec(self.kin.foot_pos(s.q)), 0, 0)
        if kind.knot_clearance:
            self._add_knot_clearance(rows, s, kind)
        if kind.midpoint:
            self._add_midpoint_clearance(rows, s, kind)
        if kind.shank_clearance:
            self._add_shank_clearance(rows, s, kind)
        if kind.touchdown:
            self._add_landing(rows, s)
        G = rows.vector()
        F = ca.SX(0, 1) if kind.last else self._step(s, kind)
        cost = self._cost(s)
        lam_f = ca.SX.sym("lam_f")
        lam_F = ca.SX.sym("lam_F", F.numel())
        lam_G = ca.SX.sym("lam_G", G.numel())
        lagrangian = lam_f * cost - ca.dot(lam_F, F) + ca.dot(lam_G, G)
        hess, grad_l = ca.hessian(lagrangian, w)
        tag = kind.name
        g_lb, g_ub = rows.bounds()
        return StageFunctions(
            kind=kind,
            n_w=n_w,
            n_next=int(F.numel()),
            n_g=int(G.numel()),
            g_lb=g_lb,
            g_ub=g_ub,
            eval=ca.Function(f"{tag}_eval", [w, p], [F, G, cost], ["w", "p"], ["F", "G", "cost"]),
            jac=ca.Function(
                f"{tag}_jac",
                [w, p],
                [ca.jacobian(F, w), ca.jacobian(G, w)],
                ["w", "p"],
                ["dF", "dG"],
            ),
            grad=ca.Function(
                f"{tag}_grad", [w, p], [cost, ca.gradient(cost, w)], ["w", "p"], ["cost", "dcost"]
            ),
            hess=ca.Function(
                f"{tag}_hess",
                [w, p, lam_f, lam_F, lam_G],
                [grad_l, hess],
                ["w", "p", "lam_f", "lam_F", "lam_G"],
                ["dL", "d2L"],
            ),
        )

    # ------------------------------------------------------------------ symbols
    def _symbols(self, kind: StageKind, w: Any, p: Any) -> _StageSymbols:
        cfg = self.config
        at = 0

        def take(n: int) -> Any:
            nonlocal at
            out = w[at : at + n]
            at += n
            return out

        q, v, r, rd, h, t_fl = take(NQ), take(NV), take(3), take(3), take(3), take(1)
        v_next = None if kind.last else take(NV)
        f = take(N_FORCE) if kind.grounded else None
        terrain, mu, feet0 = p[0:4], p[4], p[5:17]
        com_ref, yaw_ref, joint_ref = p[17:20], p[20], p[21:33]
        # The step for clearance: the edge x = b + d y moved by clearance_edge_shift_m over
        # the lower surface, so that the upper surface's corner is covered: towards the
        # take-off side for a jump up, towards the landing side for a jump down (a < 0),
        # where the take-off platform is the upper surface. (a is a parameter: its sign has
        # no derivative to carry.)
        shift = ca.sign(terrain[0]) * cfg.clearance_edge_shift_m * ca.sqrt(1 + terrain[2] ** 2)
        terrain_clear = ca.vertcat(terrain[0], terrain[1] - shift, terrain[2], terrain[3])
        return _StageSymbols(
            q=q, v=v, r=r, rd=rd, h=h, t_fl=t_fl, v_next=v_next, f=f, terrain=terrain,
            mu_pyr=mu / math.sqrt(2.0), feet0=feet0, com_ref=com_ref, yaw_ref=yaw_ref,
            joint_ref=joint_ref, terrain_clear=terrain_clear,
        )  # fmt: skip

    def _dt(self, s: _StageSymbols, kind: StageKind) -> Any:
        """The interval's length: fixed in take-off and landing, T_FL / n_flight in flight."""
        if kind.takeoff:
            return self.config.dt_takeoff_s
        if kind.landing:
            return self.config.dt_landing_s
        return s.t_fl / self.config.n_flight

    def _q_next(self, s: _StageSymbols, kind: StageKind) -> Any:
        """q_{k+1}: the semi-implicit step moves q with the velocity the interval ends with."""
        return s.q + s.v_next * self._dt(s, kind)

    # ------------------------------------------------------------------ physics
    def _step(self, s: _StageSymbols, kind: StageKind) -> Any:
        """The next state (q, v, r, rd, h, T) from this stage, in the state's order."""
        dt = self._dt(s, kind)
        # Semi-implicit Euler: positions move with the new velocities. With the explicit
        # form the last take-off interval adds lift-off velocity that the CoM never
        # travels (the optimiser "jumped" over a metre on that free energy), and the
        # joint rates lag the CoM velocity by one knot (J(q_k) v_k = rd_{k+1}), so a
        # controller tracking the joints lifts off 20 % too slow.
        if kind.grounded:
            # Velocities after a step are those of the interval's middle (leapfrog), so
            # the first step from the true initial velocity is a half kick. With a full
            # one (and rd_0 free) the plan started with the CoM falling 0.4 m/s that
            # the standing robot does not have, and a simulated robot lost contact.
            kick = 0.5 * dt if kind.first else dt
            f = ca.reshape(s.f, 3, 4) * self.weight_n
            # In take-off the feet stand where the stance put them; in landing where they
            # touched, feet(q) (kept still by the landing constraint).
            feet = ca.reshape(s.feet0, 3, 4) if kind.takeoff else self.kin.foot_pos(s.q)
            torque = sum((ca.cross(feet[:, j] - s.r, f[:, j]) for j in range(4)), ca.SX.zeros(3))
            rd_next = s.rd + (ca.sum2(f) / self.mass_kg + GRAVITY) * kick
            h_next = s.h + torque * kick
        else:
            rd_next = s.rd + GRAVITY * dt
            h_next = s.h
        return ca.vertcat(
            self._q_next(s, kind), s.v_next, s.r + rd_next * dt, rd_next, h_next, s.t_fl
        )

    def _add_agreement(self, rows: _Rows, s: _StageSymbols) -> None:
        """The centroidal state agrees with the kinematic one (the feet are feet(q))."""
        rows.add(s.r - self.kin.com_pos(s.q), 0, 0)
        rows.add(s.h - self.kin.centroidal_momentum(s.q, s.v), 0, 0)

    def _add_takeoff_limits(self, rows: _Rows, s: _StageSymbols) -> None:
        """Friction, joint torque and torque-speed limits of a take-off interval."""
        robot, cfg = self.robot, self.config
        gear = np.tile(robot.motor.gear_ratio, 4)
        clamp = robot.torque_limit_nm * cfg.torque_limit_fraction
        kt, res = robot.motor.kt_nm_per_a, robot.motor.resistance_ohm
        volt = robot.motor.battery_voltage_v * cfg.torque_limit_fraction
        f = ca.reshape(s.f, 3, 4)
        # Friction pyramid inscribed in the cone: |f_x|, |f_y| <= mu / sqrt(2) f_z.
        for axis in (0, 1):
            rows.add(ca.vec(f[axis, :] - s.mu_pyr * f[2, :]), -np.inf, 0)
            rows.add(ca.vec(-f[axis, :] - s.mu_pyr * f[2, :]), -np.inf, 0)
        # Joint torques of the stance legs, quasi-static: tau = -J^T f.
        J = self.kin.leg_jacobian(s.q)
        tau = ca.vertcat(
            *[-(J[3 * j : 3 * j + 3, :].T @ f[:, j]) * self.weight_n for j in range(4)]
        )
        rows.add(tau, -clamp, clamp)
        # Torque-speed curve: the voltage the motor needs stays within the battery's, at both
        # ends of the interval (the legs move at v_{k+1} during it: checking v_k alone let the
        # last push run faster than the motors allow).
        for v in (s.v, s.v_next):
            voltage = tau * (res / (1.5 * kt * gear)) + 2.0 * kt * gear * v[6:]
            rows.add(voltage, -volt, volt)

    def _collision_clearance_m(self) -> FloatArray:
        """The clearance each collision point keeps from the terrain."""
        cfg = self.config
        return np.array(
            [
                cfg.trunk_clearance_m if n.startswith("trunk") else cfg.knee_clearance_m
                for n in self.kin.collision_point_names
            ]
        )

    @property
    def _foot_lift_m(self) -> float:
        return self.foot_radius_m + self.config.foot_clearance_m  # a foot sphere's lowest point

    def _add_knot_clearance(self, rows: _Rows, s: _StageSymbols, kind: StageKind) -> None:
        """Clear of the terrain at the knot (the touchdown knot included; the feet only in
        flight). In take-off this keeps the crouching body off the step's face."""
        pts = self.kin.collision_points(s.q)
        zg = sigmoid_height(s.terrain_clear, pts[0, :], pts[1, :])
        rows.add(ca.vec(pts[2, :] - zg) - self._collision_clearance_m(), 0, np.inf)
        if kind.feet_clearance:
            c = self.kin.foot_pos(s.q)
            zg = sigmoid_height(s.terrain_clear, c[0, :], c[1, :])
            rows.add(ca.vec(c[2, :] - zg), self._foot_lift_m, np.inf)

    def _add_midpoint_clearance(self, rows: _Rows, s: _StageSymbols, kind: StageKind) -> None:
        """Clear of the terrain half-way through the interval (the feet in flight only): a
        foot moves ~5 cm per interval and otherwise sweeps through the step's corner between
        two clear knots."""
        kin, p_clear, foot_lift = self.kin, s.terrain_clear, self._foot_lift_m
        q, q_next = s.q, self._q_next(s, kind)
        q_mid = 0.5 * (q + q_next)
        in_flight = not kind.grounded
        clearance = self._collision_clearance_m()
        pts, lift = kin.collision_points(q_mid), clearance
        if in_flight:
            pts = ca.horzcat(pts, kin.foot_pos(q_mid))
            lift = np.concatenate([clearance, [foot_lift] * 4])
        zg = sigmoid_height(p_clear, pts[0, :], pts[1, :])
        rows.add(ca.vec(pts[2, :] - zg) - lift, 0, np.inf)
        # The feet also at a quarter and three quarters: a front foot next to the
        # step's face leaves it at up to 5 m/s and, checked half-way only, swept
        # through the face low down in simulation.
        for part in (0.25, 0.75) if in_flight else ():
            feet = kin.foot_pos(q + part * (q_next - q))
            zg = sigmoid_height(p_clear, feet[0, :], feet[1, :])
            rows.add(ca.vec(feet[2, :] - zg), foot_lift, np.inf)

    def _add_shank_clearance(self, rows: _Rows, s: _StageSymbols, kind: StageKind) -> None:
        """The legs clear of the terrain along their length and through the flight, from
        lift-off on: points a third and two thirds along each shank at the knot and half-way
        to the next, and in flight the knees, thighs' middles and those shank points also a
        quarter and three quarters of the way.

        The knees and feet alone did not keep a leg off the upper surface's rim. Past the
        edge the (shifted) sigmoid falls away, so a knee may sit just above the rim while its
        shank runs under it, through the face: a hind leg of a jump down, landing just past
        the platform, did so by 4 cm between checked points. And a hind thigh, swinging down
        past the rim in the last flight interval, cut it by 6-12 mm between the midpoint and
        touchdown. In simulation both struck the rim and pitched the robot over. (A
        constraint on the rim's distance from each leg segment kept them off too, but IPOPT
        needed 150-300 iterations where it needs 20-80 with points: the distance has no
        useful gradient where a guess's leg runs through the rim.)

        Jumps down only: for a jump up, the shifted sigmoid has the step at its full height
        ahead of its face, where the legs cross its corner above checked points; there the
        rows cost 17 % per iteration (`omnijump bench to`) and changed no optimum."""
        cfg, kin = self.config, self.kin
        # Beyond the capsule's radius, the clearance the feet keep beyond theirs.
        shank = self.robot.shank_radius_m + cfg.foot_clearance_m
        names = kin.collision_point_names
        knees = [names.index(f"{leg}_knee") for leg in LEG_NAMES]
        thighs = [names.index(f"{leg}_thigh_mid") for leg in LEG_NAMES]
        q_next = self._q_next(s, kind) if kind.midpoint else None
        parts = [0.0] if q_next is None else [0.0, 0.5]
        if q_next is not None and not kind.grounded:
            parts += [0.25, 0.75]
        for part in parts:
            q = s.q if q_next is None else s.q + part * (q_next - s.q)
            pts, feet = kin.collision_points(q), kin.foot_pos(q)
            points, clearance = [], []
            for j in range(len(LEG_NAMES)):
                knee = pts[:, knees[j]]
                points += [knee + f * (feet[:, j] - knee) for f in (1.0 / 3.0, 2.0 / 3.0)]
                clearance += [shank, shank]
                if part in (0.25, 0.75):  # the knot and midpoint check these already
                    points += [knee, pts[:, thighs[j]]]
                    clearance += [cfg.knee_clearance_m, cfg.knee_clearance_m]
            xyz = ca.horzcat(*points)
            ground = sigmoid_height(s.terrain_clear, xyz[0, :], xyz[1, :])
            rows.add(ca.vec(xyz[2, :] - ground) - np.array(clearance), 0, np.inf)

    def _add_landing(self, rows: _Rows, s: _StageSymbols) -> None:
        """Landing set at touchdown: feet on the landing surface beyond the edge (the CoM and
        posture are per-solve bounds) and, with a landing phase, touching with at most
        ``touchdown_foot_speed_max_mps`` along the ground (swing-leg retraction: feet that
        arrive at the body's speed skate before they plant)."""
        c = self.kin.foot_pos(s.q)
        edge_dist = c[0, :] - s.terrain[1] - s.terrain[2] * c[1, :]
        rows.add(ca.vec(edge_dist), self.config.edge_margin_m, np.inf)
        rows.add(ca.vec(c[2, :]) - s.terrain[0], self.foot_radius_m, self.foot_radius_m)
        if self.config.n_landing:
            # v_k is the last flight interval's velocity: the feet's as they arrive.
            foot_vel = ca.jtimes(ca.vec(c), s.q, s.v)
            speed = self.config.touchdown_foot_speed_max_mps
            rows.add(ca.vertcat(foot_vel[0::3], foot_vel[1::3]), -speed, speed)

    def _cost(self, s: _StageSymbols) -> Any:
        """CoM and yaw references, upright trunk, joint posture, small rates and forces."""
        cfg = self.config
        q, v = s.q, s.v
        cost = cfg.w_com * ca.sumsqr(s.r - s.com_ref)
        cost += cfg.w_yaw * (q[5] - s.yaw_ref) ** 2
        cost += cfg.w_tilt * (q[3] ** 2 + q[4] ** 2)
        cost += cfg.w_joint * ca.sumsqr(q[6:] - s.joint_ref)
        cost += cfg.w_joint_vel * ca.sumsqr(v[6:]) + cfg.w_base_vel * ca.sumsqr(v[:6])
        if s.f is not None:
            share = ca.repmat(ca.DM([0.0, 0.0, 0.25]), 4, 1)
            cost += cfg.w_force * ca.sumsqr(s.f - share)
        if s.v_next is None:
            return cost
        # w_flight_time T_FL once in all: each of the N - 1 stages with a control carries a
        # copy of T_FL (all equal) and takes its share.
        return cost + cfg.w_flight_time * s.t_fl / (cfg.n_knots - 1)
