"""A `ViewContent` drawn into a viser server (adapter: nothing else in omnijump imports viser).

Nodes, by name: ``/terrain/boxes/*`` (the world's boxes), ``/terrain/surfaces/*`` (each
segmented surface's height-map cells, one colour each; ``/terrain/other`` the cells of no
surface), ``/plan/walk/*`` and ``/plan/jump/*`` (the path), ``/plan/takeoff/*`` and
``/plan/landing/*`` (footprints: the standing robot's outline, its heading and feet),
``/com/planned`` and ``/com/realised``, ``/robot/*`` (one mesh per MJCF geom). The GUI has a
time slider, play/pause and a speed; the robot follows the slider.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import viser

from omnijump.geometry import Box, FloatArray
from omnijump.robot import Robot
from omnijump.terrain import Terrain
from omnijump.view.content import Footprint, ViewContent, standing_qpos
from omnijump.view.robot_geoms import GeomPoser, robot_meshes
from omnijump.viz.plan_path import LIFT_M, footprint_outline, plan_lines, polyline_segments

RGB = tuple[int, int, int]
# Surfaces in blues, greens, purples and yellows: none is the orange of the robot's hips.
SURFACE_COLOURS: tuple[RGB, ...] = (
    (70, 130, 230), (60, 180, 120), (150, 110, 225), (225, 205, 70), (80, 200, 225),
    (120, 170, 60), (200, 120, 210), (40, 110, 120),
)  # fmt: skip
OTHER_CELLS_COLOUR: RGB = (150, 150, 150)
BOX_COLOUR: RGB = (205, 205, 210)
WALK_COLOUR: RGB = (255, 255, 255)
JUMP_COLOUR: RGB = (230, 40, 200)
TAKEOFF_COLOUR: RGB = (255, 230, 0)
LANDING_COLOUR: RGB = (0, 220, 90)
PLANNED_COM_COLOUR: RGB = (30, 60, 200)
REALISED_COM_COLOUR: RGB = (20, 20, 20)
FRAME_RATE_HZ = 30.0


def surface_colour(k: int) -> RGB:
    return SURFACE_COLOURS[k % len(SURFACE_COLOURS)]


def _quat_z(yaw_rad: float) -> tuple[float, float, float, float]:
    return (math.cos(0.5 * yaw_rad), 0.0, 0.0, math.sin(0.5 * yaw_rad))


def cells_mesh(terrain: Terrain, mask: np.ndarray) -> tuple[FloatArray, np.ndarray]:
    """The height map's cells under ``mask`` as flat squares at their own heights."""
    hm = terrain.heightmap
    iy, ix = np.nonzero(mask)
    r = hm.resolution_m
    x0 = hm.origin_m[0] + ix * r
    y0 = hm.origin_m[1] + iy * r
    z = hm.heights_m[iy, ix] + 0.25 * LIFT_M  # above the boxes' tops, under the lines
    corners = [(x0, y0), (x0 + r, y0), (x0 + r, y0 + r), (x0, y0 + r)]
    vertices = np.stack([np.column_stack([cx, cy, z]) for cx, cy in corners], axis=1)
    base = 4 * np.arange(iy.size)[:, None]
    faces = np.concatenate([base + np.array([0, 1, 2]), base + np.array([0, 2, 3])])
    return vertices.reshape(-1, 3), faces.astype(np.int32)


