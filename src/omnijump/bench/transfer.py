"""``omnijump bench transfer``: do the dataset's labels hold for the jumps the robot runs?

The classifier learns from the dataset: each jump optimised from the jump stance at rest and
simulated from it (`omnijump.dataset`). On the robot a jump is done by the executor: the
robot walks to the take-off, stands, crouches into the jump stance (``crouch_s``), and the
jump is optimised again from the state it is actually in, then run by the same jump
controller (`omnijump.execute`). Here the fresh rows labelled feasible (by default the
shipped seeds 1, 2 and 3, first by index; steps low enough to walk left out) are done by the
executor in fast mode, from their nominal take-off, each in a world of its own step (the
edge at x = 0, the take-off surface before it, as the dataset's canonical scene): the share
that lands is the share of the labels that holds for the robot as it runs. ``crouch_s=0``
re-optimises from the walking stand, as the executor did before the crouch, for comparison.
"""

from __future__ import annotations

import math
import statistics
import time
from collections import Counter
from typing import Any

import numpy as np

from omnijump.bench.common import failure_kind, machine_info
from omnijump.bench.margin import wilson_interval
from omnijump.errors import InvalidInputError, check_count
from omnijump.execute import PlanExecutor
from omnijump.execute.executor import CROUCH_S
from omnijump.geometry import Box, Pose2
from omnijump.jump import JumpProblem
from omnijump.jump.params import JumpParams
from omnijump.learn.report import TestData, load_test_sets
from omnijump.plan import terrain_of
from omnijump.plan.coarse import CoarseConfig
from omnijump.plan.plan import JumpSegment
from omnijump.progress import Progress
from omnijump.robot import load_robot
from omnijump.robust.terrain_set import crossing_on_edge
from omnijump.terrain.scene_file import Bounds, Scene

STEP_DEPTH_M = 3.0  # the step's box, as the dataset's canonical scene (`jump_scene_boxes`)
STEP_WIDTH_M = 4.0


def step_scene(h_obs_m: float) -> Scene:
    """A world of one step at x = 0: a jump up lands on a box beyond it, a jump down takes
    off from a box before it (the ground at 0 below)."""
    if not (math.isfinite(h_obs_m) and abs(h_obs_m) > 0.0):
        raise InvalidInputError("h_obs_m", h_obs_m, "a height difference other than 0")
    side = 1.0 if h_obs_m > 0 else -1.0
    h = abs(h_obs_m)
    box = Box((side * 0.5 * STEP_DEPTH_M, 0.0, 0.5 * h), (STEP_DEPTH_M, STEP_WIDTH_M, h))
    reach = STEP_DEPTH_M - 0.5
    return Scene(
        f"step {h_obs_m:+.3f} m", (box,), Pose2(-1.0, 0.0, 0.0),
        Bounds((-reach, reach), (-0.5 * STEP_WIDTH_M + 0.5, 0.5 * STEP_WIDTH_M - 0.5)),
        Pose2(1.0, 0.0, 0.0),
    )  # fmt: skip


def step_jump(scene: Scene, params: JumpParams) -> JumpSegment:
    """``params`` as a jump across the step of `step_scene`, its frame facing +x."""
    terrain = terrain_of(scene)
    sign = 1.0 if params.h_obs_m > 0 else -1.0

    def off(k: int) -> float:  # how far edge k is from the step's edge, facing +x
        e = terrain.edges[k]
        mx, my = e.midpoint_world_m
        good = e.to_surface is not None and sign * e.height_diff_m > 0
        return abs(mx) + abs(my) + (0.0 if good else 1e9)

    k = min(range(len(terrain.edges)), key=off)
    crossing = crossing_on_edge(terrain, k, (0.0, 0.0))
    # The segmented map's edge normal is within a few mrad of +x (cells of 2 cm).
    if abs(math.remainder(crossing.frame.yaw_rad, 2 * math.pi)) > 0.05:  # pragma: no cover
        raise RuntimeError(f"the step's edge faces yaw {crossing.frame.yaw_rad:.3f} rad, not +x")
    e = crossing.edge
    assert e.to_surface is not None
    return JumpSegment(
        e.from_surface, e.to_surface, (e.start_world_m, e.end_world_m), crossing.frame, params,
        math.nan,
    )  # fmt: skip


