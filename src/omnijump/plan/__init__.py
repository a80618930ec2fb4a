"""Planning (paper Section V): an RRT-Connect coarse path refined into a walk-and-jump Plan.

plan_coarse(terrain, start, goal) -> CoarsePath          (OMPL, omnijump.plan.coarse)
make_plan(terrain, start, goal, JumpSelector) -> PlanResult(plan: Plan | None, reason)
Plan.save(path) / Plan.load(path), Plan.verify(terrain, selector) -> Verification
"""

from omnijump.plan.coarse import CoarseParams, CoarsePath, Forbidden, plan_coarse
from omnijump.plan.plan import JumpSegment, Plan, Verification, WalkSegment
from omnijump.plan.refine import JUMP_MODES, PlanResult, make_plan

__all__ = [
    "JUMP_MODES",
    "CoarseParams",
    "CoarsePath",
    "Forbidden",
    "JumpSegment",
    "Plan",
    "PlanResult",
    "Verification",
    "WalkSegment",
    "make_plan",
    "plan_coarse",
]
