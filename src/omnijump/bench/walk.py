"""``omnijump bench walk``: path tracking of the trotting robot in MuJoCo.

The path: 1 m forward, a 90 deg turn in place, 1 m to the left, a turn back, 1 m forward
(3 m in all), at 0.25 m/s (the paper's speed) and at 0.5 m/s, on flat ground with the full
model; then a lateral push of 4 N s on the trunk while trotting. Tracking RMS is the CoM's
distance to the path, sampled at the controller's 33 Hz while it walks.
"""

from __future__ import annotations

import math
from typing import Any

from omnijump.bench.common import machine_info
from omnijump.robot import load_robot
from omnijump.walk.tracker import walk_path

PATH_3M = [
    (0.0, 0.0, 0.0),
    (1.0, 0.0, 0.0),
    (1.0, 0.0, math.pi / 2),
    (1.0, 1.0, math.pi / 2),
    (1.0, 1.0, 0.0),
    (2.0, 1.0, 0.0),
]


def bench_walk(speeds: tuple[float, ...] = (0.25, 0.5)) -> dict[str, Any]:
    import numpy as np

    robot = load_robot()
    runs = {}
    for v in speeds:
        runs[f"{v:g}"] = walk_path(robot, PATH_3M, v).to_dict()
    push = walk_path(robot, PATH_3M[:2], 0.25, push=(2.0, np.array([0.0, 4.0, 0.0])))
    first = runs[f"{speeds[0]:g}"]
    return {
        "tracking_rms_m": first["tracking_rms_m"],
        "final_pose_error_m": first["final_pose_error_m"],
        "final_yaw_error_rad": first["final_yaw_error_rad"],
        "real_time_factor": min(r["real_time_factor"] for r in runs.values()),
        "reached": all(r["reached"] for r in runs.values()),
        "runs": runs,
        "push_4ns": push.to_dict(),
        "machine": machine_info(),
    }


def format_walk(r: dict[str, Any]) -> str:
    lines = ["walking a 3 m path with two 90 deg turns (flat ground, full model):"]
    for v, run in r["runs"].items():
        lines.append(
            f"  {v} m/s: {'reached' if run['reached'] else 'NOT reached'}, tracking RMS "
            f"{run['tracking_rms_m'] * 100:.2f} cm (target <= 3 cm), stop error "
            f"{run['final_pose_error_m'] * 100:.2f} cm / "
            f"{math.degrees(run['final_yaw_error_rad']):.2f} deg (targets 3 cm / 5 deg), "
            f"{run['sim_time_s']:.1f} s simulated at "
            f"{run['real_time_factor']:.2f}x real time (target >= 1)"
        )
    p = r["push_4ns"]
    outcome = "recovered, reached" if p["reached"] else "failed"
    lines.append(f"  pushed sideways 4 N s while trotting: {outcome}")
    m = r["machine"]
    lines.append(f"  machine: {m['cpu']} ({m['cores']} cores), {m['date_utc']}")
    return "\n".join(lines)
