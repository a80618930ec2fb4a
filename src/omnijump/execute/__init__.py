"""Plans executed on the simulated robot: walking, re-optimised jumps, judged landings."""

from omnijump.execute.executor import (
    ExecutionResult,
    ExecutionRun,
    JumpReport,
    PlanExecutor,
)
from omnijump.execute.jump_control import Landing, run_jump

__all__ = [
    "ExecutionResult",
    "ExecutionRun",
    "JumpReport",
    "Landing",
    "PlanExecutor",
    "run_jump",
]
