"""One call from a scene to a plan: rasterise, segment, select jumps, search.

``plan_scene(scene, PlanOptions(...))`` is what the CLI, the demo and the benchmarks call;
a caller that already holds the scene's terrain or a `JumpSelector` (building one loads the
classifier's field, ~0.4 s) passes them in and they are reused.
"""

from __future__ import annotations

from omnijump.errors import InvalidInputError
from omnijump.plan.options import PlanOptions
from omnijump.plan.search import PlanResult, make_plan
from omnijump.robust.reuse import PlanCache
from omnijump.robust.select import JumpSelector
from omnijump.terrain.heightmap import rasterize_scene
from omnijump.terrain.scene_file import Scene
from omnijump.terrain.segment import segment
from omnijump.terrain.surfaces import Terrain


def plan_scene(
    scene: Scene | None,
    options: PlanOptions | None = None,
    *,
    terrain: Terrain | None = None,
    selector: JumpSelector | None = None,
    scene_name: str | None = None,
    cache: PlanCache | None = None,
) -> PlanResult:
    """A plan across ``scene`` from its start to its goal (or those of ``options``).

    ``terrain`` defaults to the scene rasterised at the default resolution and segmented;
    without a scene (a height map or point cloud) it must be given, and ``options`` must
    give the start and the goal. ``scene_name`` defaults to the scene's name. ``cache``
    (one `PlanCache` for all the plans of a run) lets a replan reuse what earlier plans
    computed from cells that have not changed (`make_plan`).
    """
    options = options or PlanOptions()
    task = options.task(scene, scene_name)
    if terrain is None:
        if scene is None:
            raise InvalidInputError("terrain", None, "a terrain, or a scene to segment")
        terrain = terrain_of(scene)
    return make_plan(terrain, task, selector or JumpSelector(), options.settings, cache=cache)


def terrain_of(scene: Scene) -> Terrain:
    """The scene's terrain as the planner sees it (default resolution, segmented)."""
    return segment(rasterize_scene(scene))
