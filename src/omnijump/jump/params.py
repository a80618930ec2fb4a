"""The paper's 5-D jump parameters (Fig. 3) and the canonical jump frame.

Canonical jump frame: the take-off ground at z = 0; the surface edge is the line x = 0
(along y); the landing surface is x > 0 at height ``h_obs_m`` (above the take-off ground for
a jump up, below it for a jump down, h_obs_m < 0). The CoM starts at (-d_i, 0) with yaw psi_i
relative to the edge normal (+x) and lands at (+d_f, 0) with yaw psi_f; its horizontal
velocity is along x.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass

import numpy as np

from omnijump.errors import InvalidInputError

PARAM_NAMES: tuple[str, ...] = ("h_obs_m", "d_i_m", "psi_i_rad", "d_f_m", "psi_f_rad")

# The documented space, sampled uniformly by the dataset. It covers forward jumps, lateral
# jumps (|psi| near pi/2 lies well inside +-2.0), rotational jumps with up to 100 deg and more
# of aerial yaw change, and heights from 0.30 m down to 0.30 m up (negative: the landing
# surface is the lower one, a jump down). The jumps plans need (a sideways take-off at
# psi_i = +-pi/2, a landing on a ledge barely deeper than the robot is wide, d_f ~ 0.15 m)
# are inside, not on the border.
PARAM_RANGES: dict[str, tuple[float, float]] = {
    "h_obs_m": (-0.30, 0.30),
    "d_i_m": (0.10, 0.60),
    "psi_i_rad": (-2.0, 2.0),
    "d_f_m": (0.10, 0.60),
    "psi_f_rad": (-2.2, 2.2),
}

# What a jump may be at all: beyond these bounds it is no jump of this robot (a quadruped
# 0.3 m tall at the hip and 9 kg, whose legs reach 0.4 m), and the optimiser would only
# spend its time on it or overflow (``--h-obs 1e308``). Inside them, the documented space
# and far beyond, the optimiser says whether a jump is feasible, as it always did.
# - heights: within +-2 m, more than six times the documented maximum and the robot's
#   standing height (the optimiser's answer at 1 m is already "infeasible");
# - distances: positive (the CoM starts before the edge and lands past it) and at most
#   3 m, five times the documented maximum and more than any leap of the robot;
# - yaws: within +-pi, every heading relative to the edge normal once.
PHYSICAL_BOUNDS: dict[str, tuple[float, float]] = {
    "h_obs_m": (-2.0, 2.0),
    "d_i_m": (0.0, 3.0),  # open at 0
    "psi_i_rad": (-math.pi, math.pi),
    "d_f_m": (0.0, 3.0),  # open at 0
    "psi_f_rad": (-math.pi, math.pi),
}

# The region the optimisation benchmark samples (where most jumps should be feasible).
CORE_REGION: dict[str, tuple[float, float]] = {
    "h_obs_m": (0.05, 0.25),
    "d_i_m": (0.20, 0.40),
    "psi_i_rad": (-1.0, 1.0),
    "d_f_m": (0.20, 0.40),
    "psi_f_rad": (-1.0, 1.0),
}


@dataclass(frozen=True)
class JumpParams:
    """One jump: height difference, take-off distance and yaw, landing distance and yaw."""

    h_obs_m: float
    d_i_m: float
    psi_i_rad: float
    d_f_m: float
    psi_f_rad: float

    def __post_init__(self) -> None:
        for name, value in zip(PARAM_NAMES, astuple(self), strict=True):
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise InvalidInputError(name, value, "a finite number")
            lo, hi = PHYSICAL_BOUNDS[name]
            doc_lo, doc_hi = PARAM_RANGES[name]
            if name.startswith("d_") and not 0.0 < value <= hi:
                expected = f"a positive distance up to {hi:g} m (documented {doc_lo}..{doc_hi})"
                raise InvalidInputError(name, value, expected)
            if not lo <= value <= hi:
                unit = "m" if name.endswith("_m") else "rad"
                expected = f"a value in [{lo:.4g}, {hi:.4g}] {unit} (documented {doc_lo}..{doc_hi})"
                raise InvalidInputError(name, value, expected)

    @classmethod
    def from_array(cls, values: np.typing.ArrayLike) -> JumpParams:
        arr = np.asarray(values, dtype=float).ravel()
        if arr.shape != (5,):
            raise InvalidInputError("params", arr.shape, "5 values " + ", ".join(PARAM_NAMES))
        return cls(*(float(v) for v in arr))

    def to_array(self) -> np.ndarray:
        return np.array(astuple(self), dtype=float)

    def mirrored(self) -> JumpParams:
        """The left-right mirror jump (the robot is symmetric about its sagittal plane)."""
        return JumpParams(self.h_obs_m, self.d_i_m, -self.psi_i_rad, self.d_f_m, -self.psi_f_rad)

    def in_range(self, ranges: dict[str, tuple[float, float]] = PARAM_RANGES) -> bool:
        return all(
            lo <= v <= hi for v, (lo, hi) in zip(astuple(self), ranges.values(), strict=True)
        )

    def check_in_range(self, ranges: dict[str, tuple[float, float]] = PARAM_RANGES) -> None:
        for name, value in zip(PARAM_NAMES, astuple(self), strict=True):
            lo, hi = ranges[name]
            if not lo <= value <= hi:
                raise InvalidInputError(name, value, f"a value in [{lo}, {hi}]")

    def to_dict(self) -> dict[str, float]:
        return dict(zip(PARAM_NAMES, astuple(self), strict=True))


REFERENCE_JUMPS: dict[str, JumpParams] = {
    "forward": JumpParams(0.20, 0.30, 0.0, 0.25, 0.0),
    "lateral": JumpParams(0.20, 0.20, 1.5708, 0.20, 1.5708),
    "rotational": JumpParams(0.22, 0.30, 0.0, 0.20, -1.48),
    "low": JumpParams(0.10, 0.25, 0.0, 0.20, 0.0),
    "twist": JumpParams(0.15, 0.30, -0.5, 0.25, 1.0),
    # Jumps down (issue 22): forward, sideways and turning, 0.10, 0.20 and 0.30 m down. The
    # forward ones land farther out than the jumps up, where the hind legs clear the
    # platform's rim as they come down.
    **{
        f"{kind}_down_{round(100 * drop)}": JumpParams(-drop, *rest)
        for drop in (0.10, 0.20, 0.30)
        for kind, rest in (
            ("forward", (0.30, 0.0, 0.35, 0.0)),
            ("lateral", (0.20, 1.5708, 0.20, 1.5708)),
            ("turning", (0.30, 0.0, 0.25, -1.48)),
        )
    },
}


def sample_uniform(
    rng: np.random.Generator, n: int, ranges: dict[str, tuple[float, float]] = PARAM_RANGES
) -> list[JumpParams]:
    lo = np.array([r[0] for r in ranges.values()])
    hi = np.array([r[1] for r in ranges.values()])
    return [JumpParams.from_array(x) for x in rng.uniform(lo, hi, size=(n, 5))]
