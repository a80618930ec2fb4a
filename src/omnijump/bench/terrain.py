"""``omnijump bench terrain``: time to segment a 6 m x 6 m map at 2 cm, and its accuracy.

The map is the rasterised :func:`bench_scene` (or a scene file): twelve boxes of 0.1 to 0.6 m,
four of them turned, on a 6 m x 6 m ground. The figure is the median over repeats of
`segment` alone (the map is built once); the stage times are those of the median run.
Accuracy is scored against the scene (`omnijump.terrain.evaluate`). With ``--scan`` the
same is done for a simulated scan of the scene (scan, grid and segment timed once).
"""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path
from typing import Any

from omnijump.bench.common import machine_info
from omnijump.errors import check_count
from omnijump.geometry import Box, Pose2
from omnijump.terrain.evaluate import match_edges, match_surfaces
from omnijump.terrain.heightmap import check_resolution, rasterize_scene
from omnijump.terrain.pointcloud import heightmap_from_cloud
from omnijump.terrain.scan import scan_scene
from omnijump.terrain.scene_file import Bounds, Scene, load_scene
from omnijump.terrain.segment import segment
from omnijump.terrain.surfaces import Terrain


def bench_scene() -> Scene:
    """A 6 m x 6 m field of platforms, steps, walls and turned boxes.

    The faces of the unturned boxes lie on 2 cm cell edges: a face through cell centres
    costs half a cell on that side when rasterised, whatever the segmentation does.
    """
    boxes = [
        Box((1.0, 1.0, 0.10), (1.2, 0.8, 0.20)),
        Box((2.5, 1.0, 0.15), (0.8, 0.8, 0.30), 0.4),
        Box((4.5, 0.8, 0.05), (1.5, 1.0, 0.10)),
        Box((4.5, 2.2, 0.125), (1.0, 0.8, 0.25), 0.785),
        Box((1.0, 3.0, 0.30), (0.2, 2.0, 0.60)),
        Box((2.5, 3.2, 0.06), (1.4, 1.2, 0.12)),
        Box((2.5, 3.2, 0.12), (0.7, 0.6, 0.24)),
        Box((4.8, 4.0, 0.18), (1.2, 1.2, 0.36), -0.3),
        Box((3.6, 4.9, 0.25), (0.6, 0.6, 0.50)),
        Box((1.5, 5.2, 0.09), (1.6, 0.7, 0.18), 0.2),
        Box((5.4, 5.5, 0.30), (0.8, 0.4, 0.60)),
        Box((3.4, 1.9, 0.04), (0.6, 0.6, 0.08)),
    ]
    return Scene(
        name="bench-6x6",
        boxes=tuple(boxes),
        start=Pose2(0.3, 0.3, 0.0),
        bounds=Bounds((0.0, 6.0), (0.0, 6.0)),
        goal=Pose2(2.5, 3.2),
    )


def _finite(value: float) -> float | None:
    """JSON has no infinity: an error where nothing was matched is null."""
    return value if math.isfinite(value) else None


def _accuracy(terrain: Terrain, scene: Scene) -> dict[str, Any]:
    surfaces = [m for m in match_surfaces(terrain, scene) if m.truth.box is not None]
    edges = [m for m in match_edges(terrain, scene) if m.truth.height_diff_m <= 0.30]
    return {
        "box_tops": len(surfaces),
        "min_iou": min((m.iou for m in surfaces), default=math.nan),
        "max_height_error_m": _finite(max((m.height_error_m for m in surfaces), default=math.inf)),
        "jumpable_true_edges": len(edges),
        "min_edge_coverage": min((m.coverage for m in edges), default=math.nan),
        "max_edge_height_error_m": _finite(
            max((m.height_error_m for m in edges), default=math.inf)
        ),
        "check_ok": terrain.check_ok(),
        "per_box": [
            {
                "box": m.truth.box,
                "height_m": m.truth.height_m,
                "obstacle": m.truth.obstacle,
                "iou": m.iou,
                "height_error_m": _finite(m.height_error_m),
            }
            for m in surfaces
        ],
    }


