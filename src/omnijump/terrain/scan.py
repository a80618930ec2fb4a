"""Simulated depth sensing: the robot stands at the scene's start and looks around.

As in the paper (the terrain is mapped before each run by pitching and yawing the robot), the
Mini Cheetah stands at the start pose (its ``stand`` keyframe, in the MuJoCo world that
:func:`omnijump.sim.build_scene` builds from the scene) and is turned through a sweep of
headings (turning in place: 8 headings 45 deg apart) and trunk pitches, set kinematically.
A heading at which the standing robot's footprint would overlap a taller box is skipped: in
a narrow corridor the robot has no room to turn and sees only ahead and behind. A pinhole
depth camera on the front of the trunk casts one ray per pixel against the terrain geoms
(``mujoco.mj_multiRay``; the robot's own geoms are left out by geom group). No rendering, no
GPU.

Camera model (defaults, after the Intel RealSense D435 of the Mini Cheetah Vision): 87 x 58
deg field of view, 212 x 120 rays (the D435's 848 x 480 binned by 4), ranges 0.2 to 4.0 m,
mounted 0.21 m ahead of the trunk centre and 0.03 m up, pitched 0.35 rad down. Range noise
is Gaussian with sigma = 2 mm + 5 mm/m^2 * r^2 (1.1 % at 2 m; the D435 specifies under 2 %),
and a fraction 0.2 % of returns are "flying pixels": ranges drawn uniformly between the
minimum range and the true one. Deterministic for a seed.

Besides the camera's points, the scan adds the robot's own footprint: the terrain under the
standing robot is known from its feet (leg kinematics), as legged elevation mappers use
foot contacts; without it the camera's blind zone at the robot's feet has no data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from omnijump.errors import InvalidInputError, check_seed
from omnijump.geometry import FloatArray, Pose2
from omnijump.robot.model import NQ_BASE, Robot, load_robot
from omnijump.sim.scene import scene_spec, terrain_geom_ids
from omnijump.terrain.pointcloud import PointCloud
from omnijump.terrain.scene_file import (
    ROBOT_FOOTPRINT_HALF_M,
    STEP_TOLERANCE_M,
    Scene,
    footprint_world_m,
)

RAY_GROUP = 5  # the terrain's geom group while scanning: rays see terrain only


@dataclass(frozen=True)
class DepthCamera:
    """Pinhole depth camera: field of view, rays, range limits, noise, mount on the trunk."""

    width_px: int = 212
    height_px: int = 120
    hfov_rad: float = math.radians(87.0)
    vfov_rad: float = math.radians(58.0)
    min_range_m: float = 0.2
    max_range_m: float = 4.0
    noise_base_m: float = 0.002
    noise_quadratic_per_m: float = 0.005
    outlier_fraction: float = 0.002
    mount_pos_trunk_m: tuple[float, float, float] = (0.21, 0.0, 0.03)
    mount_pitch_rad: float = 0.35

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 2 <= v <= 4096:
                raise InvalidInputError(f"camera.{name}", v, "an integer from 2 to 4096")
        for name, lo, hi in (
            ("hfov_rad", 0.01, 3.0),
            ("vfov_rad", 0.01, 3.0),
            ("min_range_m", 0.0, 100.0),
            ("max_range_m", 0.01, 100.0),
            ("noise_base_m", 0.0, 1.0),
            ("noise_quadratic_per_m", 0.0, 1.0),
            ("outlier_fraction", 0.0, 0.5),
            ("mount_pitch_rad", -1.5, 1.5),
        ):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not (math.isfinite(v) and lo <= v <= hi):
                raise InvalidInputError(f"camera.{name}", v, f"a number in [{lo}, {hi}]")
        if self.min_range_m >= self.max_range_m:
            raise InvalidInputError("camera.min_range_m", self.min_range_m, "below max_range_m")

    def ray_directions_camera(self) -> FloatArray:
        """Unit rays (W*H, 3) in the camera frame: x forward (optical axis), y left, z up."""
        fx = 0.5 * self.width_px / math.tan(0.5 * self.hfov_rad)
        fy = 0.5 * self.height_px / math.tan(0.5 * self.vfov_rad)
        u = (np.arange(self.width_px) + 0.5 - 0.5 * self.width_px) / fx
        v = (np.arange(self.height_px) + 0.5 - 0.5 * self.height_px) / fy
        uu, vv = np.meshgrid(u, v)
        d = np.stack([np.ones(uu.size), -uu.ravel(), -vv.ravel()], axis=1)
        return np.asarray(d / np.linalg.norm(d, axis=1, keepdims=True))

    def noise_std_m(self, range_m: FloatArray) -> FloatArray:
        return np.asarray(self.noise_base_m + self.noise_quadratic_per_m * range_m**2)


@dataclass(frozen=True)
class ScanPoses:
    """The trunk's sweep: yaw offsets from the start heading, times pitch angles (nose down +)."""

    yaw_offsets_rad: tuple[float, ...] = tuple(k * math.pi / 4 for k in range(8))
    pitch_rad: tuple[float, ...] = (-0.15, 0.15, 0.40)

    def __post_init__(self) -> None:
        if not self.yaw_offsets_rad or not self.pitch_rad:
            raise InvalidInputError(
                "poses", (self.yaw_offsets_rad, self.pitch_rad), "at least one yaw and pitch"
            )
        for p in self.pitch_rad:
            if not (math.isfinite(p) and abs(p) <= 0.8):
                raise InvalidInputError("poses.pitch_rad", p, "pitch angles within +-0.8 rad")
        if not all(math.isfinite(y) for y in self.yaw_offsets_rad):
            raise InvalidInputError("poses.yaw_offsets_rad", self.yaw_offsets_rad, "finite angles")


