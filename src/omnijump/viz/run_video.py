"""The video of an executed plan: the robot's trace with the walks sped up."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from omnijump.execute.executor import ExecutionResult
from omnijump.robot.model import Robot
from omnijump.terrain.scene_file import Scene
from omnijump.viz.sim_video import render_video


def render_run(
    robot: Robot,
    result: ExecutionResult,
    scene: Scene,
    path: str | Path,
    fps: int = 15,
    walk_speedup: float = 3.0,
    azimuth_deg: float = -110.0,
) -> Path:
    """An animation of an execution: jumps in real time, walks ``walk_speedup`` times faster
    (a plan is mostly walking; rendering costs a frame at a time). The camera looks down
    30 deg from ``azimuth_deg`` (-110: from the +y side, over walls along x)."""
    t = np.array(result.trace.t_s)
    qpos = np.array(result.trace.qpos)
    # Video time: the simulated time with the walks compressed.
    rate = np.full(t.size, 1.0 / walk_speedup)
    for t0, t1 in result.jump_windows_s:
        rate[(t >= t0) & (t <= t1)] = 1.0
    video_t = np.concatenate([[0.0], np.cumsum(rate[1:] * np.diff(t))]) if t.size else t
    return render_video(
        robot, video_t, qpos, path,
        boxes=scene.boxes, fps=fps, width=416, height=312, distance_m=2.6,
        azimuth_deg=azimuth_deg, elevation_deg=-30.0,
    )  # fmt: skip
