"""J_T's landing term from touchdown to rest: d_f, psi_f are the rest pose; the rest footprint
must lie on the landing surface and the body swept over the optimiser's touchdown box must be
clear; nothing is allowed for a slide past d_f."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from omnijump.errors import InvalidInputError
from omnijump.jump.config import JumpConfig
from omnijump.robust import JumpSelector, NoiseScale, build_terrain_set, crossing_on_edge
from omnijump.robust.terrain_set import (
    ClearanceMap,
    Crossing,
    _window_masks,
    footprint_samples,
    swept_by_outline,
    swept_by_translations,
    swept_outline,
    terrain_set_key,
)
from omnijump.terrain.heightmap import rasterize_scene
from omnijump.terrain.scene_file import ROBOT_FOOTPRINT_HALF_M, load_scene
from omnijump.terrain.segment import segment
from omnijump.terrain.surfaces import Terrain

SCENES = Path(__file__).resolve().parents[1] / "scenes"
NOISE = NoiseScale()
# The slide allowance J_T carried before the landing phase: the rest footprint had to stay
# clear this much further along the jump.
OLD_SLIDE_M = 0.075


@pytest.fixture(scope="module")
def selector() -> JumpSelector:
    return JumpSelector(warm=False)


def terrain_of(name: str) -> Terrain:
    return segment(rasterize_scene(load_scene(SCENES / f"{name}.yaml")))


def up_edge(t: Terrain, min_height_m: float = 0.15) -> int:
    """The first edge up onto a surface within jumping height (the classifier's 0.30 m)."""
    return next(
        k
        for k, e in enumerate(t.edges)
        if e.to_surface is not None and min_height_m < e.height_diff_m <= 0.30
    )


@pytest.fixture(scope="module")
def ledge() -> tuple[Terrain, Crossing]:
    t = terrain_of("ledge-turn")
    return t, crossing_on_edge(t, up_edge(t), (1.70, 0.0))


def index_of(points: np.ndarray, value: float) -> int:
    return int(np.argmin(np.abs(points - value)))


def test_the_travel_comes_from_the_jump_config_and_is_checked(
    selector: JumpSelector, ledge: tuple[Terrain, Crossing]
) -> None:
    t, crossing = ledge
    travel = JumpConfig().landing_travel_max_m
    assert selector.landing_travel_m == travel
    ts = selector.terrain_set(t, crossing)
    assert ts.landing_travel_m == travel
    # The cache key holds the travel: a J_T made with another is never reused for this one.
    key = terrain_set_key(t, crossing, selector.axes, NOISE)
    assert key == terrain_set_key(t, crossing, selector.axes, NOISE, landing_travel_m=travel)
    assert key != terrain_set_key(t, crossing, selector.axes, NOISE, landing_travel_m=0.0)
    for bad in (-0.1, math.nan, 0.5):
        with pytest.raises(InvalidInputError, match="landing_travel_m"):
            build_terrain_set(t, crossing, selector.axes, NOISE, landing_travel_m=bad)
        with pytest.raises(InvalidInputError, match="landing_travel_m"):
            JumpSelector(selector.field, warm=False, landing_travel_m=bad)


def test_a_side_on_rest_pose_before_the_wall_of_a_shallow_ledge_is_admitted(
    selector: JumpSelector, ledge: tuple[Terrain, Crossing]
) -> None:
    """The ledge is 0.36 m deep, the robot 0.27 m wide (0.31 m with J_T's margins): it rests
    there side-on, close to the wall; the slide allowance asked for 7.5 cm more than the
    ledge has, at every d_f and yaw."""
    t, crossing = ledge
    ax_df, ax_pf = selector.axes[2], selector.axes[3]
    new = selector.terrain_set(t, crossing).landing.values
    admitted = np.argwhere(new >= 0)
    assert len(admitted)
    for i, j in admitted:
        d_f, psi_f = ax_df.points()[i], ax_pf.points()[j]
        # Side-on, nearer the wall than the edge's margin would need on its own.
        assert abs(abs(psi_f) - math.pi / 2) < 0.11
        hy = ROBOT_FOOTPRINT_HALF_M[1]
        assert 0.36 - (d_f + hy) < 0.08  # the footprint's far side within 8 cm of the wall
    # The old rule: the rest footprint clear at d_f and up to 7.5 cm past it.
    rest = build_terrain_set(t, crossing, selector.axes, NOISE, landing_travel_m=0.0)
    steps = math.ceil(OLD_SLIDE_M / ax_df.step - 1e-9)
    r = rest.landing.values
    slid = np.full_like(r, -np.inf)
    for i in range(ax_df.n - steps):
        slid[i] = r[i : i + steps + 1].min(axis=0)
    assert not np.any(slid >= 0)


@pytest.mark.parametrize(
    ("d_f_m", "psi_f_rad", "why"),
    [
        (0.25, math.pi / 2, "the feet and trunk in the back wall"),
        (0.30, -math.pi / 2, "the back wall"),
        (0.10, math.pi / 2, "the feet off the ledge's edge"),
        (0.175, 0.0, "facing the wall: the trunk in it"),
        (0.175, 0.8, "turned 45 deg: the corners in the wall and off the edge"),
    ],
)
def test_a_rest_pose_that_hits_the_wall_or_leaves_the_ledge_is_rejected(
    selector: JumpSelector,
    ledge: tuple[Terrain, Crossing],
    d_f_m: float,
    psi_f_rad: float,
    why: str,
) -> None:
    t, crossing = ledge
    ts = selector.terrain_set(t, crossing)
    x = np.array([[0.35, 0.0, d_f_m, psi_f_rad]])
    assert ts.landing(x)[0] < 0, why


def test_the_body_swept_from_touchdown_to_rest_must_clear_a_side_wall(
    selector: JumpSelector,
) -> None:
    """The nook of rotational-jump is closed at y = 0.40 by a tall side wall. A crossing 0.30
    m from it leaves the rest pose room, but a touchdown up to 0.15 m to the side brings the
    body (0.24 m half-length side-on) into the wall; far from it the travel changes nothing,
    and never moves the deepest rest pose: nothing lies past d_f."""
    t = terrain_of("rotational-jump")
    k = up_edge(t)
    ax_pf = selector.axes[3]
    side_on = index_of(ax_pf.points(), -math.pi / 2)

    def landing(y_m: float, travel_m: float) -> np.ndarray:
        crossing = crossing_on_edge(t, k, (0.44, y_m))
        ts = build_terrain_set(t, crossing, selector.axes, NOISE, landing_travel_m=travel_m)
        return ts.landing.values[:, side_on]

    near_rest, near_swept = landing(0.10, 0.0), landing(0.10, 0.15)
    assert np.any(near_rest > 0) and not np.any(near_swept >= 0)
    far_rest, far_swept = landing(-0.30, 0.0), landing(-0.30, 0.15)
    assert np.array_equal(far_rest > 0, far_swept > 0)
    assert np.flatnonzero(far_rest > 0).max() == np.flatnonzero(far_swept > 0).max()


def test_the_swept_outline_agrees_with_sampled_touchdowns(selector: JumpSelector) -> None:
    """Two ways to the swept region's clearance: its outline (the Minkowski sum of footprint
    and touchdown box) and the whole footprint at touchdowns sampled over the box (used
    where the map has islands). Both are lower bounds of the true clearance: the sampled one,
    which subtracts its translations' covering radius, is the lower, by less than that."""
    t = terrain_of("rotational-jump")
    crossing = crossing_on_edge(t, up_edge(t), (0.44, 0.0))
    ax_df, ax_pf = selector.axes[2], selector.axes[3]
    masks, x0, y0, res, _ = _window_masks(t, crossing, selector.axes, 0.02, 0.15)
    sweep = ClearanceMap.from_mask(masks["sweep"], x0, y0, res)
    by_outline = swept_by_outline(sweep, crossing.frame, ax_df, ax_pf, 0.02, 0.15)
    full, cover = footprint_samples(0.02)
    by_touchdowns = swept_by_translations(sweep, full, cover, crossing.frame, ax_df, ax_pf, 0.15)
    near = np.abs(by_outline) < 0.3  # where a wall is within reach
    assert near.sum() > 100
    gap = (by_outline - by_touchdowns)[near]
    assert gap.min() > -0.006  # the outline's own sampling: half its 1 cm spacing
    assert gap.max() < 0.5 * math.hypot(ax_df.step, 0.03) + cover + 0.006


def test_the_swept_outline_is_the_footprint_grown_by_the_box() -> None:
    hx, hy = ROBOT_FOOTPRINT_HALF_M
    pts, cover = swept_outline(math.pi / 2, 0.02, 0.15)
    assert cover <= 0.005 + 1e-12
    # Side-on: x from -(hy + margin) - travel to +(hy + margin), y within +-(hx + margin + travel).
    assert pts[:, 0].min() == pytest.approx(-(hy + 0.02) - 0.15)
    assert pts[:, 0].max() == pytest.approx(hy + 0.02)
    assert np.abs(pts[:, 1]).max() == pytest.approx(hx + 0.02 + 0.15)
    gaps = np.hypot(*np.diff(np.vstack([pts, pts[:1]]), axis=0).T)
    assert gaps.max() <= 2 * cover + 1e-9
    none, _ = swept_outline(0.0, 0.02, 0.0)  # no travel: the footprint's outline
    assert np.abs(none[:, 0]).max() == pytest.approx(hx + 0.02)
    assert np.abs(none[:, 1]).max() == pytest.approx(hy + 0.02)


@pytest.mark.parametrize(
    ("name", "point"),
    [("ledge-turn", (1.70, 0.0)), ("rotational-jump", (0.44, 0.0)), ("lateral-jump", None)],
)
def test_the_fine_outline_where_needed_gives_the_fine_outline_s_sets(
    selector: JumpSelector,
    monkeypatch: pytest.MonkeyPatch,
    name: str,
    point: tuple[float, float] | None,
) -> None:
    """J_T evaluates the 1 cm outline only where signs are open or next to a sign change
    (`lazy_outline_clearance`); its signed distances equal those of the 1 cm outline at
    every grid point, and differ from the 3 cm outline's."""
    import omnijump.robust.terrain_set as ts_module

    t = terrain_of(name)
    k = up_edge(t, 0.1)
    crossing = crossing_on_edge(t, k, point)
    lazy = build_terrain_set(t, crossing, selector.axes, NOISE)
    fine_share = []

    def eager(coarse, fine_at, cover, other=None):  # type: ignore[no-untyped-def]
        every = np.ones(coarse.shape, dtype=bool)
        fine_share.append(coarse.size)
        v = fine_at(every).reshape(coarse.shape)
        return v if other is None else np.minimum(v, other)

    monkeypatch.setattr(ts_module, "lazy_outline_clearance", eager)
    full = build_terrain_set(t, crossing, selector.axes, NOISE)
    assert fine_share  # the outline path was taken
    for part in ("takeoff", "landing", "sweep"):
        assert np.array_equal(getattr(lazy, part).values, getattr(full, part).values), part

    def coarse_only(coarse, fine_at, cover, other=None):  # type: ignore[no-untyped-def]
        return coarse if other is None else np.minimum(coarse, other)

    monkeypatch.setattr(ts_module, "lazy_outline_clearance", coarse_only)
    rough = build_terrain_set(t, crossing, selector.axes, NOISE)
    assert not np.array_equal(rough.landing.values, full.landing.values)


def test_sampled_touchdowns_skipped_above_a_bound_keep_the_least_with_it(
    selector: JumpSelector,
) -> None:
    """`swept_by_translations` with ``at_most``: footprints whose bound keeps them at or
    above it are not computed, and ``min(at_most, result)`` is the full computation's, to
    the bit; some results differ (skipped), so the check can fail."""
    t = terrain_of("rotational-jump")
    crossing = crossing_on_edge(t, up_edge(t), (0.44, 0.0))
    ax_df, ax_pf = selector.axes[2], selector.axes[3]
    masks, x0, y0, res, _ = _window_masks(t, crossing, selector.axes, 0.02, 0.15)
    sweep = ClearanceMap.from_mask(masks["sweep"], x0, y0, res)
    full, cover = footprint_samples(0.02)
    args = (sweep, full, cover, crossing.frame, ax_df, ax_pf, 0.15)
    every = swept_by_translations(*args)
    rng = np.random.default_rng(2)
    for at_most in (np.full(every.shape, -0.6), rng.uniform(-1.0, 0.1, every.shape)):
        skipped = swept_by_translations(*args, at_most)
        assert np.array_equal(np.minimum(at_most, skipped), np.minimum(at_most, every))
        assert not np.array_equal(skipped, every)
        assert np.all(skipped <= every)  # lower bounds stand in
