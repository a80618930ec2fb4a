"""What a plan is asked for: the task (start, goal) and the search's settings.

`SelectionMethod` is the one choice of how jumps are picked (and which directions they may
take); `PlanSettings` bounds the search; `PlanTask` is a start and a goal; `PlanOptions`
is what `plan_scene` takes: the settings and, where the scene's own are not wanted, the
start and goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

from omnijump.errors import InvalidInputError, check_seed
from omnijump.plan.coarse import CoarseConfig
from omnijump.plan.plan import MAX_COORD_M, MAX_YAW_RAD, Pose
from omnijump.terrain.scene_file import Scene


class SelectionMethod(StrEnum):
    """How each jump is chosen in J_FA (`omnijump.robust.select`); the last two also
    restrict the jump's direction."""

    PIA = "pia"  # the pole of inaccessibility of J_FA, any direction (the paper's method)
    RANDOM_FEASIBLE = "random-feasible"  # any point of J_FA, seeded
    TERRAIN_CENTRE = "terrain-centre"  # the centre of the collision-free set alone
    SAGITTAL = "sagittal"  # the PIA facing the edge (psi_i = psi_f = 0)
    FRONTAL = "frontal"  # the PIA side-on to the edge (psi_i = psi_f = +-90 deg)


# Jump directions, and the selections that apply to omnidirectional jumps.
JUMP_MODES = ("omni", "sagittal", "frontal")
OMNI_SELECTIONS = ("pia", "random-feasible", "terrain-centre")


def selection_method(jumps: str = "omni", selection: str = "pia") -> SelectionMethod:
    """The method for jumps in directions ``jumps`` chosen by ``selection`` (which applies
    to omnidirectional jumps only: restricted ones take the PIA of their restriction)."""
    if jumps not in JUMP_MODES:
        raise InvalidInputError("jumps", jumps, f"one of {', '.join(JUMP_MODES)}")
    if selection not in OMNI_SELECTIONS:
        raise InvalidInputError("selection", selection, f"one of {', '.join(OMNI_SELECTIONS)}")
    return SelectionMethod(selection if jumps == "omni" else jumps)


# A jump whose pole at the coarse path's crossing lies less than this deep in J_FA is
# compared with those at the points of the same edge towards its middle, and the deepest
# is kept (0: the first point with any jump, as the paper's crossing). The coarse path
# crosses an edge wherever its tree happened to, and along a narrow landing the point
# decides the margin: two-jumps' second edge has its pole 0.77 sigma deep 12 cm off the
# middle and 4.1 sigma at it. 2 sigma: a take-off error of the noise the margin is
# measured in leaves J_FA in any one direction with a chance of about 2 %.
DEEP_MARGIN_SIGMA = 2.0


@dataclass(frozen=True)
class PlanSettings:
    """Bounds and choices of one search (see `omnijump.plan.search.make_plan`)."""

    method: SelectionMethod = SelectionMethod.PIA
    seed: int = 0  # the coarse planner's seed at the first attempt (then +1 per attempt)
    # The whole search's wall-clock limit: preparing the maps, every coarse attempt, every
    # refinement and check. The result says "time-out" when it ran out.
    time_limit_s: float = 2.0
    max_attempts: int = 24
    # RRT-Connect iterations per coarse attempt (None: only the time limit bounds each): a
    # budget the machine's speed and load cannot change, for results that must be the same
    # everywhere (tests, benchmarks compared across machines) with a generous time limit.
    coarse_iterations: int | None = None
    coarse: CoarseConfig = field(default_factory=CoarseConfig)
    # Walking vertices are pushed until they have this much room (or cannot move).
    push_target_m: float = 0.25
    # A jump less deep than this at the coarse crossing: see DEEP_MARGIN_SIGMA.
    deep_margin_sigma: float = DEEP_MARGIN_SIGMA
    # Where the deepest jump at the crossing and the two points towards the edge's middle
    # is still shallower than ``deep_margin_sigma``, read the rest of the edge as the last
    # resort does (`refine._edge_scan`) and keep the deepest: for maps from scans, whose
    # J_FA is thin (unknown cells beside a corridor, a landing seen in part), at the cost
    # of a J_T per point read.
    read_shallow_edges: bool = False

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "method", SelectionMethod(self.method))
        except ValueError:
            raise InvalidInputError(
                "method", self.method, f"one of {', '.join(m.value for m in SelectionMethod)}"
            ) from None
        check_seed(self.seed)  # OMPL would take a seed of -1 (plus one) as "unseeded"
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise InvalidInputError(
                "time_limit_s", self.time_limit_s, "a positive number of seconds"
            )
        if not (math.isfinite(self.deep_margin_sigma) and self.deep_margin_sigma >= 0):
            raise InvalidInputError(
                "deep_margin_sigma", self.deep_margin_sigma, "a number of sigmas >= 0"
            )
        if not isinstance(self.read_shallow_edges, bool):
            raise InvalidInputError("read_shallow_edges", self.read_shallow_edges, "true or false")
        if not (isinstance(self.max_attempts, int) and self.max_attempts >= 1):
            raise InvalidInputError("max_attempts", self.max_attempts, "an integer >= 1")
        it = self.coarse_iterations
        if it is not None and not (isinstance(it, int) and not isinstance(it, bool) and it >= 1):
            raise InvalidInputError("coarse_iterations", it, "an integer >= 1, or none")


