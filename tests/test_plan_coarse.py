"""The coarse planner: OMPL RRT-Connect over (x, y) with walk and jump motions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from omnijump.errors import InvalidInputError
from omnijump.plan.coarse import CoarseConfig, Forbidden, TerrainIndex, _Checker, plan_coarse
from omnijump.terrain import load_scene, rasterize_scene, segment
from omnijump.terrain.surfaces import Terrain

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def scene_terrain(name: str) -> tuple[Terrain, tuple[float, float], tuple[float, float]]:
    sc = load_scene(SCENES / f"{name}.yaml")
    assert sc.goal is not None
    return segment(rasterize_scene(sc)), (sc.start.x_m, sc.start.y_m), (sc.goal.x_m, sc.goal.y_m)


@pytest.fixture(scope="module")
def lateral() -> tuple[Terrain, tuple[float, float], tuple[float, float]]:
    return scene_terrain("lateral-jump")


def test_lateral_path_walks_the_corridor_and_jumps_once(lateral) -> None:
    t, start, goal = lateral
    path = plan_coarse(t, start, goal, time_limit_s=2.0, seed=3)
    assert path is not None
    assert path.jumps == 1
    np.testing.assert_allclose(path.points_world_m[0], start)
    np.testing.assert_allclose(path.points_world_m[-1], goal)
    assert path.surfaces[0] == t.surface_at(*start).id  # type: ignore[union-attr]
    assert path.surfaces[-1] == t.surface_at(*goal).id  # type: ignore[union-attr]
    k = path.kinds.index("jump")
    edge, point = path.crossings[k]  # type: ignore[misc]
    e = t.edges[edge]
    assert e.height_diff_m == pytest.approx(0.20, abs=0.01)
    assert abs(point[1] - 0.14) < 0.03  # on the platform's long edge
    # Every vertex has room for the relaxed footprint on its surface.
    idx = TerrainIndex(t)
    p = path.points_world_m
    assert idx.valid(p[:, 0], p[:, 1], CoarseConfig().relaxed_radius_m).all()


def test_motion_rules(lateral) -> None:
    t, _, _ = lateral
    c = _Checker(TerrainIndex(t), CoarseConfig(), ())
    walk = c.classify(np.array([0.0, -0.03]), np.array([2.0, -0.03]))
    assert walk == ("walk", None)
    jump = c.classify(np.array([1.1, -0.05]), np.array([1.1, 0.40]))
    assert jump is not None and jump[0] == "jump"
    assert c.classify(np.array([1.1, 0.40]), np.array([1.1, -0.05])) is None  # a drop
    assert c.classify(np.array([1.1, -0.05]), np.array([1.1, 0.85])) is None  # lands too far
    assert c.classify(np.array([0.0, -0.03]), np.array([0.0, -0.6])) is None  # into the wall
    assert jump[1] is not None
    banned = _Checker(TerrainIndex(t), CoarseConfig(), (Forbidden(jump[1][0], jump[1][1]),))
    assert banned.classify(np.array([1.1, -0.05]), np.array([1.1, 0.40])) is None
    assert banned.classify(np.array([2.0, -0.05]), np.array([2.0, 0.40])) is not None


def test_forbidding_the_crossing_moves_the_jump(lateral) -> None:
    t, start, goal = lateral
    first = plan_coarse(t, start, goal, time_limit_s=2.0, seed=1)
    assert first is not None
    k = first.kinds.index("jump")
    crossing = first.crossings[k]
    assert crossing is not None
    again = plan_coarse(t, start, goal, forbidden=(Forbidden(*crossing),), time_limit_s=2.0, seed=1)
    assert again is not None
    k2 = again.kinds.index("jump")
    other = again.crossings[k2]
    assert other is not None
    assert np.hypot(*np.subtract(other[1], crossing[1])) >= CoarseConfig().forbid_radius_m


@pytest.mark.parametrize(
    ("name", "jumps"),
    # The staircase's top (0.36 m) needs two jumps of at most 0.30 m; three steps of 0.12 m
    # or one of 0.12 and one of 0.24 are both valid. Which one RRT-Connect finds depends on
    # OMPL's process-wide random state (seeded once per process), so on the tests before.
    [("rotational-jump", {1}), ("staircase", {2, 3})],
)
def test_example_scenes(name: str, jumps: set[int]) -> None:
    t, start, goal = scene_terrain(name)
    path = plan_coarse(t, start, goal, time_limit_s=2.0, seed=0)
    assert path is not None and path.jumps in jumps


def test_start_and_goal_must_be_on_a_surface(lateral) -> None:
    t, start, _ = lateral
    with pytest.raises(InvalidInputError, match="goal"):
        plan_coarse(t, start, (1.5, -0.4))  # on the wall
    with pytest.raises(InvalidInputError, match="start"):
        plan_coarse(t, (9.0, 9.0), (2.0, 0.6))  # off the map


def test_drops_are_forbidden(lateral) -> None:
    t, _, _ = lateral
    # From the platform every way back to the ground is a 0.20 m drop: no path.
    assert plan_coarse(t, (2.0, 0.6), (0.0, -0.03), time_limit_s=0.3, seed=0) is None
    # The way up exists.
    assert plan_coarse(t, (0.0, -0.03), (2.0, 0.6), time_limit_s=2.0, seed=0) is not None
