"""Planning (paper Section V): an RRT-Connect coarse path refined into a walk-and-jump Plan.

plan_scene(scene, PlanOptions) -> PlanResult(plan: Plan | None, reason)   (omnijump.plan.api)
make_plan(terrain, PlanTask, JumpSelector, PlanSettings) -> PlanResult  (omnijump.plan.search)
PlanCache: what a replan reuses from earlier plans (both calls' cache=; omnijump.robust.reuse)
plan_coarse(terrain, start, goal) -> CoarsePath                         (OMPL, omnijump.plan.coarse)
Plan.save(path) / Plan.load(path), Plan.verify(terrain, selector) -> Verification
"""

from omnijump.plan.api import plan_scene, terrain_of
from omnijump.plan.coarse import CoarseConfig, CoarsePath, Forbidden, plan_coarse
from omnijump.plan.options import (
    JUMP_MODES,
    OMNI_SELECTIONS,
    PlanOptions,
    PlanSettings,
    PlanTask,
    SelectionMethod,
    selection_method,
)
from omnijump.plan.plan import JumpSegment, Plan, Verification, WalkSegment
from omnijump.plan.search import PlanResult, make_plan
from omnijump.robust.reuse import PlanCache

__all__ = [
    "JUMP_MODES",
    "OMNI_SELECTIONS",
    "CoarseConfig",
    "CoarsePath",
    "Forbidden",
    "JumpSegment",
    "Plan",
    "PlanCache",
    "PlanOptions",
    "PlanResult",
    "PlanSettings",
    "PlanTask",
    "SelectionMethod",
    "Verification",
    "WalkSegment",
    "make_plan",
    "plan_coarse",
    "plan_scene",
    "selection_method",
    "terrain_of",
]