@dataclass(frozen=True)
class PlanTask:
    """From where to where: the start pose, the goal point and, when the robot must end
    facing one way, the goal's yaw (None: it ends facing along its last leg)."""

    start: Pose
    goal_xy: tuple[float, float]
    goal_yaw_rad: float | None = None
    scene_name: str = ""

    def __post_init__(self) -> None:
        # What a plan file may hold (`omnijump.plan.plan`): a plan made must load again.
        c, y = MAX_COORD_M, MAX_YAW_RAD
        for name, values, limits in (
            ("start", self.start, (c, c, y)),
            ("goal", self.goal_xy, (c, c)),
        ):
            if len(values) != len(limits) or not all(
                isinstance(v, int | float) and math.isfinite(v) and abs(v) <= lim
                for v, lim in zip(values, limits, strict=True)
            ):
                yaw = f" and a yaw within +-{y:g} rad" if len(limits) == 3 else ""
                raise InvalidInputError(name, values, f"a position within +-{c:g} m{yaw}")
        g = self.goal_yaw_rad
        if g is not None and not (math.isfinite(g) and abs(g) <= y):
            raise InvalidInputError("goal_yaw_rad", g, f"a finite yaw within +-{y:g} rad")


@dataclass(frozen=True)
class PlanOptions:
    """`plan_scene`'s settings. ``start`` and ``goal_xy`` default to the scene's; a goal
    given here ends at ``goal_yaw_rad`` (None: free), the scene's goal at its own yaw (free
    where it has none)."""

    settings: PlanSettings = field(default_factory=PlanSettings)
    start: Pose | None = None
    goal_xy: tuple[float, float] | None = None
    goal_yaw_rad: float | None = None

    def task(self, scene: Scene | None, scene_name: str | None = None) -> PlanTask:
        """The task on ``scene`` (None: a terrain without a start or goal of its own)."""
        if self.start is not None:
            start = self.start
        elif scene is not None:
            start = (scene.start.x_m, scene.start.y_m, scene.start.yaw_rad)
        else:
            raise InvalidInputError("start", None, "x,y,yaw (this input has no start of its own)")
        goal_yaw = self.goal_yaw_rad
        if self.goal_xy is not None:
            goal = self.goal_xy
        elif scene is not None and scene.goal is not None:
            goal = (scene.goal.x_m, scene.goal.y_m)
            goal_yaw = None if scene.goal_yaw_free else scene.goal.yaw_rad
        else:
            raise InvalidInputError("goal", None, "x,y (this input has no goal of its own)")
        name = scene_name if scene_name is not None else (scene.name if scene is not None else "")
        return PlanTask(
            (float(start[0]), float(start[1]), float(start[2])),
            (float(goal[0]), float(goal[1])),
            goal_yaw,
            name,
        )