@dataclass(frozen=True)
class Scan:
    """A simulated scan: the cloud (world frame) and the numbers that explain it."""

    cloud: PointCloud
    rays: int
    returns: int
    flying_pixels: int
    footprint_points: int
    camera_positions_world_m: FloatArray

    def to_dict(self) -> dict[str, float | int]:
        return {
            "points": len(self.cloud),
            "rays": self.rays,
            "returns": self.returns,
            "flying_pixels": self.flying_pixels,
            "footprint_points": self.footprint_points,
            "poses": len(self.camera_positions_world_m),
        }


def _quat_yaw_pitch(yaw: float, pitch: float) -> FloatArray:
    qy = np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])
    qp = np.array([math.cos(0.5 * pitch), 0.0, math.sin(0.5 * pitch), 0.0])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, qy, qp)  # yaw about world z, then pitch about the trunk's y
    return out


def _has_room(scene: Scene, pose: Pose2, under_m: float) -> bool:
    """Whether the robot, turned in place to ``pose``, stands clear of every taller box."""
    foot = footprint_world_m(pose)
    return not any(
        scene.ground_height_m + b.top_m > under_m + STEP_TOLERANCE_M and foot.intersects(fp)
        for b, fp in zip(scene.boxes, scene.box_footprints_world_m(), strict=True)
    )


