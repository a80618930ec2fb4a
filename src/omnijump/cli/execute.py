"""``omnijump execute``: run a plan on the simulated robot (walks, re-optimised jumps)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from omnijump.errors import InvalidInputError, OutputFileError

EXIT_FAILED = 1


def register(commands: Any) -> None:
    p = commands.add_parser(
        "execute",
        help="execute a plan in MuJoCo: walk, re-optimise each jump at take-off, jump",
        description="Walks each walk segment with the walking controller; at each take-off "
        "re-optimises the jump from the robot's actual state (warm-started from the planned "
        "jump) and executes it; after landing stands and walks on. Noise: each take-off pose "
        "is displaced by Gaussian draws (--noise-pos-m per axis, --noise-yaw-rad), friction and "
        "motors scaled. Exit 0 when the robot reaches the goal with every jump landed, 1 when "
        "it does not, 2 for bad input.",
    )
    p.add_argument("plan", type=Path, help="a plan (.json, from omnijump plan)")
    p.add_argument("--scene", type=Path, required=True, help="the scene the plan is for (.yaml)")
    p.add_argument("--noise-pos-m", type=float, default=0.0, help="take-off displacement (m)")
    p.add_argument("--noise-yaw-rad", type=float, default=0.0, help="take-off yaw error (rad)")
    p.add_argument("--noise-friction-frac", type=float, default=0.0, help="friction change")
    p.add_argument("--noise-motor-frac", type=float, default=0.0, help="motor strength change")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise draws")
    p.add_argument("--speed-mps", type=float, default=0.25, help="walking speed (<= 0.6)")
    p.add_argument("--video", type=Path, default=None, help="animation of the run (.mp4/.gif)")
    p.add_argument(
        "--video-size", default="1280x720", help="the video's WIDTHxHEIGHT in pixels (1280x720)"
    )
    p.add_argument(
        "--record",
        type=Path,
        default=None,
        help="the run's file (.npz) for omnijump view: states, plan, scene, planned CoM",
    )
    p.add_argument("--json", action="store_true", help="end with one JSON object")
    p.set_defaults(handler=run_execute)


def run_execute(args: argparse.Namespace) -> int:
    # MuJoCo, CasADi and the planner load here, not at ``omnijump --help``.
    from omnijump.execute import PlanExecutor
    from omnijump.execute.record import RunRecord
    from omnijump.files import check_output_path
    from omnijump.plan import Plan
    from omnijump.robot import load_robot
    from omnijump.sim import Perturbation
    from omnijump.terrain import load_scene, rasterize_scene, segment
    from omnijump.viz.run_video import render_run
    from omnijump.viz.sim_video import check_video_path, parse_video_size
    from omnijump.walk.tracker import MAX_SPEED_MPS

    # One sigma for both axes: a plan's take-offs face every way, so no axis is special.
    perturbation = Perturbation(
        pos_x_m=args.noise_pos_m, pos_y_m=args.noise_pos_m, yaw_rad=args.noise_yaw_rad,
        friction_frac=args.noise_friction_frac, motor_strength_frac=args.noise_motor_frac,
        seed=args.seed,
    )  # fmt: skip
    if not (math.isfinite(args.speed_mps) and 0.05 <= args.speed_mps <= MAX_SPEED_MPS):
        raise InvalidInputError(
            "--speed-mps", args.speed_mps, f"a speed in [0.05, {MAX_SPEED_MPS}]"
        )
    video_size = parse_video_size(args.video_size)
    if args.video is not None:
        check_video_path(args.video)
    if args.record is not None:
        check_output_path(args.record, "record", suffixes=(".npz",))
    plan = Plan.load(args.plan)
    scene = load_scene(args.scene)
    # A plan run on another scene walks into walls: check it against this one first.
    check = plan.verify(segment(rasterize_scene(scene)), check_jfa=False)
    if not check.ok:
        raise InvalidInputError(
            "plan", str(args.plan), f"a plan for {args.scene} ({check.problems[0]})"
        )
    robot = load_robot()
    executor = PlanExecutor(robot, scene, speed_mps=args.speed_mps)
    print(f"executing {args.plan}: {len(plan.segments)} segments, {plan.jumps} jumps")
    result = executor.execute(plan, perturbation, log=lambda line: print(f"  {line}", flush=True))
    outcome = "reached the goal" if result.success else f"failed: {result.failure_reason}"
    print(
        f"{outcome}; {result.jumps_ok}/{result.n_jumps} jumps landed, "
        f"{result.sim_time_s:.1f} s simulated in {result.wall_time_s:.1f} s"
    )
    summary = result.to_dict()
    if args.record is not None:
        record = RunRecord.of_run(robot, plan, scene, result, executor.nominal).save(args.record)
        print(f"run file: {record} (omnijump view {record})")
        summary["record"] = str(record)
    if args.video is not None:
        try:
            video = render_run(robot, result, scene, args.video, plan=plan, size=video_size)
        except OutputFileError:  # a full disk: the run's result is still worth its line
            if args.json:
                print(json.dumps(summary))
            raise
        print(f"video: {video}")
        summary["video"] = str(video)
    if args.json:
        print(json.dumps(summary))
    return 0 if result.success else EXIT_FAILED
