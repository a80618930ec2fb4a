"""Headless rendering of the robot with MuJoCo's offscreen renderer (adapter).

Set ``MUJOCO_GL=egl`` (the CLI does so when unset) to render without a display or GPU;
MuJoCo reads the variable when it is first imported.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray
from PIL import Image

from omnijump.errors import InvalidInputError, RenderError
from omnijump.files import atomic_write, check_output_path
from omnijump.geometry import Box
from omnijump.robot.model import Robot
from omnijump.sim.scene import scene_spec

MAX_SIDE_PX = 4096


def _add_texture(
    spec: mujoco.MjSpec,
    name: str,
    kind: int,
    builtin: int,
    rgb1: list[float],
    rgb2: list[float],
    size_px: int,
) -> None:
    tex = spec.add_texture()
    tex.name = name
    tex.type = kind
    tex.builtin = builtin
    tex.width = tex.height = size_px
    tex.rgb1 = rgb1
    tex.rgb2 = rgb2


def viewing_model(
    robot: Robot,
    width: int,
    height: int,
    boxes: Sequence[Box] = (),
    shadow_px: int = 4096,
    multisamples: int = 4,
    ground_height_m: float = 0.0,
) -> mujoco.MjModel:
    """The robot (and boxes) on a checkered floor, lit, with an offscreen buffer this size,
    a shadow map of ``shadow_px`` squared and ``multisamples`` per pixel (0: none). Both are
    the software renderer's largest costs per frame: videos use less than stills."""
    spec = scene_spec(robot, boxes, ground_height_m=ground_height_m)
    spec.visual.global_.offwidth = max(width, 640)
    spec.visual.global_.offheight = max(height, 480)
    spec.visual.quality.shadowsize = shadow_px
    spec.visual.quality.offsamples = multisamples
    _add_texture(
        spec,
        "sky",
        mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        [0.55, 0.70, 0.90],
        [0.95, 0.97, 1.00],
        256,
    )
    _add_texture(
        spec,
        "grid",
        mujoco.mjtTexture.mjTEXTURE_2D,
        mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        [0.82, 0.84, 0.86],
        [0.70, 0.72, 0.75],
        512,
    )
    mat = spec.add_material()
    mat.name = "grid"
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    mat.texrepeat = [8, 8]
    mat.texuniform = True
    floor = spec.geom("floor")
    floor.material = "grid"
    floor.rgba = [1.0, 1.0, 1.0, 1.0]
    light = spec.worldbody.add_light()
    light.pos = [0.5, -0.5, 2.5]
    light.dir = [-0.2, 0.2, -1.0]
    light.castshadow = True
    return spec.compile()


def check_image_size(width: int, height: int) -> None:
    for name, value in (("width", width), ("height", height)):
        if not 16 <= value <= MAX_SIDE_PX:
            raise InvalidInputError(
                name, value, f"an integer number of pixels in 16..{MAX_SIDE_PX}"
            )


def open_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """MuJoCo's offscreen renderer, or a RenderError that says what to set."""
    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # GL back-ends fail with assorted exception types
        raise RenderError(f"could not create an OpenGL context ({exc}); set MUJOCO_GL=egl") from exc


def render_qpos(
    robot: Robot,
    qpos: NDArray[np.float64],
    out_path: str | Path,
    *,
    width: int = 800,
    height: int = 600,
    azimuth_deg: float = 135.0,
    elevation_deg: float = -18.0,
    distance_m: float = 1.3,
) -> Path:
    """Render the robot at ``qpos`` to a PNG file and return its path."""
    check_image_size(width, height)
    qpos = np.asarray(qpos, dtype=float)
    if qpos.shape != (robot.model.nq,) or not np.all(np.isfinite(qpos)):
        raise InvalidInputError("qpos", qpos.shape, f"{robot.model.nq} finite numbers")
    out = check_output_path(out_path, "out", suffixes=(".png",))
    model = viewing_model(robot, width, height)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = data.subtree_com[robot.trunk_id]
    camera.azimuth = azimuth_deg
    camera.elevation = elevation_deg
    camera.distance = distance_m
    renderer = open_renderer(model, width, height)
    try:
        renderer.update_scene(data, camera=camera)
        pixels = renderer.render()
    finally:
        renderer.close()
    atomic_write(out, Image.fromarray(pixels).save)
    return out.resolve()


def render_pose(robot: Robot, pose: str, out_path: str | Path, **kwargs: float) -> Path:
    """Render a named keyframe of the MJCF (``stand``, ``fold``)."""
    return render_qpos(robot, robot.keyframe_qpos(pose), out_path, **kwargs)  # type: ignore[arg-type]
