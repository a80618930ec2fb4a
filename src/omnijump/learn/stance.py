"""Which jumps start from a valid stance: computed exactly, so the classifier need not learn it.

Of dataset v2's failures two thirds are ``invalid_initial_state``: the optimiser refuses the
jump before solving it, because a foot of the take-off stance is within the stance edge
margin of the edge (or past it) or the standing robot intersects the step
(`JumpProblem._precheck`). That is geometry, a function of (h_obs, d_i, psi_i) alone and
known exactly from the robot's stance; an RBF SVM only approximates its sharp boundary, and
its errors there cost accuracy everywhere the threshold is set. So the check is done here
exactly, vectorised: the stance is rigid, so its feet and collision points, taken once
relative to the CoM at yaw 0, are rotated by psi_i and placed at (-d_i, 0) for any number of
jumps at once. `tests/test_learn.py` checks it against the optimiser's own precheck.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.geometry import FloatArray


@dataclass(frozen=True)
class StanceCheck:
    """The take-off stance's feet and collision points relative to its CoM, at yaw 0."""

    feet_xy_m: FloatArray  # (4, 2)
    points_m: FloatArray  # (n, 3): x, y relative to the CoM, z above the take-off surface
    clearance_m: float  # foot radius + the stance edge margin
    gamma_per_m: float  # the optimiser's sigmoid terrain (its step's sharpness)

    def __post_init__(self) -> None:
        feet, pts = np.asarray(self.feet_xy_m), np.asarray(self.points_m)
        if feet.shape != (4, 2) or pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
            raise InvalidInputError(
                "stance check arrays", (feet.shape, pts.shape), "feet (4, 2) and points (n, 3)"
            )
        if not (np.isfinite(self.clearance_m) and self.clearance_m >= 0 and self.gamma_per_m > 0):
            raise InvalidInputError(
                "stance check", (self.clearance_m, self.gamma_per_m), "clearance >= 0, gamma > 0"
            )

    @classmethod
    def for_robot(cls, robot: Any = None, config: Any = None) -> StanceCheck:
        """The precheck of `omnijump.jump.JumpProblem` for ``robot`` (default: shipped) and
        ``config`` (default: the dataset's, `omnijump.dataset.dataset_config`)."""
        from omnijump.dataset import dataset_config
        from omnijump.jump.stance import stance_state
        from omnijump.robot import SymbolicKinematics, load_robot

        robot = robot if robot is not None else load_robot()
        config = config if config is not None else dataset_config()
        kin = SymbolicKinematics(robot, "euler")  # the layout JumpProblem's precheck uses
        # The stance `JumpProblem.initial_state` places, with its CoM at the origin, yaw 0.
        q0, _ = stance_state(kin, config, (0.0, 0.0), 0.0)
        feet = np.asarray(kin.foot_pos(q0), dtype=float)  # (3, 4)
        pts = np.asarray(kin.collision_points(q0), dtype=float)  # (3, n)
        return cls(
            feet_xy_m=feet[:2].T.copy(),
            points_m=pts.T.copy(),
            clearance_m=float(robot.foot_radius_m + config.stance_edge_margin_m),
            gamma_per_m=float(config.terrain_gamma_per_m),
        )

    def valid(self, params: FloatArray) -> np.ndarray:
        """Per parameter row (n, 5): does the optimiser accept its take-off stance?"""
        x = np.atleast_2d(np.asarray(params, dtype=float))
        h, d_i, psi_i = x[:, 0], x[:, 1], x[:, 2]
        c, s = np.cos(psi_i)[:, None], np.sin(psi_i)[:, None]
        feet_x = -d_i[:, None] + c * self.feet_xy_m[None, :, 0] - s * self.feet_xy_m[None, :, 1]
        feet_ok = np.all(feet_x <= -self.clearance_m, axis=1)
        px = -d_i[:, None] + c * self.points_m[None, :, 0] - s * self.points_m[None, :, 1]
        # The optimiser's step: the sigmoid of `SigmoidTerrain.canonical`, exponent clipped.
        ground = h[:, None] / (1.0 + np.exp(np.clip(-self.gamma_per_m * px, -60, 60)))
        points_ok = np.all(self.points_m[None, :, 2] >= ground, axis=1)
        return np.asarray(feet_ok & points_ok)

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {
            "stance_feet_xy_m": np.asarray(self.feet_xy_m, dtype=float),
            "stance_points_m": np.asarray(self.points_m, dtype=float),
            "stance_clearance_m": np.array(self.clearance_m),
            "stance_gamma_per_m": np.array(self.gamma_per_m),
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> StanceCheck:
        return cls(
            feet_xy_m=np.asarray(arrays["stance_feet_xy_m"], dtype=float),
            points_m=np.asarray(arrays["stance_points_m"], dtype=float),
            clearance_m=float(arrays["stance_clearance_m"]),
            gamma_per_m=float(arrays["stance_gamma_per_m"]),
        )
