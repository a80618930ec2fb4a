"""The optimiser's terrain: a step approximated by a sigmoid (the paper's eq. 9).

z_g(x, y) = a / (1 + exp(-gamma (x - b - d y))): ``a`` the step height, ``b`` the edge
position along x, ``d`` its skew (the edge is the line x = b + d y) and ``gamma`` the
steepness, chosen by hand. In the canonical jump frame a = h_obs, b = 0, d = 0; a later
stage fits a, b, d to a height map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from omnijump.errors import InvalidInputError


@dataclass(frozen=True)
class SigmoidTerrain:
    a_m: float
    b_m: float = 0.0
    d: float = 0.0
    gamma_per_m: float = 80.0

    def __post_init__(self) -> None:
        for name in ("a_m", "b_m", "d", "gamma_per_m"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise InvalidInputError(f"terrain.{name}", value, "a finite number")
        if self.gamma_per_m <= 0:
            raise InvalidInputError("terrain.gamma_per_m", self.gamma_per_m, "a positive number")

    @classmethod
    def canonical(cls, h_obs_m: float, gamma_per_m: float = 80.0) -> SigmoidTerrain:
        return cls(a_m=h_obs_m, b_m=0.0, d=0.0, gamma_per_m=gamma_per_m)

    def height_m(self, x: Any, y: Any) -> Any:
        """z_g at (x, y): numpy arrays or floats."""
        s = np.clip(
            -self.gamma_per_m * (np.asarray(x) - self.b_m - self.d * np.asarray(y)), -60, 60
        )
        return self.a_m / (1.0 + np.exp(s))

    def to_array(self) -> np.ndarray:
        return np.array([self.a_m, self.b_m, self.d, self.gamma_per_m])


def sigmoid_height(p: Any, x: Any, y: Any) -> Any:
    """z_g for CasADi expressions; ``p`` = (a, b, d, gamma) as a CasADi vector."""
    return p[0] / (1.0 + ca.exp(-p[3] * (x - p[1] - p[2] * y)))
