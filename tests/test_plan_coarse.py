"""The coarse planner: OMPL RRT-Connect over (x, y) with walk and jump motions."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from omnijump.errors import InvalidInputError
from omnijump.plan.coarse import CoarseConfig, Forbidden, TerrainIndex, _Checker, plan_coarse
from omnijump.robust.terrain_set import ClearanceMap
from omnijump.terrain import load_scene, rasterize_scene, segment
from omnijump.terrain.surfaces import Terrain

SCENES = Path(__file__).resolve().parents[1] / "scenes"
ROOT = Path(__file__).resolve().parents[1]
# Bounded by work, not by the clock: each call's result is the problem's, not the load's
# (the paths below need at most ~1000 iterations; the time limit is a backstop only).
BUDGET = {"time_limit_s": 120.0, "max_iterations": 20_000}


def scene_terrain(name: str) -> tuple[Terrain, tuple[float, float], tuple[float, float]]:
    sc = load_scene(SCENES / f"{name}.yaml")
    assert sc.goal is not None
    return segment(rasterize_scene(sc)), (sc.start.x_m, sc.start.y_m), (sc.goal.x_m, sc.goal.y_m)


@pytest.fixture(scope="module")
def lateral() -> tuple[Terrain, tuple[float, float], tuple[float, float]]:
    return scene_terrain("lateral-jump")


def test_lateral_path_walks_the_corridor_and_jumps_once(lateral) -> None:
    t, start, goal = lateral
    path = plan_coarse(t, start, goal, **BUDGET, seed=3)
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
    # A drop is a jump down, unless the classifier's heights rule jumps down out.
    down = c.classify(np.array([1.1, 0.40]), np.array([1.1, -0.05]))
    assert down is not None and down[0] == "jump"
    assert t.edges[down[1][0]].height_diff_m == pytest.approx(-0.20, abs=0.01)  # type: ignore[index]
    up_only = _Checker(TerrainIndex(t), CoarseConfig().within((0.0, 0.3)), ())
    assert up_only.classify(np.array([1.1, 0.40]), np.array([1.1, -0.05])) is None
    assert up_only.classify(np.array([1.1, -0.05]), np.array([1.1, 0.40])) == jump
    shallow = _Checker(TerrainIndex(t), CoarseConfig().within((-0.15, 0.3)), ())
    assert shallow.classify(np.array([1.1, 0.40]), np.array([1.1, -0.05])) is None  # too deep
    assert c.classify(np.array([1.1, -0.05]), np.array([1.1, 0.85])) is None  # lands too far
    assert c.classify(np.array([0.0, -0.03]), np.array([0.0, -0.6])) is None  # into the wall
    assert jump[1] is not None
    banned = _Checker(TerrainIndex(t), CoarseConfig(), (Forbidden(jump[1][0], jump[1][1]),))
    assert banned.classify(np.array([1.1, -0.05]), np.array([1.1, 0.40])) is None
    assert banned.classify(np.array([2.0, -0.05]), np.array([2.0, 0.40])) is not None


def test_forbidding_the_crossing_moves_the_jump(lateral) -> None:
    t, start, goal = lateral
    first = plan_coarse(t, start, goal, **BUDGET, seed=1)
    assert first is not None
    k = first.kinds.index("jump")
    crossing = first.crossings[k]
    assert crossing is not None
    again = plan_coarse(t, start, goal, forbidden=(Forbidden(*crossing),), **BUDGET, seed=1)
    assert again is not None
    k2 = again.kinds.index("jump")
    other = again.crossings[k2]
    assert other is not None
    assert np.hypot(*np.subtract(other[1], crossing[1])) >= CoarseConfig().forbid_radius_m


@pytest.mark.parametrize(
    ("name", "jumps"),
    # The staircase's top (0.36 m) needs two jumps of at most 0.30 m; three steps of 0.12 m
    # or one of 0.12 and one of 0.24 are both valid: which one RRT-Connect finds depends on
    # the seed (and on nothing else: see the seeding test below).
    # The up-and-down course: two jumps up and two down, whatever the seed.
    [("rotational-jump", {1}), ("staircase", {2, 3}), ("up-and-down", {4})],
)
def test_example_scenes(name: str, jumps: set[int]) -> None:
    t, start, goal = scene_terrain(name)
    path = plan_coarse(t, start, goal, **BUDGET, seed=0)
    assert path is not None and path.jumps in jumps


def test_start_and_goal_must_be_on_a_surface(lateral) -> None:
    t, start, _ = lateral
    with pytest.raises(InvalidInputError, match="goal"):
        plan_coarse(t, start, (1.5, -0.4))  # on the wall
    with pytest.raises(InvalidInputError, match="start"):
        plan_coarse(t, (9.0, 9.0), (2.0, 0.6))  # off the map


def test_drops_are_jumped_only_within_the_classifier_s_heights(lateral) -> None:
    t, _, _ = lateral
    # From the platform every way back to the ground is a 0.20 m drop: a jump down.
    path = plan_coarse(t, (2.0, 0.6), (0.0, -0.03), **BUDGET, seed=0)
    assert path is not None and path.jumps == 1
    k = path.kinds.index("jump")
    assert t.edges[path.crossings[k][0]].height_diff_m == pytest.approx(-0.20, abs=0.01)  # type: ignore[index]
    # With a classifier of jumps up only, no path. A budget of iterations says "no path" in
    # a fraction of a second, on any machine.
    up_only = CoarseConfig().within((0.0, 0.30))
    t0 = time.perf_counter()
    budget = BUDGET | {"max_iterations": 2000}
    assert plan_coarse(t, (2.0, 0.6), (0.0, -0.03), up_only, **budget) is None
    assert time.perf_counter() - t0 < 30.0  # the 120 s time limit did not decide it
    # The way up exists.
    assert plan_coarse(t, (0.0, -0.03), (2.0, 0.6), up_only, **BUDGET, seed=0) is not None


_FRESH = """
import json, sys
from omnijump.plan.coarse import plan_coarse
from omnijump.terrain import load_scene, rasterize_scene, segment
sc = load_scene(sys.argv[1])
t = segment(rasterize_scene(sc))
p = plan_coarse(t, (sc.start.x_m, sc.start.y_m), (sc.goal.x_m, sc.goal.y_m),
                time_limit_s=120.0, max_iterations=20000, seed=5)
