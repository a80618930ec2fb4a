"""Settings of the jump optimisation: discretisation, limits, margins and cost weights."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from omnijump.errors import InvalidInputError


@dataclass(frozen=True)
class JumpConfig:
    """Every number the jump optimisation uses beyond the robot model and the jump.

    Time: ``n_takeoff`` knots over the fixed ``takeoff_time_s`` (all feet on the ground,
    knot ``n_takeoff - 1`` is lift-off), then ``n_flight`` intervals of equal length over the
    flight time T_FL, a decision variable in ``flight_time_bounds_s``, ending at touchdown
    (``touchdown_index``); then ``n_landing`` intervals over the fixed ``landing_time_s`` with
    the feet where they touched; the last knot is rest (``n_landing == 0``: touchdown). (The
    paper's dt = T_FL / (N_FL - 1) over N_FL intervals makes the flight last N_FL / (N_FL - 1)
    T_FL; here the flight intervals add up to T_FL exactly.)
    """

    # 8 + 8 knots: as reliable as 10 + 10 and faster (`omnijump bench to --samples 25` with
    # and without `--n-takeoff 10 --n-flight 10`: median 0.43 s against 0.54 s, all optimal).
    n_takeoff: int = 8
    n_flight: int = 8
    takeoff_time_s: float = 0.25
    # Landing: n_landing intervals of equal length over landing_time_s after touchdown, the
    # feet fixed where they touched, ending at rest over (d_f, 0) with yaw psi_f.
    n_landing: int = 6
    landing_time_s: float = 0.30
    # The CoM at touchdown lies at most this far before the rest point along the jump (and
    # as far to either side): the region between them is what the terrain must hold clear
    # (robust J_T, docs/ROBUST.md).
    landing_travel_max_m: float = 0.15
    # Swing-leg retraction: each foot's horizontal speed at touchdown, so that it plants
    # instead of skating.
    touchdown_foot_speed_max_mps: float = 0.3
    # At rest: every base and joint rate, and the CoM velocity, within this.
    rest_speed_max_mps: float = 0.05
    # Every foot carries at least this share of the weight over the last landing interval:
    # a rest on two feet (the other two planted but unloaded) rolled over in simulation once
    # the plan's forces ended (the demo course's side-on landing).
    rest_min_foot_load_bw: float = 0.1
    flight_time_min_s: float = 0.12
    flight_time_max_s: float = 0.80

    # Ground contact: friction pyramid inscribed in the cone |f_t| <= mu f_n.
    mu: float = 0.6
    # Share of mu the plan may use. The rest is the tracking controller's: in simulation a
    # plan at the full mu slipped a foot (5 cm, and the jump was lost) as soon as feedback
    # added a tangential force to a lightly loaded foot.
    friction_use: float = 0.75
    max_normal_force_bw: float = 2.0  # per foot, in body weights

    # The jump stance (initial state when the caller gives none): feet under the hips.
    stance_trunk_height_m: float = 0.24
    stance_foot_dx_m: float = 0.0  # foot x relative to its hip, trunk frame

    # Landing set: CoM over (d_f, 0) with yaw psi_f, upright, feet on the landing surface.
    landing_tilt_max_rad: float = 0.10
    # CoM height above the landing surface at touchdown: legs extended enough to absorb.
    landing_com_height_min_m: float = 0.22
    landing_com_height_max_m: float = 0.36
    edge_margin_m: float = 0.04  # feet this far beyond the edge at touchdown
    # Take-off feet at least this far (beyond their radius) before the edge: a foot sphere
    # rolls about 2 cm forwards while its shank turns in the push, and in simulation a front
    # foot starting 2-4 cm from the step's face ran into it at lift-off and tripped the jump.
    stance_edge_margin_m: float = 0.03
    landing_joints_rad: tuple[float, float, float] = (0.0, -0.8, 1.6)
    flight_tilt_max_rad: float = 0.7

    # Clearance above the sigmoid terrain in flight (foot: beyond its sphere radius).
    foot_clearance_m: float = 0.01
    knee_clearance_m: float = 0.025
    trunk_clearance_m: float = 0.01
    # The clearance constraints use the sigmoid moved this far towards the take-off side: the
    # sigmoid rounds the step's corner (at gamma 80/m it is 8 % low 3 cm past the edge) and
    # is checked at the knots only, so without it planned feet cut 3-4 cm into the real box.
    clearance_edge_shift_m: float = 0.06
    clearance_midpoints: bool = True  # also check clearance half-way through flight intervals
    terrain_gamma_per_m: float = 80.0

    # Joint rates are kept below this fraction of the motors' no-load speed.
    joint_speed_fraction: float = 0.9
    # The take-off torques tau = -J^T f are quasi-static (massless legs). A share below 1
    # keeps part of the torque clamp and battery voltage for the legs' own acceleration and
    # the tracking controller's feedback; 1.0 is the clamp itself. To be calibrated against
    # the simulated robot (0.75 makes jumps from 0.5 m infeasible, at 1.8x the solve time).
    torque_limit_fraction: float = 1.0

    # Cost weights (dimensionless after scaling: m, rad, body weights).
    w_com: float = 10.0
    w_yaw: float = 5.0
    w_tilt: float = 5.0
    w_joint: float = 0.2
    w_joint_vel: float = 1e-3
    w_base_vel: float = 1e-3
    w_force: float = 0.5
    w_flight_time: float = 0.0

    # The NLP solver, both on the same stage-form problem (jump/stages.py): "ipopt" (MUMPS)
    # or "fatrop" (a Riccati recursion over the stages). IPOPT is the default because it is
    # the faster and the more reliable of the two on this problem, measured with `omnijump
    # bench to --solver ipopt,fatrop` (docs/BENCHMARKS.md: FATROP regularises the stages'
    # indefinite Hessians at every iteration, with the generic BLASFEO CasADi ships).
    solver: str = "ipopt"
    # A FATROP solve that ends short of optimal is solved again by IPOPT from the same start.
    fallback_to_ipopt: bool = True
    # The stage functions: "compiled" (C, built once and cached on disk; the virtual
    # machine with a warning where no compiler exists) or "interpreted" (CasADi's VM).
    evaluation: str = "compiled"

    # IPOPT. Measured with `omnijump bench to` (docs/BENCHMARKS.md): the monotone barrier
    # update needs fewer linear solves per iteration than the adaptive one for the same
    # optima, and the exact Hessian far fewer iterations than a limited-memory one.
    tol: float = 1e-6
    # The barrier parameter the interior point starts from: cold (the heuristic guess), from
    # a close primal guess (the learned warm start) and warm (a solved jump with its duals).
    # From the learned guess (before the landing phase), 1e-3 / 1e-4 / 1e-5 took 13 / 12 /
    # 12 iterations (p95 20 / 20 / 17) and 97 / 93 / 87 ms on the 32 solvable jumps of `bench
    # to --samples 50 --seed 11`, all optimal (one run, alternating per jump, 2026-12-15).
    # With the landing phase (issue 21) the shipped learned warm start, trained before it,
    # guesses the take-off and flight only and not closely any more: from it, 1e-5 / 1e-4 /
    # 1e-3 took a median of 24 / 23 / 20 iterations on the 11 solvable jumps of `bench to
    # --samples 12 --seed 11` (cold: 26; one run each, 2026-12-18 12:00 UTC). Back to 1e-5
    # once the warm start is retrained on the new problem (issue 24).
    mu_init: float = 1e-3
    guess_mu_init: float = 1e-3
    warm_mu_init: float = 1e-5
    # FATROP warm (a primal start only, jump/problem.py), on tests/test_jump_stages.py's
    # neighbouring jump with the landing phase: 1e-5 / 1e-4 / 1e-3 took 96 / 25 / 33
    # iterations against 55 cold; with the rest's minimum foot load, 1e-4 / 1e-3 / 1e-2 took
    # 39 / 22 / 23 against 32 cold (2026-12-18). 1e-3 is the one below cold in both.
    fatrop_warm_mu_init: float = 1e-3
    max_iter: int = 300
    linear_solver: str = "mumps"
    mu_strategy: str = "monotone"
    hessian_approximation: str = "exact"

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise InvalidInputError(f"config.{f.name}", value, "a finite number")
        # At most 100 knots a phase (8 + 8 by default): the problem's size grows with them,
        # and 10^5 of them built for minutes before any answer.
        if not (3 <= self.n_takeoff <= 100 and 3 <= self.n_flight <= 100):
            raise InvalidInputError(
                "config.n_takeoff/n_flight", (self.n_takeoff, self.n_flight), "3 to 100 each"
            )
        if not 0 <= self.n_landing <= 100:
            raise InvalidInputError("config.n_landing", self.n_landing, "0 (no landing) to 100")
        if self.landing_time_s <= 0:
            raise InvalidInputError("config.landing_time_s", self.landing_time_s, "> 0")
        for name in ("landing_travel_max_m", "touchdown_foot_speed_max_mps", "rest_speed_max_mps"):
            if getattr(self, name) <= 0:
                raise InvalidInputError(f"config.{name}", getattr(self, name), "> 0")
        if not 0.0 <= self.rest_min_foot_load_bw <= 0.25:
            raise InvalidInputError(
                "config.rest_min_foot_load_bw", self.rest_min_foot_load_bw, "a share in [0, 0.25]"
            )
        if not 0 < self.flight_time_min_s < self.flight_time_max_s:
            raise InvalidInputError(
                "config.flight_time_min_s/max_s",
                (self.flight_time_min_s, self.flight_time_max_s),
                "0 < min < max",
            )
        if not 0.1 <= self.mu <= 1.5:
            raise InvalidInputError("config.mu", self.mu, "a friction coefficient in [0.1, 1.5]")
        if self.solver not in ("fatrop", "ipopt"):
            raise InvalidInputError("config.solver", self.solver, "fatrop or ipopt")
        if self.evaluation not in ("compiled", "interpreted"):
            raise InvalidInputError("config.evaluation", self.evaluation, "compiled or interpreted")
        if self.mu_strategy not in ("monotone", "adaptive"):
            raise InvalidInputError("config.mu_strategy", self.mu_strategy, "monotone or adaptive")
        if self.hessian_approximation not in ("exact", "limited-memory"):
            raise InvalidInputError(
                "config.hessian_approximation",
                self.hessian_approximation,
                "exact or limited-memory",
            )
        if not 0.1 <= self.torque_limit_fraction <= 1.0:
            raise InvalidInputError(
                "config.torque_limit_fraction", self.torque_limit_fraction, "a share in [0.1, 1]"
            )
        if self.takeoff_time_s <= 0:
            raise InvalidInputError("config.takeoff_time_s", self.takeoff_time_s, "> 0")

    @property
    def n_knots(self) -> int:
        return self.n_takeoff + self.n_flight + self.n_landing

    @property
    def touchdown_index(self) -> int:
        return self.n_takeoff + self.n_flight - 1

    @property
    def dt_landing_s(self) -> float:
        return self.landing_time_s / self.n_landing if self.n_landing else float("nan")

    def interval_lengths_s(self, flight_time_s: float) -> np.ndarray:
        """The N - 1 intervals' lengths: take-off, flight (T_FL / n_flight), landing."""
        return np.array(
            [self.dt_takeoff_s] * (self.n_takeoff - 1)
            + [flight_time_s / self.n_flight] * self.n_flight
            + [self.dt_landing_s] * self.n_landing
        )

    @property
    def dt_takeoff_s(self) -> float:
        return self.takeoff_time_s / (self.n_takeoff - 1)
