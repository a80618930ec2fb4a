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
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.geometry import FloatArray
from omnijump.jump.compiled import stage_evaluation
from omnijump.jump.config import JumpConfig
from omnijump.jump.layout import NQ, NV, DecisionLayout, DecisionValues, StageLayout
from omnijump.jump.nlp import assemble
from omnijump.jump.params import JumpParams
from omnijump.jump.reference import JumpReference, build_reference, initial_guess
from omnijump.jump.stages import StageBuilder, StageKind
from omnijump.jump.stance import stance_state
from omnijump.jump.terrain import SigmoidTerrain
from omnijump.jump.trajectory import JumpTrajectory, SolveInfo
from omnijump.robot import Robot, SymbolicKinematics, load_robot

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


SOLVERS = ("fatrop", "ipopt")
_FATROP_STATUS = {
    "Maximum_Iterations_Exceeded": "max_iterations",
    "Infeasible_Problem_Detected": "infeasible",
}


class JumpProblem:
    """The jump optimisation for one robot and configuration. Build once, then ``solve``."""

    def __init__(self, robot: Robot | None = None, config: JumpConfig | None = None) -> None:
        t0 = time.perf_counter()
        self.robot = robot if robot is not None else load_robot()
        self.config = config if config is not None else JumpConfig()
        self.kin = SymbolicKinematics(self.robot, "euler")
        knots = (self.config.n_takeoff, self.config.n_flight, self.config.n_landing)
        self.layout = DecisionLayout(*knots)
        self.stages = StageLayout(*knots)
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
        """The size of the decision values' vector (``DecisionLayout``: warm starts, files)."""
        return self.layout.size

    @property
    def n_decision_to_touchdown(self) -> int:
        """The decision values' vector up to touchdown: what a guess may hold (the landing is
        then completed by the heuristic, ``solve``)."""
        return self.layout.n_to_touchdown

    @property
    def n_variables(self) -> int:
        """The size of the solver's own (stage-form) vector."""
        return self.stages.size

    @property
    def n_constraints(self) -> int:
        """The constraint rows of a jump up (a jump down has its legs' rows besides)."""
        return int(self._nlps[False].g_lb.size)

    @property
    def n_constraints_down(self) -> int:
        return int(self._nlps[True].g_lb.size)

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        cfg = self.config
        # Two NLPs on the same variables: a jump down's also keeps its legs clear of the
        # platform's rim along their length (StageKind.shank_clearance). Their stage
        # functions are compiled together, once.
        kinds = {
            down: [StageKind.of(cfg, k, down=down) for k in range(cfg.n_knots)]
            for down in (False, True)
        }
        builder = StageBuilder(self.robot, self.kin, cfg)
        unique = dict.fromkeys(kinds[False] + kinds[True])
        fns = {kind: builder.build(kind) for kind in unique}
        self.evaluation = stage_evaluation(cfg, [f for fn in fns.values() for f in fn.functions])
        self._nlps = {
            down: assemble(self.stages, kinds[down], fns, self.evaluation.implementation)
            for down in (False, True)
        }
        self._x_lb, self._x_ub = self._fixed_bounds()
        self._nx = self.stages.size
        # feet(q) of every knot at once (the stage form does not store them).
        self._feet_rows = self.kin.foot_pos.map(cfg.n_knots)
        self._solvers: dict[tuple[str, str, bool], Any] = {}
        self._last: tuple[str, dict[str, Any], float] | None = None

    def _fixed_bounds(self) -> tuple[FloatArray, FloatArray]:
        """The bounds of the stage vector that hold for every jump.

        Each finite bound is an inequality row of its stage for FATROP (dense in the stage's
        variables), so none is given twice or where other constraints imply it: the
        velocities are bounded where they are chosen (v_{k+1} in u_k; v_0 is fixed), the
        flight time on the first stage (the others equal it by linear constraints), and the
        forces by f_z <= max only where the friction pyramid implies the rest (f_z >= 0 and
        |f_x|, |f_y| <= f_z mu / sqrt(2) <= max).
        """
        cfg, robot = self.config, self.robot
        joint_lo, joint_hi = robot.joint_range_rad.T
        speed_max = np.tile(robot.motor.no_load_speed_rad_s, 4) * cfg.joint_speed_fraction
        tilt = cfg.flight_tilt_max_rad
        v_lo = np.concatenate([[-10.0] * 3, [-20.0] * 3, -speed_max])
        lim = cfg.max_normal_force_bw
        slope = cfg.mu * cfg.friction_use / math.sqrt(2.0)
        side = np.inf if slope <= 1.0 else lim
        bounds: dict[str, tuple[Any, Any]] = {
            "q": (
                np.concatenate([[-np.inf] * 3, [-tilt, -tilt, -np.inf], joint_lo]),
                np.concatenate([[np.inf] * 3, [tilt, tilt, np.inf], joint_hi]),
            ),
            "v_next": (v_lo, -v_lo),
            "grf_bw": (np.tile([-side, -side, -np.inf], 4), np.tile([side, side, lim], 4)),
        }
        lb = np.full(self.stages.size, -np.inf)
        ub = np.full(self.stages.size, np.inf)
        for e in self.stages.entries:
            lo, hi = bounds.get(e.field, (-np.inf, np.inf))
            if e.field == "flight_time_s" and e.stage == 0:
                lo, hi = cfg.flight_time_min_s, cfg.flight_time_max_s
            lb[e.start : e.stop] = lo
            ub[e.start : e.stop] = hi
        return lb, ub

    def _ipopt_options(self, start: str) -> dict[str, Any]:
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
            # MUMPS without its scaling and permutation pass: the variables are scaled by
            # hand (m, rad, body weights) and the step's factorisation takes ~25 % less time
            # for the same iterates (`omnijump bench to`, docs/BENCHMARKS.md).
            "mumps_permuting_scaling": 0,
            "mumps_scaling": 0,
        }
        if cfg.mu_strategy == "monotone":
            ipopt["mu_init"] = cfg.guess_mu_init if start == "guess" else cfg.mu_init
        if start == "warm":
            ipopt |= {
                "warm_start_init_point": "yes",
                "warm_start_bound_push": 1e-6,
                "warm_start_mult_bound_push": 1e-6,
                "warm_start_slack_bound_push": 1e-6,
                "mu_init": cfg.warm_mu_init,
            }
        return {"ipopt": ipopt, "print_time": False, "error_on_fail": False}

    def _fatrop_options(self, start: str, down: bool) -> dict[str, Any]:
        cfg = self.config
        fatrop: dict[str, Any] = {"print_level": 0, "tol": cfg.tol, "max_iter": cfg.max_iter}
        # FATROP (as CasADi ships it) starts from a primal guess only and computes its own
        # multipliers: a warm start is a close primal point with a small barrier parameter,
        # and the point is not pushed away from the bounds it sits on.
        if start == "warm":
            fatrop |= {"mu_init": cfg.fatrop_warm_mu_init, "bound_push": 1e-6, "bound_frac": 1e-6}
        else:
            fatrop |= {"mu_init": cfg.guess_mu_init if start == "guess" else cfg.mu_init}
        return {
            "fatrop": fatrop,
            "structure_detection": "auto",
            "equality": self._nlps[down].equality,
            "calc_lam_p": False,
            "print_time": False,
            "error_on_fail": False,
        }

    def _solver(self, backend: str, start: str, down: bool) -> Any:
        """The nlpsol of ``backend`` for a ``start``: "cold" (the heuristic guess), "guess"
        (a close primal guess, e.g. the learned one) or "warm" (a solved trajectory); of the
        jumps down's NLP where ``down``."""
        key = (backend, start, down)
        if key not in self._solvers:
            opts = (
                self._fatrop_options(start, down)
                if backend == "fatrop"
                else self._ipopt_options(start)
            )
            nlp = self._nlps[down]
            opts["cache"] = nlp.functions[backend]
            self._solvers[key] = ca.nlpsol(f"jump_{backend}", backend, nlp.nlp, opts)
        return self._solvers[key]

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
        solver: str | None = None,
    ) -> JumpTrajectory:
        """Optimise one jump. Never raises for an infeasible jump: see ``result.status``.

        ``warm_start``: a solved trajectory of this problem (its decision values and the
        solver's multipliers). ``initial_guess_x``: a guess of the decision values
        (``DecisionLayout``'s vector, e.g. a learned warm start, see ``omnijump.learn``) in
        place of the heuristic one. ``solver``: "fatrop" or "ipopt" (default: the config's).
        """
        cfg = self.config
        backend = solver if solver is not None else cfg.solver
        if backend not in SOLVERS:
            raise InvalidInputError("solver", backend, " or ".join(SOLVERS))
        terrain = terrain or SigmoidTerrain.canonical(params.h_obs_m, cfg.terrain_gamma_per_m)
        q0, v0 = initial_state if initial_state is not None else self.initial_state(params)
        q0 = np.asarray(q0, dtype=float)
        v0 = np.asarray(v0, dtype=float)
        if q0.shape != (NQ,) or v0.shape != (NV,):
            raise InvalidInputError("initial_state", (q0.shape, v0.shape), f"({NQ},), ({NV},)")
        ref = build_reference(cfg, self.kin, self.landing_com_height_m, params, q0, terrain)
        p = self._parameter_vector(terrain, ref, q0)
        lbx, ubx = self._bounds(params, terrain, q0, v0)

        pre = self._precheck(params, terrain, q0)
        if pre is not None:
            return JumpTrajectory.failed(params, terrain, cfg.mu, pre[0], pre[1], self.build_time_s)

        down = terrain.a_m < 0
        nlp = self._nlps[down]
        warm = self._warm_values(warm_start, int(nlp.g_lb.size))
        args: dict[str, Any]
        if warm is not None:
            args = warm
        elif initial_guess_x is not None:
            guess = np.asarray(initial_guess_x, dtype=float).ravel()
            sizes = {self.layout.size, self.layout.n_to_touchdown}
            if guess.size not in sizes or not np.all(np.isfinite(guess)):
                raise InvalidInputError(
                    "initial_guess_x",
                    guess.shape,
                    f"{self.layout.size} finite numbers (this problem), or the "
                    f"{self.layout.n_to_touchdown} up to touchdown",
                )
            if guess.size != self.layout.size:
                guess = self._landing_completed(guess, initial_guess(cfg, self.kin, ref, q0, v0))
            args = {"x0": np.clip(self.stages.pack(self.layout.unpack(guess)), lbx, ubx)}
        else:
            guess_values = initial_guess(cfg, self.kin, ref, q0, v0)
            args = {"x0": np.clip(self.stages.pack(guess_values), lbx, ubx)}
        if "x0" in args:
            args["x0"] = np.clip(args["x0"], lbx, ubx)
        bounds = {"p": p, "lbx": lbx, "ubx": ubx, "lbg": nlp.g_lb, "ubg": nlp.g_ub}
        start = "warm" if warm is not None else ("guess" if initial_guess_x is not None else "cold")
        sol, info = self._run(backend, start, down, bounds, args)
        if backend == "fatrop" and info.status != "optimal" and cfg.fallback_to_ipopt:
            first = info
            sol, info = self._run(
                "ipopt", "guess" if start != "cold" else "cold", down, bounds, {"x0": args["x0"]}
            )
            info = replace(
                info,
                solver="fatrop+ipopt",
                iterations=first.iterations + info.iterations,
                solve_time_s=first.solve_time_s + info.solve_time_s,
                reason=info.reason or f"IPOPT after {first.reason}",
            )
        return self._trajectory(params, terrain, np.array(sol["x"]).ravel(), sol, info)

    def _run(
        self, backend: str, start: str, down: bool, bounds: dict[str, Any], x0: dict[str, Any]
    ) -> tuple[dict[str, Any], SolveInfo]:
        nlpsol = self._solver(backend, start, down)
        t0 = time.perf_counter()
        sol = nlpsol(**bounds, **x0)
        solve_time = time.perf_counter() - t0
        stats = nlpsol.stats()
        raw = str(stats.get("return_status", "unknown"))
        status = _status(backend, raw, bool(stats.get("success", False)))
        self._last = (backend, stats, solve_time)
        info = SolveInfo(
            solver=backend,
            status=status,
            reason="" if status == "optimal" else f"{backend.upper()}: {raw}",
            iterations=int(stats.get("iter_count", -1)),
            solve_time_s=solve_time,
            build_time_s=self.build_time_s,
            cost=float(sol["f"]),
            warm_started=start == "warm",
        )
        return sol, info

    def last_timing(self) -> SolveTiming:
        """Where the last solve's time went: evaluating functions, and the solver's own work
        (for FATROP the search direction, its Riccati recursion, apart)."""
        if self._last is None:
            raise InvalidInputError("timing", None, "a solve before asking for its timing")
        backend, stats, total = self._last
        evals = sum(float(v) for k, v in stats.items() if k.startswith("t_wall_nlp_"))
        direction = float(stats.get("fatrop", {}).get("compute_sd_time", float("nan")))
        return SolveTiming(
            solver=backend,
            total_s=total,
            evaluation_s=evals,
            search_direction_s=direction,
            iterations=int(stats.get("iter_count", 0)),
        )

    def _landing_completed(self, to_touchdown: FloatArray, heuristic: DecisionValues) -> FloatArray:
        """A guess up to touchdown (e.g. a learned warm start trained before the landing
        phase) completed by the heuristic landing, moved to start where the guess touches."""
        full = self.layout.pack(heuristic)
        full[: to_touchdown.size] = to_touchdown
        vals = self.layout.unpack(full)
        td = self.config.touchdown_index
        shift = vals.com_pos_m[td] - heuristic.com_pos_m[td]
        vals.com_pos_m[td + 1 :] += shift
        vals.q[td + 1 :, :3] += shift
        vals.foot_pos_m[td + 1 :] += shift
        return self.layout.pack(vals)

    def _warm_values(self, warm_start: JumpTrajectory | None, ng: int) -> dict[str, Any] | None:
        """The solver's start from a solved trajectory of this problem, or None (``ng``: the
        rows of the NLP it starts; the multipliers of the other's do not fit)."""
        if warm_start is None or warm_start.solution_x is None:
            return None
        if warm_start.solution_x.size != self.layout.size:
            return None
        x0 = self.stages.pack(self.layout.unpack(warm_start.solution_x))
        out: dict[str, Any] = {"x0": x0}
        lam_x, lam_g = warm_start.solution_lam_x, warm_start.solution_lam_g
        if lam_x is not None and lam_g is not None and lam_x.size == self._nx and lam_g.size == ng:
            out |= {"lam_x0": lam_x, "lam_g0": lam_g}
        return out

    def _precheck(
        self, params: JumpParams, terrain: SigmoidTerrain, q0: FloatArray
    ) -> tuple[str, str] | None:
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

    def _parameter_vector(
        self, terrain: SigmoidTerrain, ref: JumpReference, q0: FloatArray
    ) -> FloatArray:
        return np.concatenate(
            [
                terrain.to_array(),
                [self.config.mu * self.config.friction_use],
                ref.com_m.ravel(),  # (N, 3) row-major = CasADi's column-major (3, N)
                ref.yaw_rad,
                ref.joints_rad.ravel(),
                np.array(self.kin.foot_pos(q0)).ravel(order="F"),  # (3, 4) column-major
            ]
        )

    def _bounds(
        self, params: JumpParams, terrain: SigmoidTerrain, q0: FloatArray, v0: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        cfg = self.config
        no_feet = np.zeros((cfg.n_knots, 4, 3))  # the stage form has no foot variables
        lo = self.stages.unpack(self._x_lb, no_feet)
        hi = self.stages.unpack(self._x_ub, no_feet)
        rd0 = np.array(self.kin.com_vel(q0, v0)).ravel()
        for b in (lo, hi):
            b.q[0], b.v[0], b.com_vel_mps[0] = q0, v0, rd0
            # Landing set (rest, or touchdown without a landing phase): CoM over (d_f, 0),
            # yaw psi_f (feet on the surface: constraints of the touchdown stage).
            b.com_pos_m[-1, :2] = (params.d_f_m, 0.0)
            b.q[-1, 5] = params.psi_f_rad
        # ... at a standing height, upright.
        lo.com_pos_m[-1, 2] = terrain.a_m + cfg.landing_com_height_min_m
        hi.com_pos_m[-1, 2] = terrain.a_m + cfg.landing_com_height_max_m
        lo.q[-1, 3:5] = -cfg.landing_tilt_max_rad
        hi.q[-1, 3:5] = cfg.landing_tilt_max_rad
        if cfg.n_landing:
            # Touchdown at most landing_travel_max_m before the rest point along the jump
            # and to either side: what the terrain must hold between them (robust J_T).
            td, travel = cfg.touchdown_index, cfg.landing_travel_max_m
            lo.com_pos_m[td, :2] = (params.d_f_m - travel, -travel)
            hi.com_pos_m[td, :2] = (params.d_f_m, travel)
            # At rest: the last interval's velocities (v_N-1, bounded where chosen) and the
            # CoM's. (v of the last stage equals it by the step constraint.)
            rest = cfg.rest_speed_max_mps
            lo.v[-1], hi.v[-1] = -rest, rest
            lo.com_vel_mps[-1], hi.com_vel_mps[-1] = -rest, rest
            lo.grf_bw[-1, :, 2] = cfg.rest_min_foot_load_bw  # the interval ending at rest
        return self.stages.pack(lo), self.stages.pack(hi)

    def _trajectory(
        self, params: JumpParams, terrain: SigmoidTerrain, xs: FloatArray, sol: Any, info: SolveInfo
    ) -> JumpTrajectory:
        """The trajectory of the solver's stage vector ``xs``."""
        cfg = self.config
        N, n_to = cfg.n_knots, cfg.n_takeoff
        q = np.array([xs[e.start : e.stop] for e in self.stages.entries if e.field == "q"])
        feet = np.array(self._feet_rows(q.T)).T.reshape(N, 4, 3)
        vals = self.stages.unpack(xs, feet)
        t_fl = vals.flight_time_s
        t = np.concatenate([[0.0], np.cumsum(cfg.interval_lengths_s(t_fl))])
        grf = np.zeros((N, 4, 3))
        grf[list(self.stages.force_intervals)] = vals.grf_bw * self.weight_n
        return JumpTrajectory.from_solution(
            robot=self.robot,
            kin=self.kin,
            params=params,
            terrain=terrain,
            mu=cfg.mu,
            t_s=t,
            n_takeoff=n_to,
            n_landing=cfg.n_landing,
            q=vals.q,
            v=vals.v,
            com_pos_m=vals.com_pos_m,
            com_vel_mps=vals.com_vel_mps,
            ang_mom=vals.ang_mom,
            foot_pos_m=vals.foot_pos_m,
            grf_n=grf,
            flight_time_s=t_fl,
            info=info,
            solution_x=self.layout.pack(vals),
            solution_lam_x=np.array(sol["lam_x"]).ravel(),
            solution_lam_g=np.array(sol["lam_g"]).ravel(),
        )


@dataclass(frozen=True)
class SolveTiming:
    """One solve's time by where it went."""

    solver: str
    total_s: float
    evaluation_s: float  # the NLP's functions (objective, constraints, derivatives)
    search_direction_s: float  # FATROP's linear algebra (NaN for IPOPT: not reported)
    iterations: int

    @property
    def solver_s(self) -> float:
        """Everything but evaluating functions: linear algebra, line search, bookkeeping."""
        return self.total_s - self.evaluation_s


def _status(backend: str, raw: str, success: bool) -> str:
    """The solver's return status in omnijump's words."""
    if backend == "ipopt":
        return _IPOPT_STATUS.get(raw, "solver_error")
    if success:
        return "optimal"
    return _FATROP_STATUS.get(raw, "solver_error")
