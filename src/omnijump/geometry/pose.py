"""Planar poses: where the robot's CoM stands and which way it faces (world frame)."""

from __future__ import annotations

from dataclasses import dataclass

# A pose as plain numbers (x_m, y_m, yaw_rad): the form plans and waypoints keep.
PoseTuple = tuple[float, float, float]


@dataclass(frozen=True)
class Pose2:
    """A planar pose in the world frame: CoM position and heading (yaw about z)."""

    x_m: float
    y_m: float
    yaw_rad: float = 0.0