print(json.dumps(p.points_world_m.tolist()))
"""


def test_a_seeded_path_is_the_same_whatever_ran_before(lateral) -> None:
    """OMPL is seeded afresh for every call: the same seed gives the same path after other
    plans in the process, and the same path as in a fresh process."""
    t, start, goal = scene_terrain("staircase")
    first = plan_coarse(t, start, goal, **BUDGET, seed=5)
    for seed in (0, 1, 2):  # other plans, other scenes, other seeds, between
        plan_coarse(*lateral, **BUDGET, seed=seed)
        plan_coarse(t, start, goal, **BUDGET, seed=seed + 11)
    again = plan_coarse(t, start, goal, **BUDGET, seed=5)
    assert first is not None and again is not None
    assert first.points_world_m.tolist() == again.points_world_m.tolist()
    other = plan_coarse(t, start, goal, **BUDGET, seed=6)
    assert other is not None and other.points_world_m.tolist() != first.points_world_m.tolist()
    fresh = subprocess.run(
        [sys.executable, "-c", _FRESH, str(SCENES / "staircase.yaml")],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"},
        timeout=120,
    )
    assert fresh.returncode == 0, fresh.stderr
    assert json.loads(fresh.stdout) == first.points_world_m.tolist()
    # Seeds beyond OMPL's 32 bits are folded into them, not refused by the binding.
    assert plan_coarse(t, start, goal, **BUDGET, seed=2**70) is not None


def test_an_iteration_budget_is_counted_not_timed(lateral) -> None:
    t, start, goal = lateral
    assert plan_coarse(t, start, goal, time_limit_s=120.0, max_iterations=1, seed=0) is None
    assert plan_coarse(t, start, goal, time_limit_s=120.0, max_iterations=200, seed=0) is not None


@pytest.mark.parametrize("name", ["staircase", "two-jumps"])
def test_clearance_windows_equal_the_whole_maps(name: str) -> None:
    """Each surface's clearance is computed on a window around it (the work is the
    surfaces' areas, not their number times the map's): on the surface, beside it and in
    the validity grid, the values are the whole map's to the bit."""
    t, _, _ = scene_terrain(name)
    idx = TerrainIndex(t)
    hm = t.heightmap
    res = hm.resolution_m
    x0, y0 = hm.origin_m[0] + 0.5 * res, hm.origin_m[1] + 0.5 * res
    rng = np.random.default_rng(0)
    slack = 0.5 * np.sqrt(2.0) * res
    radius = CoarseConfig().relaxed_radius_m
    room = np.zeros(t.labels.shape, dtype=np.int8)
    for sid in range(len(t.surfaces)):
        whole = ClearanceMap.from_mask(t.labels == sid, x0, y0, res)
        win = idx.map(sid)
        np.testing.assert_array_equal(win.values_m, whole.values_m[win.rows, win.cols])
        ii, jj = np.nonzero(t.labels == sid)
        k = rng.integers(0, len(ii), 500)
        # Points in the surface's cells and up to 2 cm beside them.
        x = x0 + jj[k] * res + rng.uniform(-1.5, 1.5, 500) * res
        y = y0 + ii[k] * res + rng.uniform(-1.5, 1.5, 500) * res
        np.testing.assert_array_equal(win(x, y), whole(x, y))
        c = whole.values_m[t.labels == sid]
        room[t.labels == sid] = np.where(c >= radius + slack, 1, np.where(c < radius - slack, 0, 2))
    np.testing.assert_array_equal(idx.room(radius), room)
