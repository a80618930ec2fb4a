"""``omnijump bench pia``: time of the robust jump selection, and its optimality gap.

Each trial is a random crossing: a platform 5 to 28 cm high at a random heading, with a wall
beside the take-off side in half the trials (a corridor 0.35 to 0.8 m wide) and a wall on the
platform beside the landing spot in a third (a nook), rasterised, segmented, and crossed at a
random point of the platform's edge facing the robot. The PIA search is timed (median over
repeats after the first, which also builds the classifier field's pyramids for that height)
and compared with a dense grid over the same J_FA: the gap is how far the grid's best point
lies above the search's answer, and must stay within the search's tolerance.
"""

from __future__ import annotations

import math
import statistics
import time
from typing import Any

import numpy as np

from omnijump.bench.common import machine_info
from omnijump.errors import check_count, check_seed
from omnijump.geometry import Box, Pose2
from omnijump.robust import JumpSelector, crossing_on_edge, dense_grid_max, pia_search
from omnijump.terrain.heightmap import rasterize_scene
from omnijump.terrain.scene_file import Bounds, Scene
from omnijump.terrain.segment import segment
from omnijump.terrain.surfaces import Terrain

DENSE_POINTS = (26, 81, 26, 89)  # 2 cm, 0.05 rad: twice as fine as the field's grid


def random_crossing_scene(rng: np.random.Generator) -> tuple[Scene, float]:
    """A platform at a random heading, maybe a corridor wall and a nook wall; returns the
    scene and the heading of the platform edge's outward normal (towards the robot)."""
    h = float(rng.uniform(0.05, 0.28))
    yaw = float(rng.uniform(-math.pi, math.pi))
    c, s = math.cos(yaw), math.sin(yaw)

    def world(u: float, v: float) -> tuple[float, float]:  # platform frame: +u into it
        return (u * c - v * s, u * s + v * c)

    depth = float(rng.uniform(0.6, 1.2))
    width = float(rng.uniform(1.2, 2.4))
    x, y = world(0.5 * depth, 0.0)
    boxes = [Box((x, y, 0.5 * h), (depth, width, h), yaw)]
    if rng.random() < 0.5:  # a wall parallel to the edge, behind the take-off spot
        gap = float(rng.uniform(0.35, 0.8))
        x, y = world(-gap - 0.1, 0.0)
        boxes.append(Box((x, y, 0.3), (0.2, width, 0.6), yaw))
    if rng.random() < 1 / 3:  # a wall across the platform, beside the landing spot
        off = float(rng.uniform(0.3, 0.6)) * (1 if rng.random() < 0.5 else -1)
        x, y = world(0.5 * depth, off + math.copysign(0.1, off))
        boxes.append(Box((x, y, 0.3 + 0.5 * h), (depth, 0.2, 0.6 + h), yaw))
    bounds = Bounds((-2.0, 2.0), (-2.0, 2.0))
    # The robot waits side-on just before the edge: clear of a corridor wall 0.35 m away.
    sx, sy = world(-0.2, 0.0)
    start = Pose2(sx, sy, yaw + math.pi / 2)
    return Scene("bench-pia", tuple(boxes), start, bounds), yaw + math.pi


def _pick_edge(terrain: Terrain, normal_yaw: float) -> int | None:
    """The ground's edge onto the platform whose normal points into it (opposite the robot)."""
    best, best_len = None, 0.0
    want = (math.cos(normal_yaw + math.pi), math.sin(normal_yaw + math.pi))
    for k, e in enumerate(terrain.edges):
        if e.to_surface is None or e.height_diff_m <= 0:
            continue
        if e.normal_world[0] * want[0] + e.normal_world[1] * want[1] < 0.95:
            continue
        if e.length_m > best_len:
            best, best_len = k, e.length_m
    return best