def bench_transfer(
    rows: int = 60,
    test_data: TestData = None,
    crouch_s: float = CROUCH_S,
    progress: bool = True,
) -> dict[str, Any]:
    """The first ``rows`` feasible rows of ``test_data`` (module doc) done by the executor."""
    check_count("rows", rows, 1, 100_000)
    sets = load_test_sets(test_data, None)
    x = np.concatenate([a for a, _, _ in sets])
    y = np.concatenate([b for _, b, _ in sets])
    # Steps the planner walks up or down are never jumped (and a map has no edge there).
    jumped = np.abs(x[:, 0]) > CoarseConfig().max_walk_step_m
    chosen = np.flatnonzero(y & jumped)[:rows]
    if len(chosen) < rows:
        raise InvalidInputError(
            "rows", rows, f"at most the {len(chosen)} feasible rows of jumped steps given"
        )
    robot = load_robot()
    problem = JumpProblem(robot)
    out: list[dict[str, Any]] = []
    bar = Progress(len(chosen), "jumps", progress)
    t0 = time.perf_counter()
    for i in chosen:
        params = JumpParams(*(float(v) for v in x[i]))
        scene = step_scene(params.h_obs_m)
        executor = PlanExecutor(robot, scene, problem=problem, crouch_s=crouch_s)
        report = executor.execute_jump(step_jump(scene, params), (0.0, 0.0, 0.0))
        reason = report.failure_reason or ""
        out.append(
            {
                "params": [round(float(v), 5) for v in x[i]],
                "landed": report.ok,
                "failure": failure_kind(reason) if reason else "",
                "failure_reason": reason,
                "reoptimisation_iterations": report.iterations,
                "reoptimisation_time_s": report.solve_time_s,
            }
        )
        bar.step(len(out))
    bar.close()
    landed = sum(r["landed"] for r in out)
    iters = [r["reoptimisation_iterations"] for r in out]
    return {
        "rows": len(out),
        "landed": landed,
        "landed_fraction": landed / len(out),
        "landed_interval_95": list(wilson_interval(landed, len(out))),
        "failures": dict(Counter(r["failure"] for r in out if not r["landed"])),
        "jumps_up": sum(r["params"][0] > 0 for r in out),
        "reoptimisation_iterations_median": statistics.median(iters),
        "reoptimisation_iterations_max": max(iters),
        "reoptimisation_time_median_s": statistics.median(r["reoptimisation_time_s"] for r in out),
        "crouch_s": crouch_s,
        "test_seeds": [i.get("seed") for _, _, i in sets],
        "wall_time_s": time.perf_counter() - t0,
        "per_row": out,
        "machine": machine_info(),
    }


def format_transfer(r: dict[str, Any]) -> str:
    lo, hi = r["landed_interval_95"]
    failures = ", ".join(f"{k} {v}" for k, v in sorted(r["failures"].items())) or "none"
    m = r["machine"]
    return "\n".join(
        [
            f"executor on {r['rows']} feasible dataset rows (seeds {r['test_seeds']}; "
            f"{r['jumps_up']} up), fast mode from the nominal take-off, crouch "
            f"{r['crouch_s']:g} s:",
            f"  landed {r['landed']} of {r['rows']} ({100 * r['landed_fraction']:.1f} %, "
            f"95 % interval {100 * lo:.1f}-{100 * hi:.1f} %); failures: {failures}",
            f"  re-optimisation iterations median {r['reoptimisation_iterations_median']:g}, "
            f"max {r['reoptimisation_iterations_max']}, time median "
            f"{r['reoptimisation_time_median_s']:.3f} s; {r['wall_time_s']:.0f} s in all",
            f"  machine: {m['cpu']} ({m['cores']} cores), {m['date_utc']}",
        ]
    )