@dataclass
class ViewerScene:
    """The drawn view: its nodes by name, the robot's geoms, the time controls."""

    server: viser.ViserServer
    content: ViewContent
    nodes: dict[str, Any] = field(default_factory=dict)
    _poser: GeomPoser | None = None
    _geom_ids: list[int] = field(default_factory=list)
    _controls: dict[str, Any] = field(default_factory=dict)
    _stop: threading.Event = field(default_factory=threading.Event)
    _player: threading.Thread | None = None

    # ------------------------------------------------------------------ robot
    def show_time(self, t_s: float) -> int:
        """Put the robot at the motion's state at ``t_s``; the state's index."""
        motion = self.content.motion
        i = motion.index_at(motion.t_s[0] + t_s)
        assert self._poser is not None
        pos, quat = self._poser.poses(motion.qpos[i], self._geom_ids)
        with self.server.atomic():
            for k, g in enumerate(self._geom_ids):
                handle = self.nodes[f"/robot/geom{g}"]
                handle.position = pos[k]
                handle.wxyz = quat[k]
        return i

    def start_player(self) -> None:
        """Advance the time slider while "play" is ticked (a daemon thread)."""
        if self._player is not None or "time" not in self._controls:
            return
        self._player = threading.Thread(target=self._play, name="omnijump-view-play", daemon=True)
        self._player.start()

    def stop(self) -> None:
        self._stop.set()
        if self._player is not None:
            self._player.join(timeout=2.0)

    def _play(self) -> None:
        slider, play, speed = (self._controls[k] for k in ("time", "play", "speed"))
        duration = self.content.motion.duration_s
        while not self._stop.wait(1.0 / FRAME_RATE_HZ):
            if play.value and duration > 0:
                t = slider.value + float(speed.value) / FRAME_RATE_HZ
                slider.value = t if t <= duration else 0.0  # loops


def build_view(server: viser.ViserServer, robot: Robot, content: ViewContent) -> ViewerScene:
    """Draw ``content`` into ``server``: terrain, plan, CoM paths, the robot, the controls."""
    view = ViewerScene(server, content)
    server.scene.set_up_direction("+z")
    server.gui.add_markdown(f"**omnijump** · {content.title}")
    for note in content.notes:
        server.gui.add_markdown(note)
    _add_boxes(view, content.boxes)
    if content.terrain is not None:
        _add_terrain(view, content.terrain)
    _add_plan(view, content)
    _add_footprints(view, robot, content.footprints)
    _add_com_paths(view, robot, content)
    _add_robot(view, robot)
    _add_controls(view)
    _aim_camera(view)
    return view


def _add_boxes(view: ViewerScene, boxes: tuple[Box, ...]) -> None:
    for k, b in enumerate(boxes):
        view.nodes[f"/terrain/boxes/{k}"] = view.server.scene.add_box(
            f"/terrain/boxes/{k}", color=BOX_COLOUR, dimensions=b.size_m,
            position=b.center_m, wxyz=_quat_z(b.yaw_rad),
        )  # fmt: skip


def _add_terrain(view: ViewerScene, terrain: Terrain) -> None:
    """Each surface's cells in its colour at its height (the boxes' tops under them)."""
    for k, surface in enumerate(terrain.surfaces):
        vertices, faces = cells_mesh(terrain, terrain.labels == surface.id)
        if faces.size:
            name = f"/terrain/surfaces/{surface.id}"
            view.nodes[name] = view.server.scene.add_mesh_simple(
                name, vertices, faces, color=surface_colour(k), side="double", flat_shading=True
            )
    vertices, faces = cells_mesh(terrain, terrain.labels < 0)
    if faces.size:
        view.nodes["/terrain/other"] = view.server.scene.add_mesh_simple(
            "/terrain/other", vertices, faces, color=OTHER_CELLS_COLOUR, side="double"
        )


def _add_plan(view: ViewerScene, content: ViewContent) -> None:
    """Walks as white lines on their surface, jumps as magenta arcs from take-off to landing."""
    if content.plan is None:
        return
    for part in plan_lines(content.plan):
        if part.kind in ("walk", "jump"):
            name = f"/plan/{part.kind}/{part.segment}"
            colour, width = (WALK_COLOUR, 0.012) if part.kind == "walk" else (JUMP_COLOUR, 0.015)
            view.nodes[name] = view.server.scene.add_line_segments(
                name, part.segments_world_m, colour, thickness=width
            )


