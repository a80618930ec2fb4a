"""Videos worth watching: 1280 x 720 unless told (``--video-size WxH``, checked), the plan's
path drawn into the world, the camera following the robot."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from omnijump.errors import InvalidInputError
from omnijump.plan import JumpSegment, Plan, PlanOptions, PlanSettings, plan_scene
from omnijump.robot import Robot
from omnijump.terrain import load_scene
from omnijump.viz.plan_path import plan_lines
from omnijump.viz.run_video import PATH_RGBA, plan_overlay, render_run
from omnijump.viz.sim_video import (
    DEFAULT_VIDEO_SIZE,
    OverlayLines,
    parse_video_size,
    render_video,
)

SCENES = Path(__file__).parent.parent / "scenes"


def test_video_size_is_width_x_height_in_the_renderers_range() -> None:
    assert DEFAULT_VIDEO_SIZE == (1280, 720)
    assert inspect.signature(render_run).parameters["size"].default == (1280, 720)
    assert parse_video_size("1280x720") == (1280, 720)
    assert parse_video_size("640X360") == (640, 360)
    for bad in ("1280", "1280x", "x720", "axb", "1280x720x3", "8x720", "1280x5000", "-640x480"):
        with pytest.raises(InvalidInputError, match="video_size"):
            parse_video_size(bad)


def magenta(rgb: np.ndarray) -> int:
    r, g, b = (rgb[..., k].astype(int) for k in range(3))
    return int(np.count_nonzero((r > 150) & (b > 130) & (g < 90)))


def hips(rgb: np.ndarray) -> np.ndarray:
    """Where the robot's orange-red hip motors are."""
    r, g, b = (rgb[..., k].astype(int) for k in range(3))
    return (r > 90) & (r > 2.5 * g) & (r > 2.5 * b)


def test_overlay_lines_are_drawn_into_the_world(robot: Robot, tmp_path: Path) -> None:
    """A magenta line on the floor beside the standing robot shows in every frame, and the
    camera keeps the robot (moving 1 m along x) in the middle of the picture."""
    qpos = np.tile(robot.stand_qpos, (16, 1))
    qpos[:, 0] = np.linspace(0.0, 1.0, 16)
    t = np.linspace(0.0, 1.0, 16)
    line = OverlayLines(np.array([[[-0.5, 0.35, 0.01], [1.5, 0.35, 0.01]]]), (0.9, 0.1, 0.8, 1.0))
    kw = {"fps": 5, "width": 320, "height": 240, "azimuth_deg": -90.0, "elevation_deg": -35.0}
    with_line = render_video(robot, t, qpos, tmp_path / "a.gif", overlay=[line], **kw)
    without = render_video(robot, t, qpos, tmp_path / "b.gif", **kw)
    columns = []
    with Image.open(with_line) as a, Image.open(without) as b:
        for k in (0, a.n_frames - 1):
            a.seek(k)
            b.seek(k)
            fa, fb = np.asarray(a.convert("RGB")), np.asarray(b.convert("RGB"))
            assert magenta(fa) > 100 and magenta(fb) == 0
            columns.append(float(np.median(np.nonzero(hips(fb))[1])))
    # The robot walked 1 m across the picture (180 px from a still camera: 1.6 m away, 45 deg
    # of view over 240 px); the camera kept it about where it was (the lit hips move a bit).
    assert abs(columns[1] - columns[0]) < 40


def test_a_plans_overlay_has_its_walks_jumps_and_footprints() -> None:
    scene = load_scene(SCENES / "lateral-jump.yaml")
    settings = PlanSettings(time_limit_s=60.0, coarse_iterations=20_000)
    plan: Plan | None = plan_scene(scene, PlanOptions(settings)).plan
    assert plan is not None
    kinds = [part.kind for part in plan_lines(plan)]
    jumps = sum(isinstance(s, JumpSegment) for s in plan.segments)
    assert kinds.count("jump") == kinds.count("takeoff") == kinds.count("landing") == jumps
    assert kinds.count("walk") == len(plan.segments) - jumps
    overlay = plan_overlay(plan)
    assert [o.rgba for o in overlay] == [PATH_RGBA[k] for k in kinds]
    jump = next(s for s in plan.segments if isinstance(s, JumpSegment))
    arc = next(p for p in plan_lines(plan) if p.kind == "jump").segments_world_m
    # The arc leaves the take-off, clears both surfaces, and ends at the landing.
    assert np.allclose(arc[0, 0, :2], jump.takeoff[:2]) and np.allclose(
        arc[-1, 1, :2], jump.landing[:2]
    )
    assert arc[:, :, 2].max() > max(jump.frame.takeoff_height_m, jump.frame.landing_height_m) + 0.1
