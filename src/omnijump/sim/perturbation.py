"""What a simulated run does not know, and one seeded draw of it.

`Perturbation` holds standard deviations; `draw_perturbation` turns them into a
`PerturbationDraw`, the offsets and scales a run actually applies. Both the simulation of one
jump (`omnijump.sim.simulate_jump`, a run of one jump) and a plan's execution
(`omnijump.execute.PlanExecutor`, a run of every jump of the plan) draw through it.

Not to be confused with `omnijump.robust.NoiseScale`: the sigmas that robust margins are
measured in, a metric, not something drawn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omnijump.errors import InvalidInputError, check_count, check_seed
from omnijump.geometry import FloatArray, PoseTuple

# Upper bounds of the standard deviations: beyond them a run studies a different robot
# (3 sigma of 0.2 m is a stride; of 0.3 a motor at a tenth of its strength).
_LIMITS: dict[str, float] = {
    "pos_x_m": 0.2,
    "pos_y_m": 0.2,
    "yaw_rad": 0.5,
    "vel_mps": math.inf,
    "friction_frac": 0.3,
    "motor_strength_frac": 0.3,
}


def clipped_normal(rng: np.random.Generator, sigma: float, n: int = 1) -> FloatArray:
    """``n`` Gaussian draws of standard deviation ``sigma`` clipped at 3 sigma: every draw of
    a perturbation is made this way, so a 3-sigma bound holds for all of them."""
    return np.asarray(sigma * np.clip(rng.standard_normal(n), -3.0, 3.0), dtype=np.float64)


@dataclass(frozen=True)
class Perturbation:
    """Standard deviations of the perturbations of a run, and the seed of their draw.

    Each take-off: ``pos_x_m`` / ``pos_y_m``, where the robot really stands against where
    the plan has it, along x and y of the frame the run is given in (for `simulate_jump`
    the canonical jump frame: x along the jump line, y across it; for a plan's execution
    the world); ``yaw_rad`` likewise for its heading; ``vel_mps``, each component of the
    initial base velocity (the body swaying over planted feet).
    The whole run: ``friction_frac``, relative change of the ground's friction coefficient;
    ``motor_strength_frac``, relative change of each motor's delivered torque.
    """

    pos_x_m: float = 0.0
    pos_y_m: float = 0.0
    yaw_rad: float = 0.0
    vel_mps: float = 0.0
    friction_frac: float = 0.0
    motor_strength_frac: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name, limit in _LIMITS.items():
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and 0.0 <= v <= limit):
                bound = "" if math.isinf(limit) else f" and <= {limit}"
                expected = f"a finite standard deviation >= 0{bound}"
                raise InvalidInputError(f"perturbation.{name}", v, expected)
        check_seed(self.seed, "perturbation.seed")

    @classmethod
    def typical(cls, seed: int = 0) -> Perturbation:
        """The scale the robustness studies use: 3 cm, 5 deg, 0.1 m/s, 10 % friction, 5 % motors."""
        return cls(0.03, 0.03, math.radians(5.0), 0.1, 0.1, 0.05, seed)

    @property
    def is_zero(self) -> bool:
        """Whether every standard deviation is zero (a draw changes nothing)."""
        return not any(getattr(self, name) for name in _LIMITS)


@dataclass(frozen=True)
class PerturbationDraw:
    """One draw of a `Perturbation`: the offsets and scales a run applies.

    ``pos_x_m``, ``pos_y_m``, ``yaw_rad``: one per jump; ``vel_mps``: one (vx, vy, vz) per
    jump, or none when the run does not perturb the initial velocity. ``friction_scale``
    multiplies the ground's friction, ``motor_scale`` each motor's torque, for the whole run.
    """

    pos_x_m: tuple[float, ...] = (0.0,)
    pos_y_m: tuple[float, ...] = (0.0,)
    yaw_rad: tuple[float, ...] = (0.0,)
    vel_mps: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),)
    friction_scale: float = 1.0
    motor_scale: tuple[float, ...] = (1.0,) * 12

    @classmethod
    def none(cls, n_jumps: int = 1, *, velocity: bool = True) -> PerturbationDraw:
        """The draw that perturbs nothing (exact zeros and ones)."""
        zeros = (0.0,) * n_jumps
        vel = ((0.0, 0.0, 0.0),) * (n_jumps if velocity else 0)
        return cls(zeros, zeros, zeros, vel)

    def takeoff_offset(self, jump: int) -> PoseTuple:
        """(dx, dy, dyaw) of take-off ``jump`` (0-based)."""
        return (self.pos_x_m[jump], self.pos_y_m[jump], self.yaw_rad[jump])


def draw_perturbation(
    perturbation: Perturbation, n_jumps: int = 1, *, velocity: bool = True
) -> PerturbationDraw:
    """Draw ``perturbation`` for a run of ``n_jumps`` from ``numpy.random.default_rng(seed)``.

    The stream is fixed, so a seed gives the same run: x of every take-off, then y, then yaw,
    then (with ``velocity``) the initial velocities (3 per take-off), then the run's friction
    and its 12 motors. ``velocity=False`` leaves the velocities out of the stream: a plan's
    execution stands the robot before each take-off, so it has no sway to perturb.
    """
    check_count("n_jumps", n_jumps, 0)
    if not velocity and perturbation.vel_mps > 0.0:
        raise InvalidInputError(
            "perturbation.vel_mps", perturbation.vel_mps, "0 for a run without velocity draws"
        )
    rng = np.random.default_rng(perturbation.seed)

    def gauss(sigma: float, n: int) -> tuple[float, ...]:
        return tuple(float(x) for x in clipped_normal(rng, sigma, n))

    pos_x = gauss(perturbation.pos_x_m, n_jumps)
    pos_y = gauss(perturbation.pos_y_m, n_jumps)
    yaw = gauss(perturbation.yaw_rad, n_jumps)
    vel: tuple[tuple[float, float, float], ...] = ()
    if velocity:
        flat = gauss(perturbation.vel_mps, 3 * n_jumps)
        vel = tuple((flat[3 * k], flat[3 * k + 1], flat[3 * k + 2]) for k in range(n_jumps))
    friction = 1.0 + gauss(perturbation.friction_frac, 1)[0]
    motors = tuple(1.0 + x for x in gauss(perturbation.motor_strength_frac, 12))
    return PerturbationDraw(pos_x, pos_y, yaw, vel, friction, motors)
