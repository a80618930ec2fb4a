"""``omnijump walk``: the simulated Mini Cheetah trots along a path in MuJoCo (convex MPC)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from omnijump.cli.args import parse_numbers
from omnijump.errors import InvalidInputError, OutputFileError
from omnijump.files import check_output_path

EXIT_NOT_REACHED = 1
EXIT_NEEDS_JUMPS = 3


def register(commands: Any) -> None:
    p = commands.add_parser(
        "walk",
        help="trot the simulated robot to a pose (convex MPC, path tracking)",
        description="Without a scene: flat ground, a straight path from --from (default the "
        "origin) to --to. With a scene: its boxes are simulated and the path is the planner's "
        "walk from the scene's start (exit 3 if the target needs a jump). Exit 0 when the "
        "robot stops within 3 cm and 5 deg of the target, 1 otherwise, 2 for bad input.",
    )
    p.add_argument("scene", type=Path, nargs="?", default=None, help="a scene (.yaml)")
    p.add_argument("--to", required=True, help="target CoM pose x,y,yaw (m, m, rad)")
    p.add_argument("--from", dest="start", default=None, help="start pose x,y,yaw (no scene)")
    p.add_argument("--speed-mps", type=float, default=0.25, help="walking speed (<= 0.6)")
    p.add_argument("--video", type=Path, default=None, help="animation (.mp4 or .gif)")
    p.add_argument(
        "--video-size", default="1280x720", help="the video's WIDTHxHEIGHT in pixels (1280x720)"
    )
    p.add_argument("--json", action="store_true", help="end with one JSON object")
    p.set_defaults(handler=run_walk)


def _pose(text: str, flag: str) -> tuple[float, float, float]:
    x, y, yaw = parse_numbers(flag, text, 3, "x,y,yaw: three numbers (m, m, rad)", limit=1000)
    return x, y, yaw


def run_walk(args: argparse.Namespace) -> int:
    from omnijump.robot import load_robot
    from omnijump.sim.scene import build_scene
    from omnijump.viz.sim_video import parse_video_size
    from omnijump.walk.tracker import MAX_SPEED_MPS, walk_path

    target = _pose(args.to, "--to")
    if not (math.isfinite(args.speed_mps) and 0.05 <= args.speed_mps <= MAX_SPEED_MPS):
        raise InvalidInputError(
            "--speed-mps", args.speed_mps, f"a speed in [0.05, {MAX_SPEED_MPS}]"
        )
    video_size = parse_video_size(args.video_size)
    if args.video is not None:
        check_output_path(args.video, "--video", suffixes=(".mp4", ".gif"))
    robot = load_robot()
    boxes: tuple[Any, ...] = ()
    if args.scene is None:
        start = _pose(args.start, "--from") if args.start else (0.0, 0.0, 0.0)
        waypoints = [start, target]
    else:
        if args.start is not None:
            raise InvalidInputError("--from", args.start, "no --from with a scene (it has a start)")
        # The planner (OMPL, the classifier) only for a walk across a scene.
        from omnijump.plan import PlanOptions, WalkSegment, plan_scene
        from omnijump.terrain import load_scene

        scene = load_scene(args.scene)
        boxes = scene.boxes
        result = plan_scene(scene, PlanOptions(goal_xy=target[:2], goal_yaw_rad=target[2]))
        if result.plan is None:
            print(f"no walk to the target: {result.reason}")
            return EXIT_NEEDS_JUMPS
        if result.plan.jumps:
            print(f"the target needs {result.plan.jumps} jump(s): use omnijump plan")
            return EXIT_NEEDS_JUMPS
        waypoints = [
            w for s in result.plan.segments if isinstance(s, WalkSegment) for w in s.waypoints
        ]
    model = build_scene(robot, boxes)
    res = walk_path(robot, waypoints, args.speed_mps, model=model)
    print(
        f"walk {'reached' if res.reached else 'did not reach'} the target in "
        f"{res.sim_time_s:.1f} s simulated ({res.real_time_factor:.2f}x real time): final error "
        f"{res.final_pose_error_m * 100:.1f} cm, {math.degrees(res.final_yaw_error_rad):.1f} deg; "
        f"tracking RMS {res.tracking_rms_m * 100:.1f} cm"
    )
    if args.video is not None:
        from omnijump.viz.sim_video import render_video

        try:
            video = render_video(
                robot, res.t_s, res.qpos, args.video,
                boxes=boxes, fps=20, width=video_size[0], height=video_size[1], distance_m=2.2,
            )  # fmt: skip
        except OutputFileError:  # a full disk: the walk's result is still worth its line
            if args.json:
                print(json.dumps(res.to_dict()))
            raise
        print(f"video: {video}")
    if args.json:
        print(json.dumps(res.to_dict()))
    return 0 if res.reached else EXIT_NOT_REACHED
