"""The demo's report: report.json (every figure) and report.md (to read)."""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Any

from omnijump.files import atomic_write_text


def write_report(
    out: Path,
    report: dict[str, Any],
    sections: dict[str, list[str]],
    robot_text: str,
) -> Path:
    """Write report.json and report.md into ``out``; the path of report.md.

    ``sections`` holds the printed lines of each part ("run", "map", "jump");
    ``robot_text`` the robot's summary as printed.
    """
    atomic_write_text(out / "report.json", json.dumps(report, indent=2))
    return atomic_write_text(
        out / "report.md", "\n".join(_markdown(out, report, sections, robot_text))
    )


def _indented(lines: list[str]) -> str:
    return "\n".join(f"    {line}" for line in lines) + "\n"


def _viewer_line(out: Path) -> list[str]:
    """How to see the run in 3-D (`omnijump view`), where the demo wrote its run file."""
    if not (out / "run.npz").is_file():
        return []
    return [
        "In 3-D, in a browser (terrain, plan, footprints, the robot along the run with a "
        "time slider, planned and realised CoM): "
        f"`omnijump view {shlex.quote(str(out.resolve()))}`\n"
    ]


def _markdown(
    out: Path, report: dict[str, Any], sections: dict[str, list[str]], robot_text: str
) -> list[str]:
    images: dict[str, str] = report["images"]
    mission, run = report["course_mission"], report["course_run"]
    check = report["symbolic_check"]
    outcome = (
        "**reached the goal**"
        if run.get("success")
        else f"**did not reach the goal** ({run.get('failure_reason')})"
    )
    md = [
        "# omnijump demo\n",
        f"The course, planned only on the robot's own depth scans: the simulated Mini Cheetah "
        f"{outcome} after {mission['replans']} replans and {mission['scans']} scans; "
        f"{run.get('jumps_ok', 0)}/{run.get('jumps', 0)} jumps landed, "
        f"{run.get('sim_time_s', 0.0):.1f} s simulated; {mission['plans_verified_on_truth']} "
        f"of {mission['plans_made']} plans verified on the scene's ground truth, which the "
        "planner never saw.\n",
        f"Video of the run: [{images.get('course_run_video', '(none)')}]"
        f"({images.get('course_run_video', '')})\n",
        *_viewer_line(out),
        "## The course from the robot's scans\n",
        _indented(sections["run"]),
    ]
    md += _pictures(
        images, (*sorted(k for k in images if k.startswith("course_map_")), "course_final_plan")
    )
    md += ["## The course on the scene's own map (for comparison)\n", _indented(sections["map"])]
    md += _pictures(
        images,
        ("course_plan_on_map", *sorted(k for k in images if k.startswith("course_jump_"))),
    )
    md += [
        "## The robot and one jump (the paper's rotational jump, Fig. 4)\n",
        f"![stand pose]({images['stand']})\n",
        f"```\n{robot_text}\n```\n",
        _indented(sections["jump"]),
    ]
    jump_keys = (
        "feasible_set_slices",
        "rotational_jump",
        "rotational_jump_tracking",
        "rotational_jump_animation",
    )
    md += _pictures(images, jump_keys)
    md.append(
        f"Symbolic kinematics vs MuJoCo, {check['n_samples']} random states: CoM "
        f"{check['com_err_m']:.1e} m, feet {check['foot_err_m']:.1e} m, angular momentum "
        f"{check['angmom_err']:.1e} kg m^2/s.\n"
    )
    md.append("## Timing of every stage (wall clock, this machine)\n")
    md.append("".join(f"- {k}: {v:.3f} s\n" for k, v in report["timings_s"].items()))
    return md


def _pictures(images: dict[str, str], keys: tuple[str, ...]) -> list[str]:
    return [f"![{key.replace('_', ' ')}]({images[key]})\n" for key in keys if key in images]
