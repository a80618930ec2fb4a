"""J_T's flight term (`robust.terrain_set`): the whole robot, not its standing footprint,
from the take-off stance to the crossing.

The envelopes and the yaw model are measured facts about the optimiser's jumps: they are
checked here against jumps it solves, so a change to the optimiser that makes the robot
wider in flight, or turn earlier, fails here instead of in a wall."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from omnijump.jump import CORE_REGION, REFERENCE_JUMPS, JumpParams, JumpProblem, sample_uniform
from omnijump.plan import PlanOptions, PlanSettings, plan_scene, terrain_of
from omnijump.robot import load_robot
from omnijump.robust import JumpSelector, NoiseScale, build_terrain_set, crossing_on_edge
from omnijump.robust import terrain_set as ts_module
from omnijump.robust.terrain_set import ClearanceMap, envelope_samples
from omnijump.terrain import load_scene
from omnijump.terrain.scene_file import (
    ROBOT_FLIGHT_OUTLINE_M,
    ROBOT_FOOTPRINT_HALF_M,
    ROBOT_SPREAD_MAX_M,
    ROBOT_SPREAD_PER_M,
    ROBOT_STANCE_OUTLINE_M,
)
from omnijump.terrain.surfaces import Terrain

NOISE = NoiseScale()
# The jumps up among the references: the outlines were measured on jumps up. (A jump down's
# hind legs reach further back as they swing past the platform's rim, beyond the flight
# outline: J_T's flight term is not yet measured for jumps down, docs/ROBUST.md.)
UPWARD_REFERENCES = [p for p in REFERENCE_JUMPS.values() if p.h_obs_m >= 0]
# Jumps of the optimiser the envelope and yaw model are checked on: the references, the
# ledge scene's turning jump and draws from the core region (the first of the 45 jumps the
# constants were measured on, of which the optimal ones count).
JUMPS = [
    *UPWARD_REFERENCES,
    JumpParams(0.20, 0.338, 0.276, 0.175, -1.600),
    *sample_uniform(np.random.default_rng(3), 8, CORE_REGION),
]


def _reach(model: mujoco.MjModel, data: mujoco.MjData, trunk: int, yaw: float) -> np.ndarray:
    """The corners of every geom's box (capsules and spheres boxed) about the CoM, in the
    CoM's yaw frame (x ahead, y to the left): (n, 2)."""
    com = data.subtree_com[trunk]
    c, s = math.cos(yaw), math.sin(yaw)
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    out = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] == 0:
            continue
        size = model.geom_size[g]
        kind = model.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            half = size
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            half = np.array([size[0], size[0], size[1] + size[0]])
        elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            half = np.full(3, size[0])
        else:
            half = np.full(3, model.geom_rbound[g])
        rot = data.geom_xmat[g].reshape(3, 3)
        pts = data.geom_xpos[g] + (signs * half) @ rot.T - com
        out.append(np.column_stack([c * pts[:, 0] + s * pts[:, 1], -s * pts[:, 0] + c * pts[:, 1]]))
    return np.concatenate(out)


@pytest.fixture(scope="module")
def solved() -> list:  # type: ignore[type-arg]
    problem = JumpProblem()
    out = [problem.solve(p) for p in JUMPS]
    # Every reference and the ledge's jump; the draws as the measurement took them, optimal.
    assert all(tr.optimal for tr in out[: len(UPWARD_REFERENCES) + 1])
    return [tr for tr in out if tr.optimal]


def test_the_outlines_bound_the_robot_to_the_crossing(solved: list) -> None:  # type: ignore[type-arg]
    robot = load_robot()
    data = mujoco.MjData(robot.model)
    stance, flight = Polygon(ROBOT_STANCE_OUTLINE_M), Polygon(ROBOT_FLIGHT_OUTLINE_M)
    assert stance.is_valid and flight.is_valid and flight.contains(stance)
    behind = 0.0
    for tr in solved:
        start = tr.com_pos_m[0, :2]
        for k in range(tr.n_knots):
            if tr.com_pos_m[k, 0] > 0.0:
                break
            data.qpos[:] = tr.qpos[k]
            mujoco.mj_forward(robot.model, data)
            pts = _reach(robot.model, data, robot.trunk_id, tr.q[k, 5])
            travel = float(np.hypot(*(tr.com_pos_m[k, :2] - start)))
            grown = stance.buffer(min(ROBOT_SPREAD_PER_M * travel, ROBOT_SPREAD_MAX_M) + 1e-6)
            for p in map(Point, pts):
                assert flight.buffer(1e-6).contains(p), (tr.params, k, p)
                assert grown.contains(p), (tr.params, k, travel, p)
            behind = max(behind, float(-pts[:, 0].min()))
    # ... and the standing footprint does not: the hind knees stick out behind it.
    assert behind > ROBOT_FOOTPRINT_HALF_M[0] + 0.15


