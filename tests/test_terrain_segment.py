"""Segmentation of rasterised scenes: every box top one surface, every jumpable edge found."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from omnijump.bench.terrain import bench_scene
from omnijump.errors import InvalidInputError
from omnijump.geometry import JumpFrame
from omnijump.jump.params import PARAM_RANGES
from omnijump.jump.terrain import SigmoidTerrain
from omnijump.terrain import (
    MAX_JUMP_HEIGHT_M,
    HeightMap,
    SegmentConfig,
    Terrain,
    load_scene,
    rasterize_scene,
    segment,
)
from omnijump.terrain.evaluate import match_edges, match_surfaces, true_surfaces
from omnijump.terrain.sigmoid_fit import fit_edge_sigmoid, fit_sigmoid

SCENES = Path(__file__).resolve().parents[1] / "scenes"
EXAMPLES = sorted(SCENES.glob("*.yaml"))


@pytest.fixture(scope="module")
def segmented() -> dict[str, tuple[object, Terrain]]:
    out = {}
    for path in EXAMPLES:
        scene = load_scene(path)
        out[path.stem] = (scene, segment(rasterize_scene(scene, 0.02)))
    return out


@pytest.mark.parametrize("name", [p.stem for p in EXAMPLES])
def test_every_box_top_is_one_surface(name: str, segmented: dict) -> None:  # type: ignore[type-arg]
    scene, terrain = segmented[name]
    matches = match_surfaces(terrain, scene)
    assert len(matches) >= 2
    for m in matches:
        assert m.surface_id is not None, m.truth
        assert m.iou >= 0.95, (m.truth.box, m.iou)
        assert m.height_error_m <= 0.005, (m.truth.box, m.height_error_m)
    # One recovered surface per true surface: no top split in two, no two tops merged.
    surface_ids = [m.surface_id for m in matches if not m.truth.obstacle]
    assert len(set(surface_ids)) == len(surface_ids) == len(terrain.surfaces)
    assert terrain.check_ok(), terrain.check()


@pytest.mark.parametrize("name", [p.stem for p in EXAMPLES])
def test_every_jumpable_edge_is_found_with_its_height(name: str, segmented: dict) -> None:  # type: ignore[type-arg]
    scene, terrain = segmented[name]
    jumpable = [m for m in match_edges(terrain, scene) if m.truth.height_diff_m <= 0.30]
    assert jumpable
    for m in jumpable:
        assert m.coverage >= 0.9, (m.truth.lower, m.truth.upper, m.direction, m.coverage)
        assert m.height_error_m <= 0.005
    for e in terrain.edges:
        if e.to_surface is not None:
            expected = (
                terrain.surface(e.to_surface).height_m - terrain.surface(e.from_surface).height_m
            )
            assert e.height_diff_m == pytest.approx(expected)
            assert e.jumpable == (abs(e.height_diff_m) <= MAX_JUMP_HEIGHT_M)
        else:
            assert not e.jumpable


def test_the_rotated_platform_has_four_straight_edges_at_its_angle(segmented: dict) -> None:  # type: ignore[type-arg]
    scene, terrain = segmented["rotated-platform"]
    yaw = scene.boxes[0].yaw_rad
    up = [e for e in terrain.edges_from(0) if e.to_surface == 1]
    assert len(up) == 4
    for e in up:
        assert e.height_diff_m == pytest.approx(0.18, abs=1e-3)
        # The normal is one of the box's four face directions.
        angle = math.atan2(e.normal_world[1], e.normal_world[0]) - yaw
        assert min(abs(math.remainder(angle, math.pi / 2)), 1.0) < math.radians(2)
        assert e.length_m == pytest.approx(1.2 if abs(math.sin(angle)) > 0.5 else 0.8, abs=0.06)
        # The normal points from the ground onto the platform.
        mx, my = e.midpoint_world_m
        nx, ny = e.normal_world
        assert terrain.surface_at(mx + 0.05 * nx, my + 0.05 * ny) is terrain.surface(1)
        assert terrain.surface_at(mx - 0.05 * nx, my - 0.05 * ny) is terrain.surface(0)


def test_walls_too_tall_to_jump_are_obstacles(segmented: dict) -> None:  # type: ignore[type-arg]
    scene, terrain = segmented["lateral-jump"]
    (wall,) = terrain.obstacles
    assert wall.top_height_m == pytest.approx(0.6)
    walls = [e for e in terrain.edges_from(0) if e.to_surface is None]
    assert walls and all(e.height_diff_m == pytest.approx(0.6) and not e.jumpable for e in walls)
    scene, terrain = segmented["unreachable-goal"]
    goal = scene.goal
    assert terrain.surface_at(goal.x_m, goal.y_m) is None  # on the tower: no surface
    assert any(
        o.polygon_world_m.contains_properly(_pt(goal.x_m, goal.y_m)) for o in terrain.obstacles
    )
    # The staircase's top step is 0.36 m above the ground but one step above the middle.
    scene, terrain = segmented["staircase"]
    assert not terrain.obstacles and len(terrain.surfaces) == 4


def _pt(x: float, y: float):  # type: ignore[no-untyped-def]
    from shapely.geometry import Point

    return Point(x, y)


def test_the_jump_threshold_is_the_optimisers() -> None:
    assert PARAM_RANGES["h_obs_m"][1] == MAX_JUMP_HEIGHT_M
    assert SegmentConfig().max_jump_height_m == MAX_JUMP_HEIGHT_M


def test_a_large_map_segments_correctly() -> None:
    """The benchmark's 6 m x 6 m field at 2 cm: accuracy here, its time in `bench terrain`."""
    scene = bench_scene()
    terrain = segment(rasterize_scene(scene, 0.02))
    assert terrain.heightmap.shape == (300, 300)
    for m in match_surfaces(terrain, scene):
        assert m.iou >= 0.95 and m.height_error_m <= 0.005, (m.truth.box, m.iou)
    for m in match_edges(terrain, scene):
        if m.truth.height_diff_m <= 0.30:
            assert m.coverage >= 0.9 and m.height_error_m <= 0.005
    assert terrain.check_ok()
    assert set(terrain.timings_s) >= {"flat", "dbscan", "grow", "polygons", "edges", "total"}