def bench_pia(
    trials: int = 20, seed: int = 0, repeats: int = 5, dense: bool = True
) -> dict[str, Any]:
    check_count("trials", trials, 1, 100_000)
    check_count("repeats", repeats, 1, 1_000)
    rng = np.random.default_rng(check_seed(seed))
    selector = JumpSelector()
    rows: list[dict[str, Any]] = []
    while len(rows) < trials:
        scene, normal_yaw = random_crossing_scene(rng)
        terrain = segment(rasterize_scene(scene))
        k = _pick_edge(terrain, normal_yaw)
        if k is None:
            continue
        at = float(rng.uniform(0.2, 0.8))
        e = terrain.edges[k]
        p = (
            e.start_world_m[0] + at * (e.end_world_m[0] - e.start_world_m[0]),
            e.start_world_m[1] + at * (e.end_world_m[1] - e.start_world_m[1]),
        )
        crossing = crossing_on_edge(terrain, k, p)
        t0 = time.perf_counter()
        ts = selector.terrain_set(terrain, crossing)
        t_jt = time.perf_counter() - t0
        t0 = time.perf_counter()
        fa = selector.feasible_set(terrain, crossing, ts)
        t_fa = time.perf_counter() - t0
        if fa is None:
            continue
        times = []
        result = None
        for _ in range(repeats + 1):
            result = pia_search(fa, tolerance_sigma=selector.tolerance_sigma)
            times.append(result.time_s)
        assert result is not None
        row: dict[str, Any] = {
            "h_obs_m": round(crossing.h_obs_m, 4),
            "walls": len(scene.boxes) - 1,
            "terrain_set_s": t_jt,
            "feasible_set_first_s": t_fa,
            "pia_time_s": statistics.median(times[1:]),
            "boxes": result.boxes,
            "empty": result.empty,
            "gamma_sigma": result.gamma_sigma,
            "proven_gap_sigma": result.upper_bound_sigma - result.gamma_sigma,
        }
        if dense:
            t0 = time.perf_counter()
            best, _ = dense_grid_max(fa, DENSE_POINTS)
            row["dense_max_sigma"] = best
            row["dense_time_s"] = time.perf_counter() - t0
            # Only margins that count: an empty set's negative maximum is not compared.
            row["gap_sigma"] = max(best, 0.0) - max(result.gamma_sigma, 0.0)
        rows.append(row)
    med = statistics.median(r["pia_time_s"] for r in rows)
    return {
        "pia_time_median_s": med,
        "pia_time_p95_s": float(np.percentile([r["pia_time_s"] for r in rows], 95)),
        "terrain_set_time_median_s": statistics.median(r["terrain_set_s"] for r in rows),
        "max_gap_sigma": max((r.get("gap_sigma", 0.0) for r in rows), default=0.0)
        if dense
        else None,
        "max_proven_gap_sigma": max(r["proven_gap_sigma"] for r in rows if not r["empty"])
        if any(not r["empty"] for r in rows)
        else 0.0,
        "tolerance_sigma": selector.tolerance_sigma,
        "empty": sum(r["empty"] for r in rows),
        "trials": len(rows),
        "seed": seed,
        "rows": rows,
        "machine": machine_info(),
    }


def format_pia(r: dict[str, Any]) -> str:
    m = r["machine"]
    lines = [
        f"robust jump selection on {r['trials']} random crossings (seed {r['seed']}), "
        f"{r['empty']} with J_FA empty",
        f"  PIA search {r['pia_time_median_s'] * 1e3:.2f} ms median, "
        f"{r['pia_time_p95_s'] * 1e3:.2f} ms p95 (target <= 5 ms median); J_T "
        f"{r['terrain_set_time_median_s'] * 1e3:.1f} ms median",
    ]
    if r["max_gap_sigma"] is not None:
        lines.append(
            f"  largest gap to a dense grid {r['max_gap_sigma']:+.4f} sigma, proven gap "
            f"<= {r['max_proven_gap_sigma']:.4f} (tolerance {r['tolerance_sigma']} sigma)"
        )
    lines.append(f"  machine: {m['cpu']} ({m['cores']} cores), {m['date_utc']}")
    return "\n".join(lines)
