"""Replanning with a `PlanCache`: what did not change is reused, and the plan is the same."""

from __future__ import annotations

import dataclasses
import json
import time

import numpy as np
import pytest

from omnijump.geometry import Box, Pose2
from omnijump.plan import PlanCache, PlanOptions, PlanSettings, plan_scene, terrain_of
from omnijump.robust import JumpSelector, crossing_on_edge
from omnijump.robust.reuse import digest
from omnijump.terrain.scene_file import Bounds, Scene

BUDGET = {"time_limit_s": 120.0, "coarse_iterations": 20_000}


@pytest.fixture(scope="module")
def selector() -> JumpSelector:
    return JumpSelector()


def course(extra: tuple[Box, ...] = ()) -> Scene:
    """Two platforms up to the goal, and whatever ``extra`` adds."""
    boxes = (
        Box((1.6, 0.0, 0.07), (0.8, 1.6, 0.14), 0.3),
        Box((3.4, 0.3, 0.1), (1.2, 1.6, 0.2), -0.2),
        *extra,
    )
    return Scene(
        "reuse", boxes, Pose2(0.0, 0.0, 0.0), Bounds((-1.0, 4.4), (-2.0, 2.0)), Pose2(3.5, 0.3, 0)
    )


# A wall in the far corner, behind the start: the map changes where the plan does not go.
FAR_WALL = Box((-0.7, 1.7, 0.3), (0.2, 0.4, 0.6), 0.0)


def options(seed: int = 0) -> PlanOptions:
    return PlanOptions(PlanSettings(seed=seed, **BUDGET), goal_xy=(3.5, 0.3))  # type: ignore[arg-type]


def test_a_replan_on_a_map_changed_elsewhere_reuses_and_plans_the_same(
    selector: JumpSelector,
) -> None:
    cache = PlanCache()
    first = plan_scene(course(), options(), selector=selector, cache=cache)
    assert first.found and first.plan is not None and first.plan.jumps >= 1
    before = cache.stats()
    assert before["selection"]["hits"] == 0 and before["selection"]["misses"] >= 1

    changed = course((FAR_WALL,))
    terrain = terrain_of(changed)
    again = plan_scene(changed, options(), terrain=terrain, selector=selector, cache=cache)
    fresh = plan_scene(changed, options(), terrain=terrain, selector=selector)
    assert again.found and fresh.found
    assert again.plan is not None and fresh.plan is not None
    # Same plan as without the cache, timings aside.
    strip = {k: v for k, v in again.plan.to_dict().items() if k != "stats"}
    assert strip == {k: v for k, v in fresh.plan.to_dict().items() if k != "stats"}
    after = cache.stats()
    # The jumps' J_T and selections, and the platforms' clearance, came from the first plan;
    # the ground, where the wall now stands, was computed afresh.
    assert after["selection"]["hits"] >= 1
    assert after["surface_clearance"]["hits"] >= 2
    assert after["surface_clearance"]["misses"] > before["surface_clearance"]["misses"]


def test_a_replan_with_the_cache_is_faster(selector: JumpSelector) -> None:
    changed = course((FAR_WALL,))
    terrain = terrain_of(changed)
    warm = PlanCache()
    plan_scene(course(), options(), selector=selector, cache=warm)

    def best_of(n: int, cache_of: object) -> float:
        times = []
        for _ in range(n):
            cache = PlanCache() if cache_of is None else cache_of
            t0 = time.perf_counter()
            r = plan_scene(changed, options(), terrain=terrain, selector=selector, cache=cache)  # type: ignore[arg-type]
            times.append(time.perf_counter() - t0)
            assert r.found
        return min(times)

    cold = best_of(3, None)
    reused = best_of(3, warm)
    assert reused < 0.8 * cold, (reused, cold)


def test_a_change_near_a_crossing_is_not_reused(selector: JumpSelector) -> None:
    """A box beside a crossing changes J_T there: its key changes with it."""
    terrain = terrain_of(course())
    k = next(i for i, e in enumerate(terrain.edges) if e.to_surface is not None)
    crossing = crossing_on_edge(terrain, k)
    cx, cy = crossing.point_world_m
    moved = terrain_of(course((Box((cx - 0.4, cy + 0.45, 0.3), (0.2, 0.2, 0.6), 0.0),)))
    k2 = next(
        i
        for i, e in enumerate(moved.edges)
        if e.to_surface is not None
        and abs(e.midpoint_world_m[0] - terrain.edges[k].midpoint_world_m[0]) < 0.05
        and abs(e.midpoint_world_m[1] - terrain.edges[k].midpoint_world_m[1]) < 0.05
    )
    same = selector._terrain_key(terrain, crossing)
    assert same == selector._terrain_key(terrain, crossing_on_edge(terrain, k))
    assert same != selector._terrain_key(moved, crossing_on_edge(moved, k2, (cx, cy)))
    cache = PlanCache()
    a = selector.select(terrain, crossing, cache=cache)
    b = selector.select(terrain, dataclasses.replace(crossing), cache=cache)
    assert cache.stats()["selection"] == {"hits": 1, "misses": 1, "kept": 1}
    assert a.params == b.params and b.crossing is not None
    # A selection made with the cache is the one made without it.
    plain = selector.select(terrain, crossing)
    assert plain.params == a.params and plain.gamma_sigma == a.gamma_sigma


def test_digest_tells_apart_what_differs() -> None:
    m = np.zeros((3, 4), dtype=bool)
    assert digest(m, 1.0) == digest(m.copy(), 1.0)
    assert digest(m, 1.0) != digest(m, 1)
    assert digest(m) != digest(m.T.copy())
    assert digest(m) != digest(m.astype(np.int8))
    with pytest.raises(TypeError):
        digest(object())
    small = PlanCache(max_entries=2)
    for i in range(3):
        small.put("k", digest(i), i)
    assert small.size("k") == 2 and small.get("k", digest(0)) is None
    assert small.get("k", digest(2)) == 2


def test_bench_planner_replan_json() -> None:
    from tests.test_cli import run_cli

    result = run_cli("bench", "planner", "--scenes", "2", "--seed", "0", "--replan", "--json")
    assert result.returncode == 0, result.stderr
    last = json.loads(result.stdout.strip().splitlines()[-1])
    assert last["replans"] >= 1
    assert last["replans_same_as_fresh"] == last["replans"]
    assert last["replan_reused_median"] >= 1
    assert "replans with a wall added away from the plan" in result.stdout