def test_noise_on_the_map_keeps_the_surfaces() -> None:
    """Height noise of 3 mm on every cell (a scan's residual after medians)."""
    scene = load_scene(SCENES / "two-jumps.yaml")
    hm = rasterize_scene(scene, 0.02)
    rng = np.random.default_rng(0)
    noisy = HeightMap(hm.heights_m + rng.normal(0, 0.003, hm.shape), 0.02, hm.origin_m)
    terrain = segment(noisy)
    for m in match_surfaces(terrain, scene):
        assert m.iou >= 0.95 and m.height_error_m <= 0.002


def test_the_self_check_can_fail(segmented: dict) -> None:  # type: ignore[type-arg]
    _, terrain = segmented["staircase"]
    broken_surface = replace(terrain.surfaces[1], height_m=terrain.surfaces[1].height_m + 0.1)
    broken = replace(terrain, surfaces=(terrain.surfaces[0], broken_surface, *terrain.surfaces[2:]))
    assert not broken.check_ok()
    edge = terrain.edges[0]
    moved = replace(edge, start_world_m=(edge.start_world_m[0] + 0.3, edge.start_world_m[1] + 0.3))
    assert not replace(terrain, edges=(moved, *terrain.edges[1:])).check_ok()


def test_segment_params_are_checked() -> None:
    with pytest.raises(InvalidInputError, match=r"segment\.max_slope"):
        SegmentConfig(max_slope=-1.0)
    with pytest.raises(InvalidInputError, match="dbscan_eps_blocks"):
        SegmentConfig(dbscan_eps_blocks=5.0)


def test_true_surfaces_split_a_top_crossed_by_a_wall() -> None:
    truths = true_surfaces(load_scene(SCENES / "rotational-jump.yaml"))
    platform = [t for t in truths if t.box == 0]
    assert len(platform) == 3  # behind the wall, the nook, beside the side wall
    assert {t.obstacle for t in truths if t.box in (1, 2)} == {True}


