"""``omnijump bench scans``: plans made from the robot's own scans, checked on ground truth.

Each scene runs as `omnijump run` does (`omnijump.mission.run_mission`): the robot scans at
the start and at each stop, the planner sees only the fused map, replans as it grows and
explores towards an unseen goal. By default the robot is placed kinematically at each
segment's end (``execution="kinematic"``: the mapping and planning loop without the
dynamics; ``"sim"`` runs MuJoCo). Every plan made is read on the scene's ground truth and
verified there with J_FA (`Plan.verify`). Figures: per scene, whether the goal was reached,
the replans, scans, known cells, the plans made and verified on the truth, the time; over
all scenes, the fraction of plans verified on the truth and of goals reached.
"""

from __future__ import annotations

import time
from importlib import resources
from pathlib import Path
from typing import Any

from omnijump.bench.common import machine_info
from omnijump.mission import MissionOptions, run_mission
from omnijump.terrain.scene_file import load_scene


def default_scenes() -> list[Path]:
    """The demo course (shipped) and the repository's example scenes (scenes/*.yaml) where
    they are found."""
    course = Path(str(resources.files("omnijump") / "data" / "demo_course.yaml"))
    return [course, *sorted(Path("scenes").glob("*.yaml"))]


def bench_scans(scenes: list[Path], seed: int = 0, execution: str = "kinematic") -> dict[str, Any]:
    """Run each scene from scans only; the figures (module docstring)."""
    options = MissionOptions(execution=execution, seed=seed)
    loaded = [load_scene(p) for p in scenes]  # every file checked before the first run
    rows: list[dict[str, Any]] = []
    started = time.perf_counter()
    for path, scene in zip(scenes, loaded, strict=True):
        r = run_mission(scene, options)
        ok, made = r.truth_verified
        rows.append({
            "scene": scene.name, "file": str(path), "success": r.success,
            "failure_reason": r.failure_reason, "replans": r.replans, "scans": r.scans,
            "map_cells_known": r.map_cells_known, "plans_made": made,
            "plans_verified_on_truth": ok, "wall_time_s": round(r.wall_time_s, 3),
            "stage_times_s": {k: round(v, 3) for k, v in r.stage_times_s.items()},
            "truth_problems": [p.truth_problem for p in r.plans if p.truth_ok is False],
        })  # fmt: skip
    made = sum(r["plans_made"] for r in rows)
    verified = sum(r["plans_verified_on_truth"] for r in rows)
    return {
        "machine": machine_info(), "execution": execution, "seed": seed, "scenes": rows,
        "plans_made": made, "plans_verified_on_truth": verified,
        "verified_fraction": round(verified / made, 4) if made else None,
        "goals_reached": sum(r["success"] for r in rows), "scene_count": len(rows),
        "wall_time_s": round(time.perf_counter() - started, 3),
    }  # fmt: skip


def format_scans(results: dict[str, Any]) -> str:
    lines = [
        f"plans from scans only ({results['execution']} execution, seed {results['seed']}):",
        f"  {'scene':<20} {'goal':>6} {'replans':>7} {'scans':>5} {'known':>7} "
        f"{'verified':>9} {'time s':>7}",
    ]
    for r in results["scenes"]:
        lines.append(
            f"  {r['scene']:<20} {'yes' if r['success'] else 'no':>6} {r['replans']:>7} "
            f"{r['scans']:>5} {r['map_cells_known']:>7} "
            f"{r['plans_verified_on_truth']:>4}/{r['plans_made']:<4} {r['wall_time_s']:>7.1f}"
        )
        if not r["success"]:
            lines.append(f"    not reached: {r['failure_reason']}")
        for problem in r["truth_problems"]:
            lines.append(f"    a plan failed on the ground truth: {problem}")
    frac = results["verified_fraction"]
    lines.append(
        f"  plans verified on the ground truth: {results['plans_verified_on_truth']}/"
        f"{results['plans_made']}"
        + (f" ({100 * frac:.0f} %)" if frac is not None else "")
        + f"; goals reached {results['goals_reached']}/{results['scene_count']}; "
        f"{results['wall_time_s']:.1f} s"
    )
    return "\n".join(lines)
