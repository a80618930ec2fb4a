"""``run_demo``: the main job, end to end, as a short sequence of named parts.

The robot model and its symbolic kinematics (checked against MuJoCo); the paper's rotational
jump optimised, simulated and animated; then the embedded course (data/demo_course.yaml, a
lateral jump out of a corridor, then a side-on landing on a shallow ledge) run as on a real
robot, from what it sees (`omnijump.mission`, as `omnijump run`): scanned with the
simulated depth camera at the start and at every stop and landing, the scans fused into one
map, planned on that map with RRT-Connect and robust jumps, replanned as the map grows, and
executed in MuJoCo (walking, each jump re-optimised at its take-off from the robot's actual
state, landing, walking on to the goal). Then, for comparison, the plan on the scene's own
map, each jump's feasible-set slices, and no plan with sagittal jumps only. Writes a folder
with the maps as they grew, what the robot did, the plots, a video of the run and a report.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omnijump.demo.course import load_course, plan_course_on_map, run_course_from_scans
from omnijump.demo.record import DemoRecord
from omnijump.demo.report import write_report
from omnijump.demo.rotational import robot_part, rotational_jump_part
from omnijump.files import check_output_path
from omnijump.plan import kernels as plan_kernels
from omnijump.robot.model import format_summary

MAX_KINEMATICS_ERROR = 1e-8


@dataclass(frozen=True)
class DemoResult:
    """What the demo found: its report (report.json's content), the path of report.md and
    the self-checks that failed (empty: every part passed)."""

    report: dict[str, Any]
    report_path: Path
    stand_image: Path
    failures: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.failures


def run_demo(out: str | Path, log: Callable[[str], None] = lambda line: None) -> DemoResult:
    """Run every part, writing into the folder ``out``; ``log`` gets each part's lines as
    that part ends."""
    out = check_output_path(out, "out", folder=True)
    out.mkdir(parents=True, exist_ok=True)
    rec = DemoRecord(out)

    # While the jump optimisation builds (`rotational_jump_part`; on a fresh machine its C
    # compile): up to the kernels' 45-50 s on a fresh clone, where the compiler leaves a core
    # idle (docs/BENCHMARKS.md, "The demo").
    kernels = plan_kernels.compile_beside()
    robot = robot_part(rec)
    log(format_summary(robot.summary))
    log(robot.check_line)
    jump = rotational_jump_part(robot.robot, rec)
    log("\n".join(jump.lines))

    kernels.join()  # the course's timings are its own
    course = load_course()
    run_lines, mission_report, run_report = run_course_from_scans(
        robot.robot, jump.problem, course, rec
    )
    log("\n".join(run_lines))
    map_lines, map_report = plan_course_on_map(course, rec)
    log("\n".join(map_lines))

    report = {
        "robot": robot.summary.to_dict(),
        "symbolic_check": robot.check.to_dict(),
        **jump.report,
        "course_mission": mission_report,
        "course_run": run_report,
        "course_map_plan": map_report,
        "timings_s": rec.timings_s,
        "images": rec.images,
    }
    sections = {"run": run_lines, "map": map_lines, "jump": jump.lines}
    report_path = write_report(out, report, sections, format_summary(robot.summary))
    failures = []
    if not robot.check.max_error < MAX_KINEMATICS_ERROR:  # also catches NaN
        failures.append(f"symbolic model disagrees with MuJoCo beyond {MAX_KINEMATICS_ERROR}")
    if not jump.ok:
        failures.append(
            "the rotational jump did not solve to a checked optimum or failed in simulation"
        )
    if not run_report.get("success"):
        failures.append(f"the course run failed: {run_report.get('failure_reason')}")
    return DemoResult(report, report_path, out / rec.images["stand"], tuple(failures))
