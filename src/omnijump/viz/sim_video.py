"""Animations of simulated jumps, rendered headless (MUJOCO_GL=egl): GIF (Pillow) or MP4.

MP4 goes through imageio's ffmpeg plugin (the ``imageio-ffmpeg`` wheel ships the encoder),
H.264 at ``fps`` frames per second; GIF needs nothing beyond Pillow.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from omnijump.errors import InvalidInputError
from omnijump.geometry import Box, FloatArray
from omnijump.robot.model import Robot
from omnijump.viz.render import check_image_size, open_renderer, viewing_model

VIDEO_SUFFIXES = (".gif", ".mp4")


def check_video_path(path: str | Path) -> Path:
    out = Path(path)
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise InvalidInputError("video", str(out), "a file name ending in .gif or .mp4")
    return out


def render_video(
    robot: Robot,
    t_s: FloatArray,
    qpos: FloatArray,
    out_path: str | Path,
    *,
    boxes: Sequence[Box] = (),
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    azimuth_deg: float = 120.0,
    elevation_deg: float = -15.0,
    distance_m: float = 1.6,
) -> Path:
    """Render a trace of states (times ``t_s``, rows of ``qpos``) to a GIF or MP4 file.

    The camera follows the CoM horizontally at a fixed height, so steps stay in view.
    """
    out = check_video_path(out_path)
    check_image_size(width, height)
    if not 1 <= fps <= 120:
        raise InvalidInputError("fps", fps, "frames per second in 1..120")
    t_s, qpos = np.asarray(t_s, dtype=float), np.asarray(qpos, dtype=float)
    if t_s.ndim != 1 or t_s.size < 2 or qpos.shape != (t_s.size, robot.model.nq):
        raise InvalidInputError("qpos", qpos.shape, f"({t_s.size}, {robot.model.nq}) states")
    model = viewing_model(robot, width, height, boxes)
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.azimuth, camera.elevation, camera.distance = azimuth_deg, elevation_deg, distance_m
    frame_times = np.arange(t_s[0], t_s[-1] + 1e-9, 1.0 / fps)
    rows = np.clip(np.searchsorted(t_s, frame_times), 0, t_s.size - 1)
    look_z = float(np.mean(qpos[:, 2]))
    frames: list[np.ndarray] = []
    renderer = open_renderer(model, width, height)
    try:
        for i in rows:
            data.qpos[:] = qpos[i]
            mujoco.mj_forward(model, data)
            camera.lookat[:] = [*data.subtree_com[robot.trunk_id][:2], look_z]
            renderer.update_scene(data, camera=camera)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".gif":
        images = [Image.fromarray(f) for f in frames]
        images[0].save(
            out, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0
        )
    else:
        import imageio.v2 as imageio  # ffmpeg via the imageio-ffmpeg wheel

        with imageio.get_writer(out, fps=fps, codec="libx264", macro_block_size=8) as writer:
            for frame in frames:
                writer.append_data(frame)  # type: ignore[attr-defined]
    return out.resolve()
