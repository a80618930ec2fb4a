"""``omnijump demo``: the main job, end to end as far as the pipeline reaches today.

Today: load the robot, check the symbolic model against MuJoCo, render the stand pose and
write a short report. Later stages (terrain, planning, jumps, execution) join here.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from omnijump.cli.robot import format_summary
from omnijump.errors import InvalidInputError

MAX_KINEMATICS_ERROR = 1e-8


def register(commands: Any) -> None:
    parser = commands.add_parser("demo", help="run the main job and write a report folder")
    parser.add_argument(
        "--out", type=Path, default=Path("omnijump_demo"), help="folder for the demo's results"
    )
    parser.set_defaults(handler=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    """Run the omnijump demo and write its results to a folder."""
    out: Path = args.out
    from omnijump.robot import SymbolicKinematics, load_robot
    from omnijump.robot.checks import compare_with_mujoco
    from omnijump.viz import render_pose

    if out.exists() and not out.is_dir():
        raise InvalidInputError("--out", str(out), "a folder (it exists as a file)")
    out.mkdir(parents=True, exist_ok=True)
    timings_s: dict[str, float] = {}

    t0 = time.perf_counter()
    robot = load_robot()
    timings_s["load_robot"] = time.perf_counter() - t0
    summary = robot.summary()
    print(format_summary(summary))

    t0 = time.perf_counter()
    kin = SymbolicKinematics(robot)
    timings_s["build_symbolic_kinematics"] = time.perf_counter() - t0
    check = compare_with_mujoco(kin, n_samples=20, seed=0)
    print(
        f"symbolic model vs MuJoCo at {check.n_samples} random states: max error "
        f"CoM {check.com_err_m:.1e} m, feet {check.foot_err_m:.1e} m, "
        f"angular momentum {check.angmom_err:.1e} kg m^2/s"
    )

    t0 = time.perf_counter()
    image = render_pose(robot, "stand", out / "stand.png")
    timings_s["render_stand"] = time.perf_counter() - t0

    report = {
        "robot": summary.to_dict(),
        "symbolic_check": check.to_dict(),
        "timings_s": timings_s,
        "images": {"stand": image.name},
    }
    (out / "report.json").write_text(json.dumps(report, indent=2))
    (out / "report.md").write_text(
        "# omnijump demo\n\n"
        "Stage reached: robot model and symbolic kinematics (terrain, planning and jumps "
        "are not built yet).\n\n"
        f"![stand pose]({image.name})\n\n```\n{format_summary(summary)}\n```\n\n"
        f"Symbolic kinematics vs MuJoCo, {check.n_samples} random states: CoM "
        f"{check.com_err_m:.1e} m, feet {check.foot_err_m:.1e} m, angular momentum "
        f"{check.angmom_err:.1e} kg m^2/s.\n\n"
        + "".join(f"- {k}: {v:.3f} s\n" for k, v in timings_s.items())
    )
    print(f"stand pose rendered: {image}")
    print(f"report: {(out / 'report.md').resolve()}")
    if not check.max_error < MAX_KINEMATICS_ERROR:  # also catches NaN
        print(
            f"symbolic model disagrees with MuJoCo beyond {MAX_KINEMATICS_ERROR}", file=sys.stderr
        )
        return 1
    return 0