def test_the_yaw_follows_the_com_s_progress_within_the_model(solved: list) -> None:  # type: ignore[type-arg]
    for tr in solved:
        x0, x1 = tr.com_pos_m[0, 0], tr.com_pos_m[-1, 0]
        psi0, psi1 = tr.q[0, 5], tr.q[-1, 5]
        turn = psi1 - psi0
        for k in range(tr.n_knots):
            if tr.com_pos_m[k, 0] > 0.0:
                break
            s = (tr.com_pos_m[k, 0] - x0) / (x1 - x0)
            lo = psi0 + turn * max(s - ts_module.FLIGHT_TURN_LAG, -ts_module.FLIGHT_TURN_COUNTER)
            lead = ts_module.FLIGHT_TURN_LEAD if s >= ts_module.FLIGHT_TURN_LEAD_FROM else 0.0
            hi = psi0 + turn * min(s + lead, 1.0)
            tol = ts_module.FLIGHT_YAW_TOL_RAD
            assert min(lo, hi) - tol <= tr.q[k, 5] <= max(lo, hi) + tol, (tr.params, k, s)


def _scene(tmp_path: Path, text: str) -> Terrain:
    path = tmp_path / "scene.yaml"
    path.write_text("omnijump_scene: 1\nname: flight\n" + text)
    return terrain_of(load_scene(path))


def _up_edge(t: Terrain) -> int:
    return next(
        k
        for k, e in enumerate(t.edges)
        if e.to_surface is not None and 0.1 < e.height_diff_m <= 0.3
    )


WALL_BEHIND = """
bounds_m: {x: [-1.5, 1.5], y: [-1.5, 1.5]}
boxes:
  - center_m: [0.6, 0.0, 0.10]      # platform, top 0.20 m, edge at x = 0.20
    size_m: [0.80, 2.0, 0.20]
  - center_m: [-0.48, 0.0, 0.30]    # wall 0.58 m behind the edge, 0.60 m tall
    size_m: [0.20, 2.0, 0.60]
start: {x_m: -0.10, y_m: 0.0, yaw_rad: 0.0}
"""


def test_a_wall_behind_the_stance_takes_the_hind_knees_not_the_footprint(
    tmp_path: Path,
) -> None:
    """Facing the edge 0.30 m before it, the standing footprint (0.22 m behind the CoM)
    clears a wall 0.58 m behind the edge; the hind knees (0.41 m behind) do not, even after
    lift-off (7 cm in). Side-on the robot fits."""
    t = _scene(tmp_path, WALL_BEHIND)
    selector = JumpSelector(warm=False)
    crossing = crossing_on_edge(t, _up_edge(t), (0.2, 0.0))
    fa = selector.feasible_set(t, crossing)
    assert fa is not None
    facing = fa.parts(np.array([[0.30, 0.0, 0.30, 0.0]]))
    assert facing["takeoff"][0] > 0 and facing["flight"][0] < 0
    side_on = fa.parts(np.array([[0.30, math.pi / 2, 0.30, math.pi / 2]]))
    assert side_on["takeoff"][0] > 0 and side_on["flight"][0] > 0
    # Nearer the edge the knees clear the wall facing it too.
    near = fa.parts(np.array([[0.20, 0.0, 0.30, 0.0]]))
    assert near["flight"][0] > 0


CORRIDOR_TO_LEDGE = """
bounds_m: {x: [-1.0, 2.26], y: [-1.2, 1.2]}
boxes:
  - center_m: [1.00, 0.71, 0.30]    # corridor walls, 0.44 m apart, ending 0.20 m before
    size_m: [1.00, 0.98, 0.60]
  - center_m: [1.00, -0.71, 0.30]
    size_m: [1.00, 0.98, 0.60]
  - center_m: [1.88, 0.0, 0.10]     # a ledge 0.36 m deep, top 0.20 m
    size_m: [0.36, 2.40, 0.20]
  - center_m: [2.16, 0.0, 0.40]     # the wall behind it
    size_m: [0.20, 2.40, 0.80]
start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 1.88, y_m: 0.0}
"""


def test_turning_out_of_a_corridor_between_walls_finds_no_plan(tmp_path: Path) -> None:
    """The ledge of scenes/ledge-turn.yaml reached between walls 0.44 m apart: the turning
    jump that the standing footprint admits struck the walls with its legs when executed
    (issue 21); the flight term finds no jump there."""
    t = _scene(tmp_path, CORRIDOR_TO_LEDGE)
    sc = load_scene(tmp_path / "scene.yaml")
    r = plan_scene(
        sc,
        PlanOptions(PlanSettings(time_limit_s=60.0, coarse_iterations=20_000, max_attempts=4)),
        terrain=t,
        selector=JumpSelector(warm=False),
    )
    assert not r.found and "J_FA" in r.reason


