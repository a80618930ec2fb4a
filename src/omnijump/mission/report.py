"""A mission's report: the map as it grew (a few snapshots), the final plan over the final
map, report.json (every figure) and report.md (to read), and optionally a video of the run."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from omnijump.files import atomic_write_text, check_output_path
from omnijump.mission.run import MissionOptions, MissionResult, run_mission
from omnijump.terrain.plot import plot_terrain
from omnijump.terrain.scene_file import Scene
from omnijump.viz.plan_plot import plot_plan

MAX_SNAPSHOTS = 5  # the first map, the last and evenly between


def snapshot_indices(n: int, most: int = MAX_SNAPSHOTS) -> list[int]:
    """Which of ``n`` snapshots to draw: at most ``most``, the first and the last among them."""
    if n <= most:
        return list(range(n))
    return sorted({round(k * (n - 1) / (most - 1)) for k in range(most)})


def plot_snapshots(result: MissionResult, folder: Path) -> dict[str, str]:
    """Draw the map as it grew (a few snapshots, `snapshot_indices`) and the final plan over
    the final map into ``folder``; their report keys and file names."""
    images: dict[str, str] = {}
    for n, k in enumerate(snapshot_indices(len(result.snapshots))):
        snap = result.snapshots[k]
        name = f"map_{n + 1}.png"
        title = (
            f"map {n + 1}: {snap.fused.scans} scans, {snap.fused.cells_known} cells known "
            f"(light: unknown); planned after: {snap.label[:60]}"
        )
        plot_terrain(snap.terrain, folder / name, scene=None, title=title)
        images[f"map_{n + 1}"] = name
    if result.final_plan is not None:
        plot_plan(result.final_terrain, result.final_plan, folder / "final_plan.png")
        images["final_plan"] = "final_plan.png"
    return images


def write_mission_report(
    result: MissionResult, scene: Scene, out: str | Path, lines: list[str]
) -> dict[str, Any]:
    """Write the images, report.json and report.md into the folder ``out``; the report."""
    folder = check_output_path(out, "out", folder=True)
    folder.mkdir(parents=True, exist_ok=True)
    images = plot_snapshots(result, folder)
    if result.final_plan is not None:
        result.final_plan.save(folder / "plan.json")
    report = result.to_dict() | {"scene": scene.name, "images": images}
    atomic_write_text(folder / "report.json", json.dumps(report, indent=2))
    atomic_write_text(folder / "report.md", "\n".join(_markdown(report, lines)))
    return report


def _markdown(report: dict[str, Any], lines: list[str]) -> list[str]:
    outcome = (
        "**reached the goal**"
        if report["success"]
        else f"**did not reach the goal** ({report['failure_reason']})"
    )
    md = [
        f"# omnijump run: {report['scene']}\n",
        f"Planned from the robot's own scans only: {outcome} after {report['replans']} "
        f"replans and {report['scans']} scans; {report['map_cells_known']} map cells known at "
        f"the end; {report['plans_verified_on_truth']} of {report['plans_made']} plans verified "
        f"on the scene's ground truth (which the planner never saw); "
        f"{report['wall_time_s']:.1f} s.\n",
        "## Stage times (s)\n",
        "| stage | s |",
        "|---|---|",
        *[f"| {k} | {v:.2f} |" for k, v in report["stage_times_s"].items()],
        "",
        "## Plans\n",
        "| # | why | to | found | jumps | verified on truth |",
        "|---|---|---|---|---|---|",
        *[
            f"| {k + 1} | {p['why'][:80]} | {p['target']} | {p['found']} | {p['jumps']} | "
            f"{p['truth_ok']} |"
            for k, p in enumerate(report["plans"])
        ],
        "",
        "## The map as it grew\n",
    ]
    for name, path in report["images"].items():
        md.append(f"![{name}]({path})\n")
    md += ["## Log\n", *[f"    {line}" for line in lines], ""]
    return md


def run_scene(
    scene: Scene,
    options: MissionOptions | None = None,
    out: str | Path | None = None,
    log: Callable[[str], None] = lambda line: None,
) -> tuple[MissionResult, dict[str, Any]]:
    """`run_mission` on ``scene``, its report written into ``out`` (None: none written);
    the result and the report (report.json's content)."""
    folder = check_output_path(out, "out", folder=True) if out is not None else None
    lines: list[str] = []

    def say(line: str) -> None:
        lines.append(line)
        log(line)

    result = run_mission(scene, options, log=say)
    if folder is None:
        return result, result.to_dict() | {"scene": scene.name}
    return result, write_mission_report(result, scene, folder, lines)
