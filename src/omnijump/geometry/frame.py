"""The jump frame: where a jump's canonical frame lies in the world.

The jump optimiser works in a canonical frame: origin on the edge, +x along the edge's normal
out of the take-off surface (so the landing surface lies at x > 0), +y along the edge, z up
from the take-off surface. A `JumpFrame` places that frame in the world (the crossing point,
the normal's yaw, the two surface heights), and maps between the two. The 5-D jump
parameters are coordinates in it: the take-off CoM stands at x = -d_i facing psi_i from the
normal, the landing CoM at x = +d_f facing psi_f.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.geometry.angles import rotate_xy, wrap_angle_rad
from omnijump.geometry.arrays import FloatArray
from omnijump.geometry.pose import PoseTuple


@dataclass(frozen=True)
class JumpFrame:
    """Crossing point (world x, y), yaw of the edge normal, take-off and landing heights."""

    origin_world_m: tuple[float, float]
    yaw_rad: float
    takeoff_height_m: float
    landing_height_m: float

    def __post_init__(self) -> None:
        values = (*self.origin_world_m, self.yaw_rad, self.takeoff_height_m)
        if len(self.origin_world_m) != 2 or not all(math.isfinite(v) for v in values):
            raise InvalidInputError("frame", self, "a finite origin (x, y), yaw and heights")
        if not math.isfinite(self.landing_height_m):
            raise InvalidInputError("frame.landing_height_m", self.landing_height_m, "a number")

    @classmethod
    def on_edge(
        cls,
        start_world_m: tuple[float, float],
        end_world_m: tuple[float, float],
        at: float,
        takeoff_height_m: float,
        landing_height_m: float,
        normal_world: tuple[float, float] | None = None,
    ) -> JumpFrame:
        """The frame of a crossing at fraction ``at`` of the edge from start to end.

        ``normal_world``: the edge's normal out of the take-off surface; by default the
        right-hand normal of the direction start -> end (the terrain's edge convention).
        """
        if not (math.isfinite(at) and 0.0 <= at <= 1.0):
            raise InvalidInputError("at", at, "a fraction of the edge in [0, 1]")
        (x0, y0), (x1, y1) = start_world_m, end_world_m
        if normal_world is None:
            length = math.hypot(x1 - x0, y1 - y0)
            if length < 1e-9:
                raise InvalidInputError("edge", (start_world_m, end_world_m), "two distinct points")
            normal_world = ((y1 - y0) / length, -(x1 - x0) / length)
        origin = (x0 + at * (x1 - x0), y0 + at * (y1 - y0))
        yaw = math.atan2(normal_world[1], normal_world[0])
        return cls(origin, yaw, takeoff_height_m, landing_height_m)

    # ------------------------------------------------------------------ the frame
    @property
    def h_obs_m(self) -> float:
        """Height of the landing surface above the take-off surface."""
        return self.landing_height_m - self.takeoff_height_m

    @property
    def normal_world(self) -> tuple[float, float]:
        """Unit vector of the frame's +x axis in the world (across the edge)."""
        return (math.cos(self.yaw_rad), math.sin(self.yaw_rad))

    def to_world_xy(self, xy: FloatArray) -> FloatArray:
        """Rows of frame (x, y) (n, 2) -> world (x, y)."""
        out = rotate_xy(xy, self.yaw_rad) + np.asarray(self.origin_world_m)
        return np.asarray(out, dtype=np.float64)

    def from_world_xy(self, xy: FloatArray) -> FloatArray:
        """Rows of world (x, y) (n, 2) -> frame (x, y)."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        p = np.atleast_2d(xy) - np.asarray(self.origin_world_m)
        return np.column_stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]])

    # ------------------------------------------------------------------ poses
    def pose_at(self, x_m: float, psi_rad: float) -> PoseTuple:
        """The world pose of a CoM at ``x_m`` along the normal (negative: before the edge)
        facing ``psi_rad`` from it."""
        c, s = self.normal_world
        cx, cy = self.origin_world_m
        return (cx + x_m * c, cy + x_m * s, self.yaw_rad + psi_rad)

    def takeoff_pose(self, d_i_m: float, psi_i_rad: float) -> PoseTuple:
        return self.pose_at(-d_i_m, psi_i_rad)

    def landing_pose(self, d_f_m: float, psi_f_rad: float) -> PoseTuple:
        return self.pose_at(d_f_m, psi_f_rad)

    def poses_world(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Take-off and landing CoM poses (n, 3: x, y, yaw) of parameter rows (n, 4:
        d_i, psi_i, d_f, psi_f)."""
        x = np.atleast_2d(x)
        cx, cy = self.origin_world_m
        c, s = self.normal_world
        d_i, psi_i, d_f, psi_f = x.T
        takeoff = np.column_stack([cx - d_i * c, cy - d_i * s, self.yaw_rad + psi_i])
        landing = np.column_stack([cx + d_f * c, cy + d_f * s, self.yaw_rad + psi_f])
        return takeoff, landing

    def from_world_pose(self, x_m: float, y_m: float, yaw_rad: float) -> tuple[float, float, float]:
        """A world pose in the frame: (distance along the normal, offset along the edge,
        yaw from the normal wrapped to [-pi, pi))."""
        (u, v) = self.from_world_xy(np.array([[x_m, y_m]]))[0]
        return float(u), float(v), wrap_angle_rad(yaw_rad - self.yaw_rad)

    def through(self, x_m: float, y_m: float) -> JumpFrame:
        """The same edge line and heights, its origin where the normal through (x, y) meets
        the edge: the crossing of a jump that starts at (x, y)."""
        c, s = self.normal_world
        d = (self.origin_world_m[0] - x_m) * c + (self.origin_world_m[1] - y_m) * s
        return replace(self, origin_world_m=(x_m + d * c, y_m + d * s))