# ---------------------------------------------------------------------- eq. 9
def test_sigmoid_fit_recovers_a_skewed_step() -> None:
    """A synthetic step 0.22 m high along x = 0.05 + 0.3 y, fitted in the world frame."""
    res = 0.02
    x = (np.arange(100) + 0.5) * res - 1.0
    y = (np.arange(60) + 0.5) * res - 0.6
    X, Y = np.meshgrid(x, y)
    hm = HeightMap(np.where(X > 0.05 + 0.3 * Y, 0.32, 0.10), res, (-1.0, -0.6))
    fit = fit_sigmoid(hm, JumpFrame((0.0, 0.0), 0.0, 0.10, 0.32))
    assert isinstance(fit.terrain, SigmoidTerrain) and fit.converged
    assert fit.terrain.a_m == pytest.approx(0.22, abs=0.01)
    assert fit.terrain.b_m == pytest.approx(0.05, abs=0.01)
    assert fit.terrain.d == pytest.approx(0.3, abs=0.03)
    assert fit.terrain.gamma_per_m == 80.0
    # The residual is the sigmoid's 5 cm transition against a sharp step, nothing more.
    assert fit.rms_m < 0.03


def test_sigmoid_fit_on_edges_is_the_canonical_frame(segmented: dict) -> None:  # type: ignore[type-arg]
    _, terrain = segmented["rotated-platform"]
    for e in [e for e in terrain.edges_from(0) if e.jumpable]:
        fit = fit_edge_sigmoid(terrain, e)
        assert fit.terrain.a_m == pytest.approx(e.height_diff_m, abs=0.01)
        assert abs(fit.terrain.b_m) < 0.02 and abs(fit.terrain.d) < 0.05
        # Turning the frame by 0.2 rad shows up as the skew d = tan(0.2).
        f = fit.frame
        turned = fit_sigmoid(
            terrain.heightmap,
            replace(f, yaw_rad=f.yaw_rad + 0.2),
            half_length_m=0.3,
            half_width_m=0.2,
        )
        assert turned.terrain.d == pytest.approx(math.tan(0.2), abs=0.03)


def test_a_step_at_the_jump_limit_is_judged_to_within_the_maps_height_noise() -> None:
    # A scanned map: cells with ~1 mm of noise. A step whose measured difference comes out a
    # hair above a limit (the planner's 0.25 m, segmentation's 0.30 m) is still within it;
    # 1 cm above is not; a noiseless (rasterised) map has no noise, and a ramp's slope is none.
    from omnijump.plan.coarse import CoarseConfig
    from omnijump.plan.search import reachable_surfaces
    from omnijump.terrain import HeightMap, segment
    from omnijump.terrain.surfaces import Terrain

    rng = np.random.default_rng(0)
    x = (np.arange(150) + 0.5) * 0.02

    def step(step_m: float, noise_m: float) -> Terrain:
        h = np.where(x[None, :] >= 1.5, step_m, 0.0) * np.ones((100, 1))
        return segment(HeightMap(h + rng.normal(0.0, noise_m, h.shape), 0.02, (0.0, 0.0)))

    def climbs(t: Terrain) -> bool:  # the planner: is the upper surface reachable?
        return len(reachable_surfaces(t, t.surface_at(0.5, 1.0).id, CoarseConfig())) == 2  # type: ignore[union-attr]

    def jumpable(t: Terrain) -> bool:  # segmentation's edges (0.30 m)
        ups = [e for e in t.edges if e.to_surface is not None and e.height_diff_m > 0]
        return bool(ups) and all(e.jumpable for e in ups)

    assert step(0.25, 0.0).height_noise_m == 0.0
    at_limit = step(0.2504, 0.001)
    assert 0.0005 < at_limit.height_noise_m < 0.003
    assert at_limit.surfaces[1].height_m - at_limit.surfaces[0].height_m > 0.25
    assert climbs(at_limit) and not climbs(step(0.26, 0.001))
    assert climbs(step(0.25, 0.0)) and not climbs(step(0.2504, 0.0))
    assert jumpable(step(0.3004, 0.001)) and not jumpable(step(0.31, 0.001))
    ramp = HeightMap(np.ones((100, 1)) * (0.05 * x[None, :]), 0.02, (0.0, 0.0))
    assert segment(ramp).height_noise_m < 1e-9
