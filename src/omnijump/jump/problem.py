"""The kino-dynamic jump trajectory optimisation (the paper's eq. 4), built once, solved often.

Decision variables per knot k: the kinematic state (q_k, v_k) in the Euler layout (base
position, roll pitch yaw, 12 joints, and their rates) and the centroidal state: CoM r_k, its
velocity rd_k, the centroidal angular momentum h_k and the four contact positions c_k; ground
reaction forces f_k (in body weights) on the take-off intervals; the flight time T_FL. Where
each sits in the vector is ``DecisionLayout``'s (jump/layout.py) alone to say.

Constraints: semi-implicit Euler integration with each phase's own dt (velocities and
momentum step with the forces at the start of the interval, positions q and r with the
updated velocities);
agreement r = com(q), h = h(q, v) (every link, MuJoCo's subtree angular momentum) and
c = feet(q) at every knot; feet fixed during take-off;
friction pyramid inscribed in the cone; joint torques tau = -J^T f within the clamp and the
torque-speed curve during take-off; joint position and rate limits; feet, knees and trunk
points above the sigmoid terrain in flight; the landing set at touchdown.

The problem is built once per robot and configuration; jump parameters, terrain, references
and the initial state enter as CasADi parameters and per-solve bounds, never a rebuilt graph.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.geometry import FloatArray
from omnijump.jump.config import JumpConfig
from omnijump.jump.layout import NQ, NV, DecisionLayout
from omnijump.jump.params import JumpParams
from omnijump.jump.reference import JumpReference, build_reference, initial_guess
from omnijump.jump.stance import stance_state
from omnijump.jump.terrain import SigmoidTerrain, sigmoid_height
from omnijump.jump.trajectory import JumpTrajectory, SolveInfo
from omnijump.robot import Robot, SymbolicKinematics, load_robot
from omnijump.robot.model import N_JOINTS

GRAVITY = np.array([0.0, 0.0, -9.81])

_IPOPT_STATUS = {
    "Solve_Succeeded": "optimal",
    "Solved_To_Acceptable_Level": "acceptable",
    "Infeasible_Problem_Detected": "infeasible",
    "Maximum_Iterations_Exceeded": "max_iterations",
    "Maximum_CpuTime_Exceeded": "max_time",
    "Restoration_Failed": "restoration_failed",
    "Search_Direction_Becomes_Too_Small": "search_direction_too_small",
    "Diverging_Iterates": "diverging",
    "Invalid_Number_Detected": "invalid_number",
}


class _Stack:
    """Builds the decision vector (or the constraint vector) with its bounds."""

    def __init__(self) -> None:
        self.parts: list[Any] = []
        self.lb: list[FloatArray] = []
        self.ub: list[FloatArray] = []
        self.size = 0

    def var(self, name: str, n: int, lb: Any = -np.inf, ub: Any = np.inf) -> Any:
        sym = ca.SX.sym(name, n)
        self.add(sym, lb, ub)
        return sym

    def add(self, expr: Any, lb: Any, ub: Any) -> None:
        n = int(expr.numel())
        self.parts.append(ca.vec(expr))
        self.lb.append(np.broadcast_to(np.asarray(lb, dtype=float), (n,)).copy())
        self.ub.append(np.broadcast_to(np.asarray(ub, dtype=float), (n,)).copy())
        self.size += n

    def vector(self) -> Any:
        return ca.vertcat(*self.parts)

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        return np.concatenate(self.lb), np.concatenate(self.ub)


@dataclass(frozen=True)
class _Knot:
    """The symbols of one knot's state."""

    q: Any
    v: Any
    r: Any
    rd: Any
    h: Any
    c: Any


@dataclass(frozen=True)
class _Symbols:
    """The problem's CasADi parameters and decision variables, and what is derived from them."""

    terrain: Any  # a, b, d, gamma
    mu: Any
    com_ref: Any  # (3, N)
    yaw_ref: Any  # (N,)
    joint_ref: Any  # (12, N)
    knots: list[_Knot]
    forces_bw: list[Any]  # (12,) per take-off interval
    t_fl: Any
    dt_fl: Any
    mu_pyr: Any  # the friction pyramid's slope
    terrain_clear: Any  # the terrain clearance is checked against (edge moved)

    @property
    def parameters(self) -> list[Any]:
        return [self.terrain, self.mu, self.com_ref, self.yaw_ref, self.joint_ref]


