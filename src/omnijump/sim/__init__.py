"""The simulated robot: MuJoCo worlds of the Mini Cheetah on terrain made of boxes."""

from omnijump.geometry import Box
from omnijump.sim.jump_sim import JumpSimConfig, SimResult, simulate_jump
from omnijump.sim.perturbation import Perturbation, PerturbationDraw, draw_perturbation
from omnijump.sim.scene import (
    ContactConfig,
    build_scene,
    jump_scene_boxes,
    jump_scene_ground_m,
    scene_spec,
)

__all__ = [
    "Box",
    "ContactConfig",
    "JumpSimConfig",
    "Perturbation",
    "PerturbationDraw",
    "SimResult",
    "build_scene",
    "draw_perturbation",
    "jump_scene_boxes",
    "jump_scene_ground_m",
    "scene_spec",
    "simulate_jump",
]
