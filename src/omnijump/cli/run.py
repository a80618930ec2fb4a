"""``omnijump run``: the whole job on a scene the planner never sees (maps from scans only)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

EXIT_FAILED = 1


def register(commands: Any) -> None:
    p = commands.add_parser(
        "run",
        help="reach a scene's goal planning only on the robot's own depth scans",
        description="The scene drives only the simulator. The robot scans with its depth "
        "camera at the start, at each stop, turn and take-off and after each landing; the "
        "scans are fused into one height map (unknown cells never walkable); the planner sees "
        "only that map, replans from where the robot stands when the map changes what the plan "
        "relies on, and explores towards a goal it has not seen. Exit 0 when the robot reaches "
        "the goal, 1 when it does not, 2 for bad input.",
    )
    p.add_argument("scene", type=Path, help="the scene (.yaml) the simulator runs")
    p.add_argument("--out", type=Path, default=None, help="folder for the report and images")
    p.add_argument("--seed", type=int, default=0, help="seed of the scans and the planner")
    p.add_argument(
        "--fast", action="store_true",
        help="place the robot at each segment's end instead of simulating its dynamics",
    )  # fmt: skip
    p.add_argument("--max-replans", type=int, default=12, help="replanning budget")
    p.add_argument("--pose-noise-m", type=float, default=0.0, help="scan pose error sigma (m)")
    p.add_argument(
        "--pose-noise-rad", type=float, default=0.0, help="scan pose yaw error sigma (rad)"
    )
    p.add_argument("--json", action="store_true", help="end with one JSON object")
    p.set_defaults(handler=run_run)


def run_run(args: argparse.Namespace) -> int:
    # MuJoCo, CasADi and the planner load here, not at ``omnijump --help``.
    from omnijump.mission import MissionOptions, run_scene
    from omnijump.terrain import load_scene

    options = MissionOptions(
        execution="kinematic" if args.fast else "sim", seed=args.seed,
        max_replans=args.max_replans, pose_noise_m=args.pose_noise_m,
        pose_noise_rad=args.pose_noise_rad,
    )  # fmt: skip
    scene = load_scene(args.scene)
    result, report = run_scene(scene, options, args.out, log=lambda line: print(line, flush=True))
    outcome = "reached the goal" if result.success else f"failed: {result.failure_reason}"
    ok, made = result.truth_verified
    print(
        f"{outcome}; {result.replans} replans, {result.scans} scans, {result.map_cells_known} "
        f"cells known, {ok}/{made} plans verified on the ground truth, {result.wall_time_s:.1f} s"
    )
    if args.out is not None:
        print(f"report: {(args.out / 'report.md').resolve()}")
    if args.json:
        print(json.dumps(report))
    return 0 if result.success else EXIT_FAILED