def _add_footprints(view: ViewerScene, robot: Robot, footprints: tuple[Footprint, ...]) -> None:
    """Each take-off and landing pose: the outline, heading and the standing robot's feet."""
    poser = GeomPoser(robot)
    for k, fp in enumerate(footprints):
        colour = TAKEOFF_COLOUR if fp.kind == "takeoff" else LANDING_COLOUR
        name = f"/plan/{fp.kind}/{k}"
        z = fp.height_m + LIFT_M
        view.nodes[name] = view.server.scene.add_line_segments(
            name, footprint_outline(fp.pose, z), colour, thickness=0.01
        )
        feet = poser.feet(standing_qpos(robot, fp.pose, fp.height_m))
        feet[:, 2] = z
        view.nodes[f"{name}/feet"] = view.server.scene.add_point_cloud(
            f"{name}/feet", feet, colors=colour, point_size=0.035, point_shape="circle"
        )


def _add_com_paths(view: ViewerScene, robot: Robot, content: ViewContent) -> None:
    planned = content.planned_com_world_m
    if planned is not None and len(planned) >= 2:
        view.nodes["/com/planned"] = view.server.scene.add_line_segments(
            "/com/planned", polyline_segments(planned), PLANNED_COM_COLOUR, thickness=0.008
        )
    motion = content.motion
    if content.realised and motion.t_s.size >= 2:
        poser = GeomPoser(robot)
        com = np.array([poser.com(q) for q in motion.qpos])
        view.nodes["/com/realised"] = view.server.scene.add_line_segments(
            "/com/realised", polyline_segments(com), REALISED_COM_COLOUR, thickness=0.008
        )


def _add_robot(view: ViewerScene, robot: Robot) -> None:
    view._poser = GeomPoser(robot)
    for mesh in robot_meshes(robot):
        name = f"/robot/geom{mesh.geom_id}"
        view.nodes[name] = view.server.scene.add_mesh_simple(
            name, mesh.vertices, mesh.faces, color=mesh.color, side="double"
        )
        view._geom_ids.append(mesh.geom_id)
    view.show_time(0.0)


def _add_controls(view: ViewerScene) -> None:
    """Time slider, play/pause and speed, where there is a motion to scrub through."""
    motion = view.content.motion
    if motion.t_s.size < 2 or motion.duration_s <= 0:
        return
    gui = view.server.gui
    duration = motion.duration_s
    step = max(duration / 2000.0, 1e-3)
    slider = gui.add_slider("time (s)", min=0.0, max=duration, step=step, initial_value=0.0)
    play = gui.add_checkbox("play", initial_value=False)
    speed = gui.add_slider("speed (x real time)", min=0.05, max=4.0, step=0.05, initial_value=0.5)
    for t0, _t1 in motion.jump_windows_s:
        start = t0 - float(motion.t_s[0])
        gui.add_button(f"jump at {start:.2f} s").on_click(_seek(slider, max(start - 0.2, 0.0)))

    @slider.on_update
    def _(_event: Any) -> None:
        view.show_time(float(slider.value))

    view._controls = {"time": slider, "play": play, "speed": speed}


def _seek(slider: Any, t_s: float) -> Any:
    """A button's callback that moves ``slider`` to ``t_s``."""

    def seek(_event: Any) -> None:
        slider.value = t_s

    return seek


def _aim_camera(view: ViewerScene) -> None:
    """Look down at the robot's start (55 deg, from the -y side), from 1.5 to 3 m away as
    the world is large: over walls, near enough to see the robot; the mouse does the rest."""
    content = view.content
    assert view._poser is not None
    look = view._poser.com(content.motion.qpos[0])
    span = 2.0
    if content.boxes:
        corners = np.array([b.center_m for b in content.boxes])
        span = float(np.ptp(np.vstack([corners[:, :2], look[None, :2]]), axis=0).max())
    distance = float(np.clip(0.6 * span, 1.5, 3.0))
    elevation = math.radians(55.0)
    eye = look + distance * np.array(
        [-0.3 * math.cos(elevation), -0.95 * math.cos(elevation), math.sin(elevation)]
    )
    view.server.initial_camera.position = (float(eye[0]), float(eye[1]), float(eye[2]))
    view.server.initial_camera.look_at = (float(look[0]), float(look[1]), float(look[2]))