class JumpProblem:
    """The jump optimisation for one robot and configuration. Build once, then ``solve``."""

    def __init__(self, robot: Robot | None = None, config: JumpConfig | None = None) -> None:
        t0 = time.perf_counter()
        self.robot = robot if robot is not None else load_robot()
        self.config = config if config is not None else JumpConfig()
        self.kin = SymbolicKinematics(self.robot, "euler")
        self.layout = DecisionLayout(self.config.n_takeoff, self.config.n_flight)
        self.mass_kg = self.robot.total_mass_kg
        self.weight_n = self.mass_kg * 9.81
        self.foot_radius_m = self.robot.foot_radius_m
        self.landing_com_height_m = self.robot.rest_com_height_m(
            np.tile(self.config.landing_joints_rad, 4)
        )
        self._build()
        self.build_time_s = time.perf_counter() - t0

    @property
    def n_decision(self) -> int:
        return self._nx

    @property
    def n_constraints(self) -> int:
        return self._ng

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        x, g = _Stack(), _Stack()
        s = self._add_variables(x)
        # Constraints knot by knot, in the order IPOPT has always seen them.
        for k in range(self.config.n_knots):
            self._add_agreement(g, s, k)
            if k < self.config.n_knots - 1:
                self._add_dynamics(g, s, k)
            if k >= 1:
                self._add_knot_clearance(g, s, k)
            if self.config.clearance_midpoints and k < self.config.n_knots - 1:
                self._add_midpoint_clearance(g, s, k)
        self._add_landing(g, s)

        self._x_lb, self._x_ub = x.bounds()
        self._g_lb, self._g_ub = g.bounds()
        self._nx, self._ng = x.size, g.size
        assert self._nx == self.layout.size
        nlp = {
            "x": x.vector(),
            "p": ca.vertcat(*[ca.vec(p) for p in s.parameters]),
            "f": self._cost(s),
            "g": g.vector(),
        }
        self._nlp = nlp
        self._solver = ca.nlpsol("jump", "ipopt", nlp, self._ipopt_options(warm=False))
        self._solver_warm: Any = None  # built on the first warm-started solve

    def _add_variables(self, x: _Stack) -> _Symbols:
        """Parameters and the decision vector (in the layout's order) with its fixed bounds."""
        cfg, robot = self.config, self.robot
        N = cfg.n_knots
        # Parameters: terrain, friction, references (the jump itself enters through the
        # references and the per-solve bounds of the initial state and the landing set).
        p_terrain = ca.SX.sym("terrain", 4)  # a, b, d, gamma
        p_mu = ca.SX.sym("mu")
        p_com_ref = ca.SX.sym("com_ref", 3, N)
        p_yaw_ref = ca.SX.sym("yaw_ref", N)
        p_joint_ref = ca.SX.sym("joint_ref", N_JOINTS, N)

        joint_lo, joint_hi = robot.joint_range_rad.T
        speed_max = np.tile(robot.motor.no_load_speed_rad_s, 4) * cfg.joint_speed_fraction
        tilt = cfg.flight_tilt_max_rad
        v_lo = np.concatenate([[-10.0] * 3, [-20.0] * 3, -speed_max])
        lim = cfg.max_normal_force_bw
        bounds: dict[str, tuple[Any, Any]] = {
            "q": (
                np.concatenate([[-np.inf] * 3, [-tilt, -tilt, -np.inf], joint_lo]),
                np.concatenate([[np.inf] * 3, [tilt, tilt, np.inf], joint_hi]),
            ),
            "v": (v_lo, -v_lo),
            "grf_bw": (np.tile([-lim, -lim, 0.0], 4), lim),
            "flight_time_s": (cfg.flight_time_min_s, cfg.flight_time_max_s),
        }
        syms: dict[str, list[Any]] = {}
        for e in self.layout.entries:
            lb, ub = bounds.get(e.field, (-np.inf, np.inf))
            syms.setdefault(e.field, []).append(x.var(e.name, e.size, lb, ub))
        knots = [
            _Knot(*parts)
            for parts in zip(
                syms["q"],
                syms["v"],
                syms["com_pos_m"],
                syms["com_vel_mps"],
                syms["ang_mom"],
                syms["foot_pos_m"],
                strict=True,
            )
        ]
        t_fl = syms["flight_time_s"][0]
        # The step for clearance: the edge x = b + d y moved by clearance_edge_shift_m.
        shift = cfg.clearance_edge_shift_m * ca.sqrt(1 + p_terrain[2] ** 2)
        p_clear = ca.vertcat(p_terrain[0], p_terrain[1] - shift, p_terrain[2], p_terrain[3])
        return _Symbols(
            terrain=p_terrain,
            mu=p_mu,
            com_ref=p_com_ref,
            yaw_ref=p_yaw_ref,
            joint_ref=p_joint_ref,
            knots=knots,
            forces_bw=syms["grf_bw"],
            t_fl=t_fl,
            dt_fl=t_fl / cfg.n_flight,
            mu_pyr=p_mu / math.sqrt(2.0),
            terrain_clear=p_clear,
        )

    def _add_agreement(self, g: _Stack, s: _Symbols, k: int) -> None:
        """The centroidal state agrees with the kinematic one."""
        kn, kin = s.knots[k], self.kin
        g.add(kn.r - kin.com_pos(kn.q), 0, 0)
        g.add(kn.h - kin.centroidal_momentum(kn.q, kn.v), 0, 0)
        g.add(kn.c - ca.vec(kin.foot_pos(kn.q)), 0, 0)

    def _add_dynamics(self, g: _Stack, s: _Symbols, k: int) -> None:
        """Integration from knot k to the next with this phase's dt (and take-off limits)."""
        kn, nxt = s.knots[k], s.knots[k + 1]
        in_takeoff = k < self.config.n_takeoff - 1
        dt = self.config.dt_takeoff_s if in_takeoff else s.dt_fl
        # Semi-implicit Euler: positions move with the new velocities. With the explicit
        # form the last take-off interval adds lift-off velocity that the CoM never
        # travels (the optimiser "jumped" over a metre on that free energy), and the
        # joint rates lag the CoM velocity by one knot (J(q_k) v_k = rd_{k+1}), so a
        # controller tracking the joints lifts off 20 % too slow.
        g.add(nxt.q - kn.q - nxt.v * dt, 0, 0)
        g.add(nxt.r - kn.r - nxt.rd * dt, 0, 0)
        if not in_takeoff:
            g.add(nxt.rd - kn.rd - GRAVITY * dt, 0, 0)
            g.add(nxt.h - kn.h, 0, 0)
            return
        # Velocities after a step are those of the interval's middle (leapfrog), so
        # the first step from the true initial velocity is a half kick. With a full
        # one (and rd_0 free) the plan started with the CoM falling 0.4 m/s that
        # the standing robot does not have, and a simulated robot lost contact.
        kick = 0.5 * dt if k == 0 else dt
        f = ca.reshape(s.forces_bw[k], 3, 4) * self.weight_n
        total = ca.sum2(f)
        c = ca.reshape(kn.c, 3, 4)
        torque = sum((ca.cross(c[:, j] - kn.r, f[:, j]) for j in range(4)), ca.SX.zeros(3))
        g.add(nxt.rd - kn.rd - (total / self.mass_kg + GRAVITY) * kick, 0, 0)
        g.add(nxt.h - kn.h - torque * kick, 0, 0)
        self._add_takeoff_limits(g, s, k)

    def _add_takeoff_limits(self, g: _Stack, s: _Symbols, k: int) -> None:
        """Friction, joint torque and torque-speed limits of take-off interval k."""
        robot, cfg = self.robot, self.config
        gear = np.tile(robot.motor.gear_ratio, 4)
        clamp = robot.torque_limit_nm * cfg.torque_limit_fraction
        kt, res = robot.motor.kt_nm_per_a, robot.motor.resistance_ohm
        volt = robot.motor.battery_voltage_v * cfg.torque_limit_fraction
        f = ca.reshape(s.forces_bw[k], 3, 4)
        # Friction pyramid inscribed in the cone: |f_x|, |f_y| <= mu / sqrt(2) f_z.
        for axis in (0, 1):
            g.add(ca.vec(f[axis, :] - s.mu_pyr * f[2, :]), -np.inf, 0)
            g.add(ca.vec(-f[axis, :] - s.mu_pyr * f[2, :]), -np.inf, 0)
        # Joint torques of the stance legs, quasi-static: tau = -J^T f.
        J = self.kin.leg_jacobian(s.knots[k].q)
        tau = ca.vertcat(
            *[-(J[3 * j : 3 * j + 3, :].T @ f[:, j]) * self.weight_n for j in range(4)]
        )
        g.add(tau, -clamp, clamp)
        # Torque-speed curve: the voltage the motor needs stays within the battery's, at both
        # ends of the interval (the legs move at v_{k+1} during it: checking v_k alone let the
        # last push run faster than the motors allow).
        for v in (s.knots[k].v, s.knots[k + 1].v):
            voltage = tau * (res / (1.5 * kt * gear)) + 2.0 * kt * gear * v[6:]
            g.add(voltage, -volt, volt)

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

    def _add_knot_clearance(self, g: _Stack, s: _Symbols, k: int) -> None:
        """Clear of the terrain at knot k >= 1 (the touchdown knot included; the feet only in
        flight). In take-off this keeps the crouching body off the step's face."""
        kn, p_clear = s.knots[k], s.terrain_clear
        pts = self.kin.collision_points(kn.q)
        zg = sigmoid_height(p_clear, pts[0, :], pts[1, :])
        g.add(ca.vec(pts[2, :] - zg) - self._collision_clearance_m(), 0, np.inf)
        if self.config.n_takeoff <= k < self.config.n_knots - 1:
            c = ca.reshape(kn.c, 3, 4)
            zg = sigmoid_height(p_clear, c[0, :], c[1, :])
            g.add(ca.vec(c[2, :] - zg), self._foot_lift_m, np.inf)

    def _add_midpoint_clearance(self, g: _Stack, s: _Symbols, k: int) -> None:
        """Clear of the terrain half-way through interval k (the feet in flight only): a foot
        moves ~5 cm per interval and otherwise sweeps through the step's corner between two
        clear knots."""
        kin, p_clear, foot_lift = self.kin, s.terrain_clear, self._foot_lift_m
        q, q_next = s.knots[k].q, s.knots[k + 1].q
        q_mid = 0.5 * (q + q_next)
        in_flight = k >= self.config.n_takeoff - 1
        clearance = self._collision_clearance_m()
        pts, lift = kin.collision_points(q_mid), clearance
        if in_flight:
            pts = ca.horzcat(pts, kin.foot_pos(q_mid))
            lift = np.concatenate([clearance, [foot_lift] * 4])
        zg = sigmoid_height(p_clear, pts[0, :], pts[1, :])
        g.add(ca.vec(pts[2, :] - zg) - lift, 0, np.inf)
        # The feet also at a quarter and three quarters: a front foot next to the
        # step's face leaves it at up to 5 m/s and, checked half-way only, swept
        # through the face low down in simulation.
        for part in (0.25, 0.75) if in_flight else ():
            feet = kin.foot_pos(q + part * (q_next - q))
            zg = sigmoid_height(p_clear, feet[0, :], feet[1, :])
            g.add(ca.vec(feet[2, :] - zg), foot_lift, np.inf)

    def _add_landing(self, g: _Stack, s: _Symbols) -> None:
        """Landing set at touchdown: feet beyond the edge (the rest are per-solve bounds)."""
        c = ca.reshape(s.knots[-1].c, 3, 4)
        edge_dist = c[0, :] - s.terrain[1] - s.terrain[2] * c[1, :]
        g.add(ca.vec(edge_dist), self.config.edge_margin_m, np.inf)

    def _cost(self, s: _Symbols) -> Any:
        """CoM and yaw references, upright trunk, joint posture, small rates and forces."""
        cfg = self.config
        cost = 0
        for k, kn in enumerate(s.knots):
            q, v = kn.q, kn.v
            cost += cfg.w_com * ca.sumsqr(kn.r - s.com_ref[:, k])
            cost += cfg.w_yaw * (q[5] - s.yaw_ref[k]) ** 2
            cost += cfg.w_tilt * (q[3] ** 2 + q[4] ** 2)
            cost += cfg.w_joint * ca.sumsqr(q[6:] - s.joint_ref[:, k])
            cost += cfg.w_joint_vel * ca.sumsqr(v[6:]) + cfg.w_base_vel * ca.sumsqr(v[:6])
        for fk in s.forces_bw:
            share = ca.repmat(ca.DM([0.0, 0.0, 0.25]), 4, 1)
            cost += cfg.w_force * ca.sumsqr(fk - share)
        return cost + cfg.w_flight_time * s.t_fl

    def _ipopt_options(self, warm: bool) -> dict[str, Any]:
        cfg = self.config
        ipopt: dict[str, Any] = {
            "print_level": 0,
            "sb": "yes",
            "tol": cfg.tol,
            "acceptable_tol": 1e-4,
            "max_iter": cfg.max_iter,
            "linear_solver": cfg.linear_solver,
            "mu_strategy": cfg.mu_strategy,
            "hessian_approximation": cfg.hessian_approximation,
        }
        if cfg.mu_strategy == "monotone":
            ipopt["mu_init"] = 1e-3
        if warm:
            ipopt |= {
                "warm_start_init_point": "yes",
                "warm_start_bound_push": 1e-6,
                "warm_start_mult_bound_push": 1e-6,
                "warm_start_slack_bound_push": 1e-6,
                "mu_init": 1e-5,
            }
        return {"ipopt": ipopt, "print_time": False, "error_on_fail": False}

    # ------------------------------------------------------------------ solve
    def initial_state(self, params: JumpParams) -> tuple[FloatArray, FloatArray]:
        """The default initial state: the jump stance at (-d_i, 0) with yaw psi_i, at rest."""
        return stance_state(self.kin, self.config, (-params.d_i_m, 0.0), params.psi_i_rad)

    def solve(
        self,
        params: JumpParams,
        *,
        initial_state: tuple[FloatArray, FloatArray] | None = None,
        terrain: SigmoidTerrain | None = None,
        warm_start: JumpTrajectory | None = None,
        initial_guess_x: FloatArray | None = None,
    ) -> JumpTrajectory:
        """Optimise one jump. Never raises for an infeasible jump: see ``result.status``.

        ``warm_start``: a solved trajectory of this problem (primal and dual values, IPOPT's
        warm-start mode). ``initial_guess_x``: a primal guess of the whole decision vector
        (e.g. a learned warm start, see ``omnijump.warmstart``) in place of the heuristic one.
        """
        cfg = self.config
        terrain = terrain or SigmoidTerrain.canonical(params.h_obs_m, cfg.terrain_gamma_per_m)
        q0, v0 = initial_state if initial_state is not None else self.initial_state(params)
        q0 = np.asarray(q0, dtype=float)
        v0 = np.asarray(v0, dtype=float)
        if q0.shape != (NQ,) or v0.shape != (NV,):
            raise InvalidInputError("initial_state", (q0.shape, v0.shape), f"({NQ},), ({NV},)")
        ref = build_reference(cfg, self.kin, self.landing_com_height_m, params, q0, terrain)
        p = self._parameter_vector(terrain, ref)
        lbx, ubx = self._bounds(params, terrain, q0, v0)

        pre = self._precheck(params, terrain, q0)
        if pre is not None:
            return JumpTrajectory.failed(params, terrain, cfg.mu, pre[0], pre[1], self.build_time_s)

        if (
            warm_start is not None
            and warm_start.solution_x is not None
            and warm_start.solution_x.size == self._nx
        ):
            if self._solver_warm is None:
                self._solver_warm = ca.nlpsol(
                    "jump_warm", "ipopt", self._nlp, self._ipopt_options(warm=True)
                )
            solver = self._solver_warm
            args = {
                "x0": warm_start.solution_x,
                "lam_x0": warm_start.solution_lam_x,
                "lam_g0": warm_start.solution_lam_g,
            }
        elif initial_guess_x is not None:
            guess = np.asarray(initial_guess_x, dtype=float).ravel()
            if guess.shape != (self._nx,) or not np.all(np.isfinite(guess)):
                raise InvalidInputError(
                    "initial_guess_x", guess.shape, f"{self._nx} finite numbers (this problem)"
                )
            solver = self._solver
            args = {"x0": np.clip(guess, lbx, ubx)}
        else:
            solver = self._solver
            guess = self.layout.pack(initial_guess(cfg, self.kin, ref, q0, v0))
            args = {"x0": np.clip(guess, lbx, ubx)}
        t0 = time.perf_counter()
        sol = solver(p=p, lbx=lbx, ubx=ubx, lbg=self._g_lb, ubg=self._g_ub, **args)
        solve_time = time.perf_counter() - t0
        stats = solver.stats()
        raw = str(stats.get("return_status", "unknown"))
        status = _IPOPT_STATUS.get(raw, "solver_error")
        info = SolveInfo(
            solver="ipopt",
            status=status,
            reason="" if status == "optimal" else f"IPOPT: {raw}",
            iterations=int(stats.get("iter_count", -1)),
            solve_time_s=solve_time,
            build_time_s=self.build_time_s,
            cost=float(sol["f"]),
            warm_started=solver is self._solver_warm,
        )
        return self._trajectory(params, terrain, np.array(sol["x"]).ravel(), sol, info)

    def _precheck(
        self, params: JumpParams, terrain: SigmoidTerrain, q0: FloatArray
    ) -> tuple[str, str] | None:
        if params.h_obs_m < -0.05:
            return "invalid_params", "h_obs_m below the ground: jumps down are not modelled"
        feet = np.array(self.kin.foot_pos(q0))
        dist = feet[0] - terrain.b_m - terrain.d * feet[1]
        if np.any(dist > -self.foot_radius_m - self.config.stance_edge_margin_m):
            return (
                "invalid_initial_state",
                f"a foot of the initial stance is within {self.config.stance_edge_margin_m} m "
                "of the edge (or past it)",
            )
        pts = np.array(self.kin.collision_points(q0))
        if np.any(pts[2] < terrain.height_m(pts[0], pts[1])):
            return "invalid_initial_state", "the initial stance intersects the step"
        return None

    def _parameter_vector(self, terrain: SigmoidTerrain, ref: JumpReference) -> FloatArray:
        return np.concatenate(
            [
                terrain.to_array(),
                [self.config.mu * self.config.friction_use],
                ref.com_m.ravel(),  # (N, 3) row-major = CasADi's column-major (3, N)
                ref.yaw_rad,
                ref.joints_rad.ravel(),
            ]
        )

    def _bounds(
        self, params: JumpParams, terrain: SigmoidTerrain, q0: FloatArray, v0: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        cfg = self.config
        lo, hi = self.layout.unpack(self._x_lb), self.layout.unpack(self._x_ub)
        rd0 = np.array(self.kin.com_vel(q0, v0)).ravel()
        feet0 = np.array(self.kin.foot_pos(q0)).T
        for b in (lo, hi):
            b.q[0], b.v[0], b.com_vel_mps[0] = q0, v0, rd0
            b.foot_pos_m[: cfg.n_takeoff] = feet0  # feet stay where they stand
            # Landing set: CoM over (d_f, 0), yaw psi_f, feet on the upper surface.
            b.com_pos_m[-1, :2] = (params.d_f_m, 0.0)
            b.q[-1, 5] = params.psi_f_rad
            b.foot_pos_m[-1, :, 2] = terrain.a_m + self.foot_radius_m
        # ... at a standing height, upright.
        lo.com_pos_m[-1, 2] = terrain.a_m + cfg.landing_com_height_min_m
        hi.com_pos_m[-1, 2] = terrain.a_m + cfg.landing_com_height_max_m
        lo.q[-1, 3:5] = -cfg.landing_tilt_max_rad
        hi.q[-1, 3:5] = cfg.landing_tilt_max_rad
        return self.layout.pack(lo), self.layout.pack(hi)

    def _trajectory(
        self, params: JumpParams, terrain: SigmoidTerrain, xs: FloatArray, sol: Any, info: SolveInfo
    ) -> JumpTrajectory:
        cfg = self.config
        N, n_to = cfg.n_knots, cfg.n_takeoff
        vals = self.layout.unpack(xs)
        t_fl = vals.flight_time_s
        dt = np.array([cfg.dt_takeoff_s] * (n_to - 1) + [t_fl / cfg.n_flight] * cfg.n_flight)
        t = np.concatenate([[0.0], np.cumsum(dt)])
        grf = np.zeros((N, 4, 3))
        grf[: n_to - 1] = vals.grf_bw * self.weight_n
        return JumpTrajectory.from_solution(
            robot=self.robot,
            kin=self.kin,
            params=params,
            terrain=terrain,
            mu=cfg.mu,
            t_s=t,
            n_takeoff=n_to,
            q=vals.q,
            v=vals.v,
            com_pos_m=vals.com_pos_m,
            com_vel_mps=vals.com_vel_mps,
            ang_mom=vals.ang_mom,
            foot_pos_m=vals.foot_pos_m,
            grf_n=grf,
            flight_time_s=t_fl,
            info=info,
            solution_x=xs,
            solution_lam_x=np.array(sol["lam_x"]).ravel(),
            solution_lam_g=np.array(sol["lam_g"]).ravel(),
        )
