"""The simulated robot: MuJoCo worlds of the Mini Cheetah on terrain made of boxes."""

from omnijump.geometry import Box
from omnijump.sim.jump_sim import JumpSimConfig, NoiseDraw, ProcessNoise, SimResult, simulate_jump
from omnijump.sim.scene import ContactParams, build_scene, jump_scene_boxes, scene_spec

__all__ = [
    "Box",
    "ContactParams",
    "JumpSimConfig",
    "NoiseDraw",
    "ProcessNoise",
    "SimResult",
    "build_scene",
    "jump_scene_boxes",
    "scene_spec",
    "simulate_jump",
]
