"""MuJoCo worlds: the robot's MJCF plus a ground plane and solid boxes (adapter over MjSpec).

Terrain geoms are named ``floor`` and ``box_<i>``. Contact: the robot's geoms carry the low
end of the friction range (0.5) and MuJoCo takes the larger of two geoms' values, so the
terrain's friction (``ContactConfig.friction``, nominal 0.5 to 0.7) is the one that acts.
The ground is stiff: a contact time constant of 5 ms (MuJoCo's default is 20 ms) at the
MJCF's 1 ms time step, critically damped.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from omnijump.errors import InvalidInputError, finite_numbers
from omnijump.geometry import Box
from omnijump.robot.model import Robot


@dataclass(frozen=True)
class ContactConfig:
    """Terrain contact: friction coefficient and MuJoCo's solref (time constant, damping)."""

    friction: float = 0.6
    timeconst_s: float = 0.005
    dampratio: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.friction) and 0.1 <= self.friction <= 1.5):
            raise InvalidInputError(
                "contact.friction", self.friction, "a coefficient in [0.1, 1.5]"
            )
        if not (math.isfinite(self.timeconst_s) and self.timeconst_s >= 0.002):
            # MuJoCo needs at least two time steps (1 ms) to resolve a contact stably.
            raise InvalidInputError("contact.timeconst_s", self.timeconst_s, "at least 0.002 s")
        if not (math.isfinite(self.dampratio) and self.dampratio > 0):
            raise InvalidInputError("contact.dampratio", self.dampratio, "a positive number")


def jump_scene_boxes(h_obs_m: float, depth_m: float = 3.0, width_m: float = 4.0) -> list[Box]:
    """The canonical jump frame's solid (take-off ground at z = 0, the edge the line x = 0),
    as boxes over the scene's ground at ``jump_scene_ground_m(h_obs_m)``: a jump up stands on
    the ground and lands on a box whose face is the edge, top at ``h_obs_m``; a jump down
    (``h_obs_m`` < 0) stands on a box ending at the edge, top at z = 0, and lands on the
    ground below it."""
    if not math.isfinite(h_obs_m):
        raise InvalidInputError("h_obs_m", h_obs_m, "a finite height")
    if h_obs_m == 0:
        return []
    side = 1.0 if h_obs_m > 0 else -1.0
    height = abs(h_obs_m)
    return [Box((side * 0.5 * depth_m, 0.0, 0.5 * height), (depth_m, width_m, height))]


def jump_scene_ground_m(h_obs_m: float) -> float:
    """The height of the ground plane of ``jump_scene_boxes``: 0, or the lower surface of a
    jump down."""
    return min(float(h_obs_m), 0.0)


def scene_spec(
    robot: Robot,
    boxes: Sequence[Box] = (),
    *,
    ground_height_m: float = 0.0,
    contact: ContactConfig | None = None,
) -> mujoco.MjSpec:
    """The world as an editable MjSpec (add visuals or sensors, then ``compile()``)."""
    contact = contact if contact is not None else ContactConfig()
    finite_numbers("ground_height_m", (ground_height_m,), 1)
    spec = mujoco.MjSpec.from_file(str(robot.mjcf_path))
    friction = [contact.friction, 0.005, 0.0001]
    solref = [contact.timeconst_s, contact.dampratio]
    floor = spec.worldbody.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [20.0, 20.0, 0.1]
    floor.pos = [0.0, 0.0, ground_height_m]
    floor.friction = friction
    floor.solref = solref
    floor.rgba = [0.78, 0.80, 0.83, 1.0]
    for i, box in enumerate(boxes):
        geom = spec.worldbody.add_geom()
        geom.name = f"box_{i}"
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = [0.5 * s for s in box.size_m]
        geom.pos = [box.center_m[0], box.center_m[1], box.center_m[2] + ground_height_m]
        half = 0.5 * box.yaw_rad
        geom.quat = [math.cos(half), 0.0, 0.0, math.sin(half)]
        geom.friction = friction
        geom.solref = solref
        geom.rgba = [0.55, 0.45, 0.35, 1.0]
    return spec


def build_scene(
    robot: Robot,
    boxes: Sequence[Box] = (),
    *,
    ground_height_m: float = 0.0,
    contact: ContactConfig | None = None,
) -> mujoco.MjModel:
    """Compile the robot with a ground plane and ``boxes`` into a MuJoCo model."""
    return scene_spec(robot, boxes, ground_height_m=ground_height_m, contact=contact).compile()


def terrain_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the terrain geoms (floor and boxes) of a scene built here."""
    names = [model.geom(i).name for i in range(model.ngeom)]
    return np.array([i for i, n in enumerate(names) if n == "floor" or n.startswith("box_")])
