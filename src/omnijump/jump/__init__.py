"""Jumps: the 5-D parameters, the kino-dynamic trajectory optimisation and its results."""

from omnijump.jump.config import JumpConfig
from omnijump.jump.params import (
    CORE_REGION,
    PARAM_NAMES,
    PARAM_RANGES,
    REFERENCE_JUMPS,
    JumpParams,
    sample_uniform,
)
from omnijump.jump.problem import JumpProblem
from omnijump.jump.terrain import SigmoidTerrain
from omnijump.jump.trajectory import JumpTrajectory, SolveInfo, TrajectoryCheck, TrajectoryFileError

__all__ = [
    "CORE_REGION",
    "PARAM_NAMES",
    "PARAM_RANGES",
    "REFERENCE_JUMPS",
    "JumpConfig",
    "JumpParams",
    "JumpProblem",
    "JumpTrajectory",
    "SigmoidTerrain",
    "SolveInfo",
    "TrajectoryCheck",
    "TrajectoryFileError",
    "sample_uniform",
]