def bench_terrain(
    repeats: int = 20,
    resolution_m: float = 0.02,
    scene_path: Path | None = None,
    scan: bool = False,
) -> dict[str, Any]:
    check_count("repeats", repeats, 3, 10_000)
    res = check_resolution(resolution_m)
    scene = load_scene(scene_path) if scene_path is not None else bench_scene()
    t0 = time.perf_counter()
    hm = rasterize_scene(scene, res)
    raster_s = time.perf_counter() - t0
    segment(hm)  # warm-up: imports, caches
    runs = [segment(hm) for _ in range(repeats)]
    totals = [r.timings_s["total"] for r in runs]
    median = statistics.median(totals)
    median_run = min(runs, key=lambda r: abs(r.timings_s["total"] - median))
    ny, nx = hm.shape
    result: dict[str, Any] = {
        "machine": machine_info(),
        "scene": scene.name,
        "size_m": [nx * res, ny * res],
        "cells": nx * ny,
        "resolution_m": res,
        "repeats": repeats,
        "rasterize_s": raster_s,
        "segment_median_s": median,
        "segment_min_s": min(totals),
        "segment_max_s": max(totals),
        "stages_s": {k: v for k, v in median_run.timings_s.items() if k != "total"},
        "surfaces": len(median_run.surfaces),
        "edges": len(median_run.edges),
        "obstacles": len(median_run.obstacles),
        "accuracy": _accuracy(median_run, scene),
    }
    if scan:
        t0 = time.perf_counter()
        s = scan_scene(scene, seed=0)
        t1 = time.perf_counter()
        g = heightmap_from_cloud(s.cloud, res, (scene.bounds.x_m, scene.bounds.y_m))
        t2 = time.perf_counter()
        terrain = segment(g.heightmap)
        result["scan"] = {
            **s.to_dict(),
            "scan_s": t1 - t0,
            "grid_s": t2 - t1,
            "segment_s": terrain.timings_s["total"],
            "observed_fraction": g.heightmap.observed_fraction,
            "accuracy": _accuracy(terrain, scene),
        }
    return result


def _mm(value: float | None) -> str:
    return "no match" if value is None else f"{value * 1e3:.1f} mm"


def format_terrain(r: dict[str, Any]) -> str:
    a = r["accuracy"]
    lines = [
        f"terrain segmentation: {r['scene']}, {r['size_m'][0]:g} m x {r['size_m'][1]:g} m at "
        f"{r['resolution_m'] * 100:g} cm ({r['cells']} cells), median of {r['repeats']} runs",
        f"  segment        median {r['segment_median_s'] * 1e3:.0f} ms "
        f"(min {r['segment_min_s'] * 1e3:.0f}, max {r['segment_max_s'] * 1e3:.0f}); "
        f"target 500 ms: {'met' if r['segment_median_s'] < 0.5 else 'MISSED'}",
        "  stages         " + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in r["stages_s"].items()),
        f"  rasterize      {r['rasterize_s'] * 1e3:.0f} ms (once)",
        f"  found          {r['surfaces']} surfaces, {r['edges']} edges, "
        f"{r['obstacles']} obstacles",
        f"  accuracy       {a['box_tops']} box tops: IoU >= {a['min_iou']:.3f}, height error "
        f"<= {_mm(a['max_height_error_m'])}",
        f"                 {a['jumpable_true_edges']} jumpable edge sides: coverage >= "
        f"{a['min_edge_coverage']:.2f}, dh error <= {_mm(a['max_edge_height_error_m'])}; "
        f"self-check {'ok' if a['check_ok'] else 'FAILED'}",
    ]
    lines.append(
        "                 per box (IoU, height error): "
        + ", ".join(
            f"{b['box']}{'*' if b['obstacle'] else ''} {b['iou']:.3f} {_mm(b['height_error_m'])}"
            for b in a["per_box"]
        )
        + " (* an obstacle)"
    )
    if "scan" in r:
        s = r["scan"]
        sa = s["accuracy"]
        ious = ", ".join(
            f"{b['box']} {b['iou']:.2f} {_mm(b['height_error_m'])}" for b in sa["per_box"]
        )
        lines += [
            f"  scan           {s['points']} points from {s['poses']} poses in {s['scan_s']:.2f} s,"
            f" gridded in {s['grid_s']:.2f} s ({100 * s['observed_fraction']:.0f} % observed),",
            f"                 segmented in {s['segment_s'] * 1e3:.0f} ms",
            f"                 per box (IoU, height error): {ious}",
        ]
    m = r["machine"]
    lines.append(
        f"  machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['date_utc']} UTC"
    )
    return "\n".join(lines)
