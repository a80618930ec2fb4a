"""Animations of simulated jumps, rendered headless (MUJOCO_GL=egl): GIF (Pillow) or MP4.

MP4 goes through imageio's ffmpeg plugin (the ``imageio-ffmpeg`` wheel ships the encoder),
H.264 at ``fps`` frames per second; GIF needs nothing beyond Pillow.
"""

from __future__ import annotations

import signal
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from omnijump.errors import InvalidInputError
from omnijump.files import atomic_write, check_output_path
from omnijump.geometry import Box, FloatArray
from omnijump.robot.model import Robot
from omnijump.viz.render import MAX_SIDE_PX, check_image_size, open_renderer, viewing_model

VIDEO_SUFFIXES = (".gif", ".mp4")
DEFAULT_VIDEO_SIZE = (1280, 720)  # omnijump's videos: 720p
# Videos render with 2048 px shadow maps and no multisampling: at 1280 x 720 a frame of the
# demo course took 0.32 s with the stills' 4096 px and 4 samples, 0.18 s with 2048 px, and
# half again without multisampling (0.72 -> 0.39 s with the machine loaded); at 720p the
# shadows look as sharp and the edges' steps are a pixel (docs/BENCHMARKS.md).
VIDEO_SHADOW_PX = 2048
VIDEO_MULTISAMPLES = 0
FOLLOW_WINDOW_S = 0.5  # the camera follows the CoM averaged over this much video time


@dataclass(frozen=True)
class OverlayLines:
    """Line segments (k, 2, 3) drawn into a video's world, coloured ``rgba`` (0..1),
    ``width_m`` thick."""

    segments_world_m: FloatArray
    rgba: tuple[float, float, float, float]
    width_m: float = 0.012


def parse_video_size(text: str) -> tuple[int, int]:
    """``"WxH"`` (e.g. ``1280x720``) as (width, height), each in the renderer's range."""
    parts = str(text).lower().split("x")
    try:
        width, height = (int(v) for v in parts)
    except ValueError:
        raise InvalidInputError(
            "video_size", text, "WIDTHxHEIGHT in pixels, e.g. 1280x720"
        ) from None
    for value in (width, height):
        if not 16 <= value <= MAX_SIDE_PX:
            raise InvalidInputError(
                "video_size", text, f"WIDTHxHEIGHT, each side in 16..{MAX_SIDE_PX} pixels"
            )
    return width, height


def add_overlay(scene: mujoco.MjvScene, overlay: Sequence[OverlayLines]) -> None:
    """Append ``overlay``'s segments to a scene about to be rendered (user geoms: they
    neither collide nor cast shadows); those beyond the scene's room are left out."""
    for lines in overlay:
        rgba = np.asarray(lines.rgba, dtype=np.float32)
        for a, b in np.asarray(lines.segments_world_m, dtype=float):
            if scene.ngeom >= scene.maxgeom or np.allclose(a, b):
                continue
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(
                geom,
                mujoco.mjtGeom.mjGEOM_CAPSULE,
                np.zeros(3),
                np.zeros(3),
                np.eye(3).ravel(),
                rgba,
            )
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, lines.width_m, a, b)
            geom.category = mujoco.mjtCatBit.mjCAT_DECOR
            scene.ngeom += 1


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


def _camera_targets(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    robot: Robot,
    qpos: FloatArray,
    fps: int,
    follow_height: bool,
) -> FloatArray:
    """Where the camera looks in each frame: the CoM averaged over a centred window of
    ``FOLLOW_WINDOW_S`` (the whole trace is known: no lag, and the trot's sway smoothed
    out), at the trace's mean height unless ``follow_height``."""
    com = np.zeros((len(qpos), 3))
    for k, row in enumerate(qpos):
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        com[k] = data.subtree_com[robot.trunk_id]
    half = min(round(0.5 * FOLLOW_WINDOW_S * fps), len(com) - 1)
    # Ends mirrored through the first and last point: a steady walk is followed to its ends.
    before = 2 * com[0] - com[half:0:-1]
    after = 2 * com[-1] - com[-2 : -half - 2 : -1]
    padded = np.concatenate([before, com, after])
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    smooth = np.column_stack([np.convolve(padded[:, j], kernel, mode="valid") for j in range(3)])
    if not follow_height:
        smooth[:, 2] = float(np.mean(qpos[:, 2]))
    return smooth


def render_video(
    robot: Robot,
    t_s: FloatArray,
    qpos: FloatArray,
    out_path: str | Path,
    *,
    boxes: Sequence[Box] = (),
    fps: int = 30,
    width: int = DEFAULT_VIDEO_SIZE[0],
    height: int = DEFAULT_VIDEO_SIZE[1],
    azimuth_deg: float = 120.0,
    elevation_deg: float = -15.0,
    distance_m: float = 1.6,
    overlay: Sequence[OverlayLines] = (),
    follow_height: bool = False,
    ground_height_m: float = 0.0,
) -> Path:
    """Render a trace of states (times ``t_s``, rows of ``qpos``) to a GIF or MP4 file.

    The camera follows the CoM, averaged over half a second so that the trot's sway does
    not shake the picture: horizontally always, in height where ``follow_height``
    (multi-level courses; otherwise at the trace's mean height, as it always did).
    ``overlay``: lines drawn into the world (a plan's path), as thin capsules.
    ``ground_height_m``: the floor's height, the boxes standing on it (``scene_spec``).
    """
    out = check_video_path(out_path)
    check_image_size(width, height)
    if not 1 <= fps <= 120:
        raise InvalidInputError("fps", fps, "frames per second in 1..120")
    t_s, qpos = np.asarray(t_s, dtype=float), np.asarray(qpos, dtype=float)
    if t_s.ndim != 1 or t_s.size < 2 or qpos.shape != (t_s.size, robot.model.nq):
        raise InvalidInputError("qpos", qpos.shape, f"({t_s.size}, {robot.model.nq}) states")
    model = viewing_model(
        robot,
        width,
        height,
        boxes,
        shadow_px=VIDEO_SHADOW_PX,
        multisamples=VIDEO_MULTISAMPLES,
        ground_height_m=ground_height_m,
    )
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.azimuth, camera.elevation, camera.distance = azimuth_deg, elevation_deg, distance_m
    frame_times = np.arange(t_s[0], t_s[-1] + 1e-9, 1.0 / fps)
    rows = np.clip(np.searchsorted(t_s, frame_times), 0, t_s.size - 1)
    look = _camera_targets(model, data, robot, qpos[rows], fps, follow_height)
    frames: list[np.ndarray] = []
    renderer = open_renderer(model, width, height)
    try:
        for k, i in enumerate(rows):
            data.qpos[:] = qpos[i]
            mujoco.mj_forward(model, data)
            camera.lookat[:] = look[k]
            renderer.update_scene(data, camera=camera)
            add_overlay(renderer.scene, overlay)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    write_video(frames, out, fps)
    return out.resolve()