class Scanner:
    """The depth camera in one scene's world, compiled once: `scan` looks around from any
    standing pose (the start's scan is `scan_scene`; the robot's scans as it moves use the
    same camera at each stop).

    ``pose_error`` (x, y, yaw) is the error of the pose the robot believes it has: the points
    are placed as if seen from the true pose moved by it (a state estimator's drift)."""

    def __init__(
        self,
        scene: Scene,
        robot: Robot | None = None,
        camera: DepthCamera | None = None,
        poses: ScanPoses | None = None,
    ) -> None:
        self.scene = scene
        self.robot = robot if robot is not None else load_robot()
        self.camera = camera if camera is not None else DepthCamera()
        self.poses = poses if poses is not None else ScanPoses()
        self.model = scene_spec(
            self.robot, scene.boxes, ground_height_m=scene.ground_height_m
        ).compile()
        self.model.geom_group[terrain_geom_ids(self.model)] = RAY_GROUP
        self.data = mujoco.MjData(self.model)

    def _place(self, pose: Pose2, base_z_m: float, yaw: float, pitch: float) -> None:
        self.data.qpos[:] = self.robot.stand_qpos
        self.data.qpos[:3] = (pose.x_m, pose.y_m, base_z_m)
        self.data.qpos[3:NQ_BASE] = _quat_yaw_pitch(yaw, pitch)
        mujoco.mj_kinematics(self.model, self.data)

    def _ground_below(self, x_m: float, y_m: float, groups: np.ndarray) -> float:
        """The terrain's height under (x, y) by a ray straight down from above it all."""
        top = self.scene.ground_height_m + max((b.top_m for b in self.scene.boxes), default=0.0)
        start = np.array([x_m, y_m, top + 1.0])
        geom = np.zeros(1, dtype=np.int32)
        d = mujoco.mj_ray(
            self.model, self.data, start, np.array([0.0, 0.0, -1.0]), groups, 1, -1, geom
        )
        return float(start[2] - d) if d >= 0 else math.nan

    def scan(
        self,
        pose: Pose2,
        rng: np.random.Generator,
        pose_error: tuple[float, float, float] = (0.0, 0.0, 0.0),
        footprint_margin_m: float = 0.0,
    ) -> Scan:
        """Scan from the robot standing at ``pose`` (on the surface under it); the cloud's
        viewpoint is the trunk centre. The footprint's points reach ``footprint_margin_m``
        past the footprint (ground known otherwise: where the robot was put down)."""
        if not (math.isfinite(footprint_margin_m) and 0.0 <= footprint_margin_m <= 0.5):
            raise InvalidInputError("footprint_margin_m", footprint_margin_m, "in [0, 0.5] m")
        scene, robot, camera, model, data = (
            self.scene, self.robot, self.camera, self.model, self.data,
        )  # fmt: skip
        groups = np.zeros(6, dtype=np.uint8)
        groups[RAY_GROUP] = 1
        trunk = robot.trunk_id
        under_m = scene.surface_height_m(pose.x_m, pose.y_m)
        base_z_m = under_m + float(robot.stand_qpos[2])
        dirs_cam = camera.ray_directions_camera()
        c, s = math.cos(camera.mount_pitch_rad), math.sin(camera.mount_pitch_rad)
        R_mount = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # pitch down about y
        mount = np.asarray(camera.mount_pos_trunk_m)
        n = len(dirs_cam)
        geom_id = np.zeros(n, dtype=np.int32)
        dist = np.zeros(n)
        chunks: list[FloatArray] = []
        cams: list[FloatArray] = []
        returns = flying = 0
        headings = [
            pose.yaw_rad + dyaw
            for dyaw in self.poses.yaw_offsets_rad
            if _has_room(scene, Pose2(pose.x_m, pose.y_m, pose.yaw_rad + dyaw), under_m)
        ]
        for pitch in self.poses.pitch_rad:
            for yaw in headings:
                self._place(pose, base_z_m, yaw, pitch)
                R = data.xmat[trunk].reshape(3, 3)
                cam = data.xpos[trunk] + R @ mount
                dirs = dirs_cam @ (R @ R_mount).T
                mujoco.mj_multiRay(
                    model, data, cam, dirs.ravel(), groups, 1, -1, geom_id, dist, None, n,
                    camera.max_range_m,
                )  # fmt: skip
                hit = (geom_id >= 0) & (dist >= camera.min_range_m) & (dist <= camera.max_range_m)
                r = dist[hit]
                measured = r + rng.normal(0.0, 1.0, r.size) * camera.noise_std_m(r)
                fly = rng.random(r.size) < camera.outlier_fraction
                measured[fly] = rng.uniform(camera.min_range_m, r[fly])
                ok = (measured >= camera.min_range_m) & (measured <= camera.max_range_m)
                chunks.append(cam + dirs[hit][ok] * measured[ok, None])
                cams.append(cam.copy())
                returns += int(np.count_nonzero(ok))
                flying += int(np.count_nonzero(fly & ok))

        # The footprint under the standing robot, at its feet's soles (robot's own kinematics).
        self._place(pose, base_z_m, pose.yaw_rad, 0.0)
        sole_z_m = (
            float(np.mean([data.site_xpos[i][2] for i in robot.foot_site_ids]))
            - robot.foot_radius_m
        )
        hx0, hy0 = ROBOT_FOOTPRINT_HALF_M
        hx, hy = hx0 + footprint_margin_m, hy0 + footprint_margin_m
        u, v = np.meshgrid(np.arange(-hx, hx + 1e-9, 0.02), np.arange(-hy, hy + 1e-9, 0.02))
        u, v = u.ravel(), v.ravel()
        ring = (np.abs(u) > hx0 + 1e-9) | (np.abs(v) > hy0 + 1e-9)
        # The feet stood there at every heading the robot turned to (and at its own); the
        # margin past the footprint is the ground straight below each point.
        soles = []
        for yaw in {pose.yaw_rad, *headings}:
            cy, sy = math.cos(yaw), math.sin(yaw)
            xs = pose.x_m + cy * u - sy * v
            ys = pose.y_m + sy * u + cy * v
            zs = np.full(u.size, sole_z_m)
            for k in np.flatnonzero(ring):
                zs[k] = self._ground_below(float(xs[k]), float(ys[k]), groups)
            keep = np.isfinite(zs)
            soles.append(np.stack([xs[keep], ys[keep], zs[keep]], axis=1))
        foot = np.concatenate(soles)
        chunks.append(foot)
        points = np.concatenate(chunks)
        viewpoint = np.array([pose.x_m, pose.y_m, base_z_m])
        if any(pose_error):
            points = _moved(points, (pose.x_m, pose.y_m), pose_error)
            viewpoint = _moved(viewpoint[None, :], (pose.x_m, pose.y_m), pose_error)[0]
        cloud = PointCloud(points, (float(viewpoint[0]), float(viewpoint[1]), base_z_m))
        return Scan(
            cloud=cloud,
            rays=n * len(cams),
            returns=returns,
            flying_pixels=flying,
            footprint_points=len(foot),
            camera_positions_world_m=np.array(cams),
        )


def _moved(
    points: FloatArray, about_xy: tuple[float, float], error: tuple[float, float, float]
) -> FloatArray:
    """Points turned by ``error[2]`` about ``about_xy`` and shifted by ``error[:2]``."""
    c, s = math.cos(error[2]), math.sin(error[2])
    out = np.array(points, dtype=float)
    dx, dy = points[:, 0] - about_xy[0], points[:, 1] - about_xy[1]
    out[:, 0] = about_xy[0] + c * dx - s * dy + error[0]
    out[:, 1] = about_xy[1] + s * dx + c * dy + error[1]
    return out


def scan_scene(
    scene: Scene,
    robot: Robot | None = None,
    camera: DepthCamera | None = None,
    poses: ScanPoses | None = None,
    seed: int = 0,
) -> Scan:
    """Scan ``scene`` from its start pose; the cloud's viewpoint is the trunk centre."""
    seed = check_seed(seed)
    scanner = Scanner(scene, robot, camera, poses)
    return scanner.scan(scene.start, np.random.default_rng(seed))