def test_the_flight_term_is_the_envelope_s_least_clearance_along_the_path(
    tmp_path: Path,
) -> None:
    """At grid points of the corridor above, the term against a direct evaluation: the
    outlines (the stance's grown for the travel) at finely sampled positions from lift-off
    to the edge and yaws across the band, with the brush allowance. The term is at most
    that least clearance (it covers what it did not sample) and within its sampling covers
    of it."""
    t = _scene(tmp_path, CORRIDOR_TO_LEDGE)
    selector = JumpSelector(warm=False)
    crossing = crossing_on_edge(t, _up_edge(t), (1.70, 0.0))
    masks, _, _, res, (fx0, fy0) = ts_module._window_masks(t, crossing, selector.axes, 0.02, 0.15)
    cmap = ClearanceMap.from_mask(masks["flight"], fx0, fy0, res)
    islands = ts_module.has_islands(masks["flight"])
    ax_di, ax_pi, _, ax_pf = selector.axes
    relevant = np.ones((ax_di.n, ax_pi.n, ax_pf.n), dtype=bool)
    df_range = (np.full(ax_pf.n, 0.15), np.full(ax_pf.n, 0.20))
    term = ts_module.flight_clearance(
        cmap, islands, crossing.frame, selector.axes, df_range, relevant
    )
    fr = crossing.frame
    (c, s), (ox, oy) = fr.normal_world, fr.origin_world_m
    rng = np.random.default_rng(0)
    lag, lead = ts_module.FLIGHT_TURN_LAG, ts_module.FLIGHT_TURN_LEAD
    counter, tol = ts_module.FLIGHT_TURN_COUNTER, ts_module.FLIGHT_YAW_TOL_RAD
    for _ in range(40):
        a, b, k = rng.integers(4, ax_di.n - 6), rng.integers(ax_pi.n), rng.integers(ax_pf.n)
        d, psi_i, psi_f = ax_di.points()[a], ax_pi.points()[b], ax_pf.points()[k]
        turn = psi_f - psi_i
        least = np.inf
        for x in np.linspace(-d + ts_module.FLIGHT_FROM_TRAVEL_M, 0.0, 60):
            t_ = x + d
            p_lo = max(t_ / (d + df_range[1][k]) - lag, -counter)
            s_hi = t_ / (d + df_range[0][k])
            p_hi = min(s_hi + lead, 1.0) if s_hi >= ts_module.FLIGHT_TURN_LEAD_FROM else s_hi
            ya, yb = sorted((psi_i + turn * p_lo, psi_i + turn * p_hi))
            grown = min(ROBOT_SPREAD_PER_M * t_, ROBOT_SPREAD_MAX_M)
            yaws = np.linspace(ya - tol, yb + tol, 40)
            poses = np.column_stack(
                [np.full(40, ox + x * c), np.full(40, oy + x * s), fr.yaw_rad + yaws]
            )
            # The robot within both outlines (the stance's grown): the better of the two.
            values = []
            for outline, less in ((ROBOT_FLIGHT_OUTLINE_M, 0.0), (ROBOT_STANCE_OUTLINE_M, grown)):
                samples, cover = envelope_samples(islands, outline)
                values.append(cmap.footprint_clearance(poses, samples, cover) - less)
            least = min(least, float(np.maximum(*values).min()))
        least += ts_module.FLIGHT_BRUSH_M
        assert term[a, b, k] <= least + 1e-9
        assert term[a, b, k] >= least - 0.06, (d, psi_i, psi_f, term[a, b, k], least)


def test_the_term_is_part_of_j_t_and_of_its_key(tmp_path: Path) -> None:
    t = _scene(tmp_path, WALL_BEHIND)
    selector = JumpSelector(warm=False)
    crossing = crossing_on_edge(t, _up_edge(t), (0.2, 0.0))
    ts = build_terrain_set(t, crossing, selector.axes, NOISE)
    assert set(ts.named_terms) == {"takeoff", "landing", "sweep", "flight"}
    assert ts.flight.dims == (0, 1, 3) and ts.flight.values.ndim == 3
    # Open ground behind the take-off: the term holds everywhere and costs one look.
    open_t = _scene(tmp_path, WALL_BEHIND.replace("center_m: [-0.48", "center_m: [-1.40"))
    far = build_terrain_set(open_t, crossing_on_edge(open_t, _up_edge(open_t)), selector.axes)
    assert far.flight.values.min() > 0


def test_a_warm_selector_leaves_no_sample_set_for_the_first_crossing_to_make(
    tmp_path: Path,
) -> None:
    """The footprints, flight envelopes and swept outlines every J_T reads are made when a
    warm selector is (`prepare_geometry`), not at the first crossing of a plan, where they
    cost about 0.2 s: J_T at a crossing with walls behind it (islands: the envelopes'
    interiors too) then finds every one in its cache."""
    cached = (ts_module.footprint_samples, envelope_samples, ts_module._swept_outlines)
    for f in cached:
        f.cache_clear()
    selector = JumpSelector()
    t = _scene(tmp_path, WALL_BEHIND)
    misses = [f.cache_info().misses for f in cached]
    selector.terrain_set(t, crossing_on_edge(t, _up_edge(t), (0.2, 0.0)))
    assert [f.cache_info().misses for f in cached] == misses
