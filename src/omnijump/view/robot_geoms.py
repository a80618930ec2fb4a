"""The robot's MJCF geometry as triangle meshes, and where each one is at a state.

The shapes are read from the compiled MuJoCo model (the one model file): boxes, spheres,
capsules, cylinders, ellipsoids and meshes, each in its geom frame; `GeomPoser` runs
MuJoCo's forward kinematics to place them at a ``qpos``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from omnijump.geometry import FloatArray
from omnijump.robot import Robot

FaceArray = NDArray[np.int32]  # triangle vertex indices
_SEGMENTS = 16  # around a round shape


@dataclass(frozen=True)
class GeomMesh:
    """One geom: its index in the model, triangles in its own frame, its colour (0-255)."""

    geom_id: int
    name: str
    vertices: FloatArray
    faces: FaceArray
    color: tuple[int, int, int]


def _revolved(profile: FloatArray) -> tuple[FloatArray, FaceArray]:
    """A closed surface of revolution about z from a profile of (radius, z) rows (the first
    and last radius 0)."""
    angles = np.linspace(0.0, 2 * math.pi, _SEGMENTS, endpoint=False)
    rings = [
        np.column_stack([r * np.cos(angles), r * np.sin(angles), np.full(_SEGMENTS, z)])
        for r, z in profile
    ]
    vertices = np.concatenate(rings)
    faces: list[tuple[int, int, int]] = []
    for k in range(len(profile) - 1):
        a, b = k * _SEGMENTS, (k + 1) * _SEGMENTS
        for j in range(_SEGMENTS):
            j1 = (j + 1) % _SEGMENTS
            faces += [(a + j, a + j1, b + j1), (a + j, b + j1, b + j)]
    return vertices, np.asarray(faces, dtype=np.int32)


def _sphere_profile(radius: float, z0: float, z1: float, n: int = 8) -> FloatArray:
    """Half-sphere caps of ``radius`` around z0 (bottom) and z1 (top), joined by a side."""
    lower = [
        (radius * math.sin(a), z0 - radius * math.cos(a)) for a in np.linspace(0, math.pi / 2, n)
    ]
    upper = [
        (radius * math.cos(a), z1 + radius * math.sin(a)) for a in np.linspace(0, math.pi / 2, n)
    ]
    return np.asarray(lower + upper, dtype=float)


def _box(half: FloatArray) -> tuple[FloatArray, FaceArray]:
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    faces = np.array(
        [
            [0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
            [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5],
        ],
        dtype=np.int32,
    )  # fmt: skip
    return corners * half, faces


def geom_shape(model: mujoco.MjModel, g: int) -> tuple[FloatArray, FaceArray] | None:
    """Triangles of geom ``g`` in its frame, or None for a shape the viewer does not draw
    (planes, height fields)."""
    size = np.asarray(model.geom_size[g], dtype=float)
    kind = int(model.geom_type[g])
    t = mujoco.mjtGeom
    if kind == t.mjGEOM_BOX:
        return _box(size)
    if kind == t.mjGEOM_SPHERE:
        return _revolved(_sphere_profile(size[0], 0.0, 0.0))
    if kind == t.mjGEOM_ELLIPSOID:
        v, f = _revolved(_sphere_profile(1.0, 0.0, 0.0))
        return v * size, f
    if kind == t.mjGEOM_CAPSULE:
        return _revolved(_sphere_profile(size[0], -size[1], size[1]))
    if kind == t.mjGEOM_CYLINDER:
        r, h = size[0], size[1]
        return _revolved(np.array([(0, -h), (r, -h), (r, h), (0, h)], dtype=float))
    if kind == t.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        f0, nf = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
        return (
            np.asarray(model.mesh_vert[v0 : v0 + nv], dtype=float),
            np.asarray(model.mesh_face[f0 : f0 + nf], dtype=np.int32),
        )
    return None


def robot_meshes(robot: Robot) -> list[GeomMesh]:
    """The robot's visible geoms (every geom on a body other than the world)."""
    model = robot.model
    out: list[GeomMesh] = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] == 0 or model.geom_rgba[g][3] <= 0:
            continue
        shape = geom_shape(model, g)
        if shape is None:
            continue
        rgb = tuple(round(255 * float(c)) for c in model.geom_rgba[g][:3])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        out.append(GeomMesh(g, name, shape[0], shape[1], (rgb[0], rgb[1], rgb[2])))
    return out


class GeomPoser:
    """World positions and orientations (w, x, y, z) of geoms at a robot state, its CoM
    and its feet (MuJoCo's forward kinematics)."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = mujoco.MjData(self.model)

    def _at(self, qpos: FloatArray) -> None:
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)

    def poses(self, qpos: FloatArray, geom_ids: list[int]) -> tuple[FloatArray, FloatArray]:
        """(k, 3) positions and (k, 4) quaternions of ``geom_ids`` at ``qpos``."""
        self._at(qpos)
        pos = np.array(self.data.geom_xpos[geom_ids], dtype=float)
        quat = np.zeros((len(geom_ids), 4))
        for k, g in enumerate(geom_ids):
            mujoco.mju_mat2Quat(quat[k], self.data.geom_xmat[g])
        return pos, quat

    def com(self, qpos: FloatArray) -> FloatArray:
        """The whole robot's CoM (world) at ``qpos``."""
        self._at(qpos)
        mujoco.mj_comPos(self.model, self.data)
        return np.array(self.data.subtree_com[self.robot.trunk_id], dtype=float)

    def feet(self, qpos: FloatArray) -> FloatArray:
        """(4, 3) world positions of the foot sites at ``qpos``."""
        self._at(qpos)
        return np.array(self.data.site_xpos[list(self.robot.foot_site_ids)], dtype=float)
