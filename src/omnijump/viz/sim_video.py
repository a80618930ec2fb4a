"""Animations of simulated jumps, rendered headless (MUJOCO_GL=egl): GIF (Pillow) or MP4.

MP4 goes through imageio's ffmpeg plugin (the ``imageio-ffmpeg`` wheel ships the encoder),
H.264 at ``fps`` frames per second; GIF needs nothing beyond Pillow.
"""

from __future__ import annotations

import signal
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from omnijump.errors import InvalidInputError
from omnijump.files import atomic_write, check_output_path
from omnijump.geometry import Box, FloatArray
from omnijump.robot.model import Robot
from omnijump.viz.render import check_image_size, open_renderer, viewing_model

VIDEO_SUFFIXES = (".gif", ".mp4")


def check_video_path(path: str | Path) -> Path:
    """``path`` if a video can be written there (`check_output_path`), before the work."""
    return check_output_path(path, "video", suffixes=VIDEO_SUFFIXES)


def write_video(frames: Sequence[np.ndarray], out: Path, fps: int) -> None:
    """Encode ``frames`` to ``out`` (GIF or MP4 by its suffix), atomically."""
    if out.suffix.lower() == ".gif":
        images = [Image.fromarray(f) for f in frames]
        atomic_write(
            out,
            lambda tmp: images[0].save(
                tmp, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0
            ),
        )
    else:
        atomic_write(out, lambda tmp: _write_mp4(frames, tmp, fps))


def _write_mp4(frames: Sequence[np.ndarray], tmp: Path, fps: int) -> None:
    """H.264 through the ``imageio-ffmpeg`` wheel's encoder with the settings imageio's
    writer used (libx264's default quality, yuv420p; the same bytes), and its exit status
    checked: imageio's writer ignores it, so an encoder killed by a full disk or
    ``ulimit -f`` left a cut video."""
    import imageio_ffmpeg  # type: ignore[import-untyped]  # the wheel's encoder

    height, width = frames[0].shape[:2]
    cmd = [
        imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-f", "rawvideo", "-vcodec", "rawvideo",
        "-s", f"{width}x{height}", "-pix_fmt", "rgb24", "-r", str(fps), "-i", "-", "-an",
        "-vcodec", "libx264", "-pix_fmt", "yuv420p",
    ]  # fmt: skip
    if width % 8 or height % 8:  # imageio's macro_block_size=8: padded up by scaling
        cmd += ["-vf", f"scale={-(-width // 8) * 8}:{-(-height // 8) * 8}"]
    cmd += ["-v", "error", str(tmp)]
    with tempfile.TemporaryFile() as log:
        encoder = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=log, stderr=log, bufsize=0)
        assert encoder.stdin is not None
        fed = False
        try:
            try:
                for frame in frames:
                    encoder.stdin.write(np.ascontiguousarray(frame, dtype=np.uint8).tobytes())
            except BrokenPipeError:
                pass  # the encoder stopped: its exit status says why
            encoder.stdin.close()
            fed = True
        finally:
            if not fed:  # interrupted: do not wait for the encoder
                encoder.kill()
            status = encoder.wait()
        if status != 0:
            log.seek(0)
            said = log.read().decode(errors="replace").strip().splitlines()
            why = f"signal {signal.Signals(-status).name}" if status < 0 else f"status {status}"
            raise OSError(f"the video encoder stopped ({why}{': ' + said[-1] if said else ''})")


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
    write_video(frames, out, fps)
    return out.resolve()
