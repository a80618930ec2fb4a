"""``omnijump robot info|render``: inspect and render the robot model."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from omnijump.robot import load_robot
from omnijump.robot.model import RobotSummary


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


def format_summary(s: RobotSummary) -> str:
    def triple(values: list[float], fmt: str) -> str:
        return " / ".join(format(v, fmt) for v in values)

    ranges = ", ".join(
        f"{kind} [{lo:+.2f}, {hi:+.2f}]"
        for kind, (lo, hi) in zip(("abad", "hip", "knee"), s.joint_range_rad, strict=True)
    )
    hips = ", ".join(f"({x:+.3f}, {y:+.3f}, {z:+.3f})" for x, y, z in s.hip_pos_trunk_m)
    lines = [
        "Mini Cheetah",
        f"  model file          {s.mjcf_path}",
        f"  total mass          {s.total_mass_kg:.3f} kg (trunk {s.trunk_mass_kg:.3f} kg)",
        f"  abad offset         {s.abad_offset_m:.3f} m",
        f"  thigh / shank       {s.thigh_length_m:.3f} m / {s.shank_length_m:.3f} m "
        f"(foot {s.knee_offset_y_m:.3f} m outward, radius {s.foot_radius_m:.3f} m)",
        f"  abad joints (trunk) {hips}  [FR, FL, HR, HL]",
        f"  joint limits        {ranges} rad",
        f"  torque limits       {triple(s.torque_limit_nm, '.1f')} N m (abad / hip / knee)",
        f"  gear ratios         {triple(s.gear_ratio, '.2f')}",
        f"  no-load speed       {triple(s.no_load_speed_rad_s, '.1f')} rad/s",
        f"  rotor armature      {triple(s.armature_kgm2, '.6f')} kg m^2",
        f"  stand               trunk at {s.stand_height_m:.4f} m, "
        f"feet {s.stand_foot_below_hip_m:.3f} m below the hips",
        f"  poses               {', '.join(s.keyframes)}",
    ]
    return "\n".join(lines)


def run_info(args: argparse.Namespace) -> int:
    summary = load_robot(args.mjcf).summary()
    print(format_summary(summary))
    if args.json:
        print(json.dumps(summary.to_dict()))
    return 0


def run_render(args: argparse.Namespace) -> int:
    from omnijump.viz import render_pose

    path = render_pose(
        load_robot(args.mjcf), args.pose, args.out, width=args.width, height=args.height
    )
    print(f"wrote {path}")
    return 0
