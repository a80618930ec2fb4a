"""Simulated depth scans: rays hit the terrain, are reproducible, and segment to the scene."""

from pathlib import Path

import numpy as np
import pytest

from omnijump.errors import InvalidInputError
from omnijump.robot import Robot
from omnijump.terrain import heightmap_from_cloud, load_scene, segment
from omnijump.terrain.evaluate import match_edges, match_surfaces
from omnijump.terrain.scan import DepthCamera, ScanPoses, scan_scene

SCENES = Path(__file__).resolve().parents[1] / "scenes"
SMALL = DepthCamera(width_px=64, height_px=40)


def test_rays_land_on_the_terrain(robot: Robot) -> None:
    scene = load_scene(SCENES / "rotated-platform.yaml")
    quiet = DepthCamera(
        width_px=64, height_px=40, noise_base_m=0.0, noise_quadratic_per_m=0.0, outlier_fraction=0.0
    )
    scan = scan_scene(scene, robot, quiet, seed=0)
    pts = scan.cloud.points_world_m
    truth = scene.surface_heights_m(pts[:, 0], pts[:, 1])
    # Without noise a point is on a top (z = the height there) or on a vertical face (below
    # it); the footprint's points are at the feet's soles, 0.03 mm above the ground.
    assert np.all(pts[:, 2] <= truth + 1e-4)
    on_top = np.abs(pts[:, 2] - truth) < 1e-4
    assert on_top.mean() > 0.95
    ranges = np.linalg.norm(
        pts[: scan.returns] - scan.camera_positions_world_m.mean(axis=0), axis=1
    )
    assert ranges.max() < quiet.max_range_m + 0.3  # cameras circle the trunk centre by 0.21 m
    assert scan.rays == 64 * 40 * 24 and scan.flying_pixels == 0
    # The viewpoint is the trunk centre standing at the start.
    vx, vy, vz = scan.cloud.viewpoint_world_m
    assert (vx, vy) == (scene.start.x_m, scene.start.y_m)
    assert vz == pytest.approx(robot.stand_qpos[2])


def test_scans_are_deterministic_for_a_seed(robot: Robot) -> None:
    scene = load_scene(SCENES / "two-jumps.yaml")
    a = scan_scene(scene, robot, SMALL, seed=3).cloud.points_world_m
    b = scan_scene(scene, robot, SMALL, seed=3).cloud.points_world_m
    c = scan_scene(scene, robot, SMALL, seed=4).cloud.points_world_m
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_no_room_to_turn_in_a_corridor(robot: Robot) -> None:
    scene = load_scene(SCENES / "lateral-jump.yaml")
    scan = scan_scene(scene, robot, SMALL, ScanPoses(pitch_rad=(0.2,)))
    assert len(scan.camera_positions_world_m) == 2  # ahead and behind only


def test_camera_values_are_checked() -> None:
    with pytest.raises(InvalidInputError, match=r"camera\.width_px"):
        DepthCamera(width_px=1)
    with pytest.raises(InvalidInputError, match=r"camera\.min_range_m"):
        DepthCamera(min_range_m=5.0)
    with pytest.raises(InvalidInputError, match=r"poses\.pitch_rad"):
        ScanPoses(pitch_rad=(2.0,))


# Box tops the robot's camera (0.36 m up) looks down on from the start; taller tops are not
# seen from there (docs/TERRAIN.md).
SCANNED = [("rotated-platform", 0), ("two-jumps", 0), ("unreachable-goal", 0)]


@pytest.mark.parametrize(("name", "box"), SCANNED)
def test_a_noisy_scan_segments_to_the_scene(robot: Robot, name: str, box: int) -> None:
    scene = load_scene(SCENES / f"{name}.yaml")
    scan = scan_scene(scene, robot, seed=7)  # the default camera: noise and flying pixels
    assert scan.flying_pixels > 0
    grid = heightmap_from_cloud(scan.cloud, 0.02, (scene.bounds.x_m, scene.bounds.y_m))
    assert grid.points_outliers > 0 and grid.fill_method == "line_of_sight"
    terrain = segment(grid.heightmap)
    matches = {m.truth.box: m for m in match_surfaces(terrain, scene)}
    for b in (None, box):  # the ground and the box top
        assert matches[b].iou >= 0.85, (b, matches[b].iou)
        assert matches[b].height_error_m <= 0.015, (b, matches[b].height_error_m)
    # The step from the ground onto the box, seen from the ground.
    tops = [m.truth.box for m in match_surfaces(terrain, scene)]
    up = [
        m
        for m in match_edges(terrain, scene)
        if m.direction == "up" and tops[m.truth.upper] == box and tops[m.truth.lower] is None
    ]
    assert up and max(m.coverage for m in up) >= 0.6
    assert all(m.height_error_m <= 0.015 for m in up if m.coverage > 0)
