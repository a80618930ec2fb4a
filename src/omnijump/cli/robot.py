"""``omnijump robot info|render``: inspect and render the robot model."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from omnijump.files import check_output_path
from omnijump.robot import load_robot
from omnijump.robot.model import format_summary


def register(commands: Any) -> None:
    group = commands.add_parser("robot", help="inspect and render the robot model")
    sub = group.add_subparsers(title="robot commands", metavar="COMMAND", required=True)

    info = sub.add_parser("info", help="mass, link lengths, joint and torque limits")
    info.add_argument("--json", action="store_true", help="end with one JSON object of all figures")
    _add_mjcf(info)
    info.set_defaults(handler=run_info)

    render = sub.add_parser("render", help="render the robot in a pose, headless, to a PNG")
    render.add_argument("--pose", default="stand", help="a pose of the model: stand or fold")
    render.add_argument("--out", type=Path, default=Path("stand.png"), help="PNG file to write")
    render.add_argument("--width", type=int, default=800, help="image width in pixels")
    render.add_argument("--height", type=int, default=600, help="image height in pixels")
    _add_mjcf(render)
    render.set_defaults(handler=run_render)


def _add_mjcf(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--mjcf", type=Path, default=None, help="robot MJCF to use instead of the packaged one"
    )


def run_info(args: argparse.Namespace) -> int:
    summary = load_robot(args.mjcf).summary()
    print(format_summary(summary))
    if args.json:
        print(json.dumps(summary.to_dict()))
    return 0


def run_render(args: argparse.Namespace) -> int:
    from omnijump.viz import render_pose

    check_output_path(args.out, "--out", suffixes=(".png",))
    path = render_pose(
        load_robot(args.mjcf), args.pose, args.out, width=args.width, height=args.height
    )
    print(f"wrote {path}")
    return 0
