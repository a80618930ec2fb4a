"""Solid boxes: what scenes are made of, for the simulator, the terrain and the pictures."""

from __future__ import annotations

from dataclasses import dataclass

from omnijump.errors import InvalidInputError, finite_numbers


@dataclass(frozen=True)
class Box:
    """A solid box: centre, full extents along its own axes, yaw about z (world frame)."""

    center_m: tuple[float, float, float]
    size_m: tuple[float, float, float]
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", finite_numbers("box.center_m", self.center_m, 3))
        object.__setattr__(self, "size_m", finite_numbers("box.size_m", self.size_m, 3))
        if min(self.size_m) <= 0:
            raise InvalidInputError("box.size_m", self.size_m, "three positive extents")
        finite_numbers("box.yaw_rad", (self.yaw_rad,), 1)

    @property
    def top_m(self) -> float:
        return self.center_m[2] + 0.5 * self.size_m[2]
