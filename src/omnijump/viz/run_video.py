"""The video of an executed plan: the robot's trace with the walks sped up, the camera
following the robot, the plan's path drawn in the world."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from omnijump.execute.executor import ExecutionResult
from omnijump.plan.plan import Plan
from omnijump.robot.model import Robot
from omnijump.terrain.scene_file import Scene
from omnijump.viz.plan_path import plan_lines
from omnijump.viz.sim_video import DEFAULT_VIDEO_SIZE, OverlayLines, render_video

# The plan's colours in the videos, as in the viewer: walks white, jumps magenta, take-off
# footprints yellow, landing footprints green.
PATH_RGBA = {
    "walk": (1.0, 1.0, 1.0, 1.0),
    "jump": (0.90, 0.16, 0.78, 1.0),
    "takeoff": (1.0, 0.90, 0.0, 1.0),
    "landing": (0.0, 0.86, 0.35, 1.0),
}


def plan_overlay(plan: Plan) -> list[OverlayLines]:
    """A plan's path, jumps and footprints as lines for `render_video`."""
    return [
        OverlayLines(
            part.segments_world_m, PATH_RGBA[part.kind], 0.008 if part.kind == "walk" else 0.01
        )
        for part in plan_lines(plan)
    ]


def render_run(
    robot: Robot,
    result: ExecutionResult,
    scene: Scene,
    path: str | Path,
    *,
    plan: Plan | None = None,
    size: tuple[int, int] = DEFAULT_VIDEO_SIZE,
    fps: int = 15,
    walk_speedup: float = 3.0,
    azimuth_deg: float = -110.0,
) -> Path:
    """An animation of an execution: jumps in real time, walks ``walk_speedup`` times faster
    (a plan is mostly walking; rendering costs a frame at a time), ``size`` (width, height)
    pixels. The camera follows the robot, looking down 30 deg from ``azimuth_deg`` (-110:
    from the +y side, over walls along x); ``plan``'s path is drawn on the terrain."""
    t = np.array(result.trace.t_s)
    qpos = np.array(result.trace.qpos)
    # Video time: the simulated time with the walks compressed.
    rate = np.full(t.size, 1.0 / walk_speedup)
    for t0, t1 in result.jump_windows_s:
        rate[(t >= t0) & (t <= t1)] = 1.0
    video_t = np.concatenate([[0.0], np.cumsum(rate[1:] * np.diff(t))]) if t.size else t
    return render_video(
        robot, video_t, qpos, path,
        boxes=scene.boxes, fps=fps, width=size[0], height=size[1], distance_m=2.6,
        azimuth_deg=azimuth_deg, elevation_deg=-30.0,
        overlay=plan_overlay(plan) if plan is not None else (), follow_height=True,
    )  # fmt: skip
