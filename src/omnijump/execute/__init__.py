"""Plans executed on the simulated robot: walking, re-optimised jumps, judged landings."""

from omnijump.execute.executor import (
    ExecutionNoise,
    ExecutionResult,
    JumpReport,
    PlanExecutor,
)
from omnijump.execute.jump_control import Landing, run_jump

__all__ = [
    "ExecutionNoise",
    "ExecutionResult",
    "JumpReport",
    "Landing",
    "PlanExecutor",
    "run_jump",
]
