"""``omnijump bench planner``: planning time and success on random multi-level terrains.

Each scene: the robot starts at the origin facing +x; the goal is on a platform 10 to 25 cm
high, 3 to 5 m away; between them up to two boxes 5 to 30 cm high (a box over 25 cm cannot
be jumped onto and is in the way), up to two walls 0.6 m high, and gaps between them. Every
goal needs at least one jump. A failure is "no path" when the planner proves before
searching that none exists under its rules (the goal is on an obstacle, or no chain of walk
steps and jumps up of at most 25 cm leads to its surface) and "planner" otherwise (a
time-out, every crossing tried with an empty J_FA, or no refined path that passes
Plan.verify: a plan may exist that it missed).
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time
from typing import Any

import numpy as np

from omnijump.bench.common import machine_info
from omnijump.errors import InvalidInputError, check_count, check_seed
from omnijump.geometry import Box, Pose2
from omnijump.plan import PlanCache, PlanOptions, PlanSettings, plan_scene, terrain_of
from omnijump.plan.plan import Plan, WalkSegment, interpolate_walk
from omnijump.robust import JumpSelector
from omnijump.terrain.scene_file import Bounds, Scene


def random_scene(rng: np.random.Generator, index: int) -> Scene:
    """One scene (see the module docstring); resampled until the loader accepts it."""
    while True:
        gx = float(rng.uniform(3.0, 4.6))
        gy = float(rng.uniform(-1.0, 1.0))
        h_goal = float(rng.uniform(0.10, 0.25))
        yaw_goal = float(rng.uniform(-0.5, 0.5))
        boxes = [Box((gx, gy, 0.5 * h_goal), (1.2, float(rng.uniform(1.2, 2.4)), h_goal), yaw_goal)]
        for _ in range(int(rng.integers(0, 3))):
            h = float(rng.uniform(0.05, 0.30))
            boxes.append(Box(
                (float(rng.uniform(1.0, 2.6)), float(rng.uniform(-1.2, 1.2)), 0.5 * h),
                (float(rng.uniform(0.5, 1.2)), float(rng.uniform(0.5, 1.2)), h),
                float(rng.uniform(-math.pi, math.pi)),
            ))  # fmt: skip
        for _ in range(int(rng.integers(0, 3))):
            boxes.append(Box(
                (float(rng.uniform(0.8, 3.0)), float(rng.uniform(-1.5, 1.5)), 0.3),
                (0.2, float(rng.uniform(0.6, 1.5)), 0.6),
                float(rng.uniform(-math.pi, math.pi)),
            ))  # fmt: skip
        # Platforms must not overlap one another (a height map holds one height per cell).
        try:
            scene = Scene(
                f"random-{index}", tuple(boxes), Pose2(0.0, 0.0, 0.0),
                Bounds((-1.0, 5.6), (-2.2, 2.2)), Pose2(gx, gy, 0.0),
            )  # fmt: skip
        except InvalidInputError:
            continue
        return scene


def far_wall(rng: np.random.Generator, scene: Scene, plan: Plan) -> Box | None:
    """A 0.6 m wall 0.2 x 0.4 m at a random place at least 1 m from the plan's path, the
    goal and every box (a change of the map where the plan does not go); None when 50
    draws find no such place."""
    assert scene.goal is not None
    points: list[Any] = [(scene.goal.x_m, scene.goal.y_m), *(b.center_m[:2] for b in scene.boxes)]
    for sg in plan.segments:
        if isinstance(sg, WalkSegment):
            points += list(interpolate_walk(sg.waypoints)[:, :2])  # every 2 cm along it
        else:
            points += [sg.takeoff[:2], sg.landing[:2], sg.frame.origin_world_m]
    avoid = np.array(points, dtype=float)
    (x0, x1), (y0, y1) = scene.bounds.x_m, scene.bounds.y_m
    for _ in range(50):
        p = rng.uniform((x0 + 0.3, y0 + 0.3), (x1 - 0.3, y1 - 0.3))
        if float(np.min(np.hypot(*(avoid - p).T))) >= 1.0:
            return Box((float(p[0]), float(p[1]), 0.3), (0.2, 0.4, 0.6), float(rng.uniform(-3, 3)))
    return None


def _replan_row(
    rng: np.random.Generator, scene: Scene, options: PlanOptions, plan: Plan,
    selector: JumpSelector, cache: PlanCache,
) -> dict[str, Any]:  # fmt: skip
    """The scene with a wall added where the plan does not go: a replan reusing ``cache``
    (filled by the first plan) against a plan from scratch, both timed."""
    wall = far_wall(rng, scene, plan)
    if wall is None:
        return {}
    changed = dataclasses.replace(scene, boxes=(*scene.boxes, wall))
    terrain = terrain_of(changed)
    hits_before = sum(cache.hits.values())
    t0 = time.perf_counter()
    again = plan_scene(changed, options, terrain=terrain, selector=selector, cache=cache)
    t_replan = time.perf_counter() - t0
    t0 = time.perf_counter()
    fresh = plan_scene(changed, options, terrain=terrain, selector=selector)
    t_fresh = time.perf_counter() - t0
    same = (again.plan is None and fresh.plan is None) or (
        again.plan is not None
        and fresh.plan is not None
        and {**again.plan.to_dict(), "stats": None} == {**fresh.plan.to_dict(), "stats": None}
    )
    return {
        "replan_time_s": t_replan, "fresh_time_s": t_fresh, "replan_same": same,
        "replan_reused": sum(cache.hits.values()) - hits_before,
    }  # fmt: skip


def bench_planner(
    scenes: int = 50, seed: int = 0, time_limit_s: float = 2.0, replan: bool = False
) -> dict[str, Any]:
    """Plans on random scenes; with ``replan``, each found plan is followed by a replan on
    its scene with a wall added where the plan does not go, reusing the first plan's
    `PlanCache`, and by a plan of the changed scene from scratch, both timed."""
    check_count("scenes", scenes, 1, 100_000)
    rng = np.random.default_rng(check_seed(seed))
    wall_rng = np.random.default_rng(check_seed(seed) + 1)  # the scenes stay the same
    selector = JumpSelector()
    rows: list[dict[str, Any]] = []
    for i in range(scenes):
        scene = random_scene(rng, i)
        terrain = terrain_of(scene)
        assert scene.goal is not None
        # The goal's point only: these scenes' goals have no yaw the robot must end at.
        options = PlanOptions(
            PlanSettings(seed=seed + i, time_limit_s=time_limit_s),
            goal_xy=(scene.goal.x_m, scene.goal.y_m),
        )
        cache = PlanCache() if replan else None
        t0 = time.perf_counter()
        r = plan_scene(scene, options, terrain=terrain, selector=selector, cache=cache)
        wall = time.perf_counter() - t0
        row: dict[str, Any] = {"scene": i, "found": r.found, "time_s": wall, "attempts": r.attempts}
        if r.plan is not None:
            check = r.plan.verify(terrain, selector)
            row.update(jumps=r.plan.jumps, length_m=r.plan.path_length_m, verified=check.ok)
            if not check.ok:
                row["problems"] = list(check.problems[:3])
            if cache is not None:
                row.update(_replan_row(wall_rng, scene, options, r.plan, selector, cache))
        else:
            # No path exists (by the planner's rules) when the goal is out of reach of every
            # chain of walks and jumps; anything else is the planner's failure.
            proven = r.attempts == 0
            row["failure"] = "no path" if proven else "planner"
            row["reason"] = r.reason
        rows.append(row)
    found = [r for r in rows if r["found"]]
    solvable = [r for r in rows if r["found"] or r.get("failure") == "planner"]
    times = [r["time_s"] for r in found]
    return {
        "planning_time_median_s": statistics.median(times) if times else None,
        "planning_time_p95_s": float(np.percentile(times, 95)) if times else None,
        "success_rate": len(found) / len(solvable) if solvable else None,
        "scenes": scenes,
        "found": len(found),
        "no_path": sum(r.get("failure") == "no path" for r in rows),
        "planner_failed": sum(r.get("failure") == "planner" for r in rows),
        "verified": sum(bool(r.get("verified")) for r in found),
        "jumps_median": statistics.median(r["jumps"] for r in found) if found else None,
        **_replan_summary(rows),
        "time_limit_s": time_limit_s,
        "seed": seed,
        "rows": rows,
        "machine": machine_info(),
    }


def _replan_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    re = [r for r in rows if "replan_time_s" in r]
    if not re:
        return {}
    return {
        "replans": len(re),
        "replan_time_median_s": statistics.median(r["replan_time_s"] for r in re),
        "replan_time_p95_s": float(np.percentile([r["replan_time_s"] for r in re], 95)),
        "fresh_time_median_s": statistics.median(r["fresh_time_s"] for r in re),
        "replan_speedup_median": statistics.median(
            r["fresh_time_s"] / r["replan_time_s"] for r in re
        ),
        "replans_same_as_fresh": sum(bool(r["replan_same"]) for r in re),
        "replan_reused_median": statistics.median(r["replan_reused"] for r in re),
    }


def format_planner(r: dict[str, Any]) -> str:
    m = r["machine"]

    def ms(v: float | None) -> str:
        return "-" if v is None else f"{v * 1e3:.0f} ms"

    rate = "-" if r["success_rate"] is None else f"{100 * r['success_rate']:.1f} %"
    return "\n".join([
        f"planner on {r['scenes']} random scenes (seed {r['seed']}): {r['found']} plans, "
        f"{r['no_path']} with no path by the planner's rules, "
        f"{r['planner_failed']} planner failures",
        f"  planning time {ms(r['planning_time_median_s'])} median, {ms(r['planning_time_p95_s'])} "
        f"p95 (targets <= 25 ms, <= 100 ms); success on solvable scenes {rate} (target >= 98 %)",
        f"  plans passing Plan.verify: {r['verified']} of {r['found']}; jumps per plan "
        f"{r['jumps_median']} median",
        *([
            f"  replans with a wall added away from the plan, reusing the first plan's cache "
            f"({r['replans']}): {ms(r['replan_time_median_s'])} median, "
            f"{ms(r['replan_time_p95_s'])} p95; from scratch {ms(r['fresh_time_median_s'])} "
            f"median; {r['replan_speedup_median']:.1f}x faster at the median; "
            f"{r['replans_same_as_fresh']} of {r['replans']} the same plan as from scratch; "
            f"{r['replan_reused_median']:g} results reused at the median",
        ] if "replans" in r else []),
        f"  machine: {m['cpu']} ({m['cores']} cores), {m['date_utc']}",
    ])  # fmt: skip
