"""Robust jump selection: grids and distances, J_P's field, J_T, the PIA search, baselines."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from omnijump.errors import InvalidInputError, ModelFileError
from omnijump.learn.jfc import JFC
from omnijump.robust import (
    Axis,
    FeasibleActionSet,
    FeasibleField,
    Grid,
    JumpSelector,
    NoiseScale,
    build_field,
    crossing_on_edge,
    dense_grid_max,
    jfc_fingerprint,
    pia_search,
)
from omnijump.robust.grid import cell_max, max_pyramid, signed_distance
from omnijump.robust.physical import decision_grid, default_axes
from omnijump.robust.terrain_set import ClearanceMap, footprint_samples, has_islands
from omnijump.terrain.heightmap import rasterize_scene
from omnijump.terrain.scene_file import load_scene
from omnijump.terrain.segment import segment
from omnijump.terrain.surfaces import Terrain

SCENES = Path(__file__).resolve().parents[1] / "scenes"
NOISE = NoiseScale()


@pytest.fixture(scope="module")
def jfc() -> JFC:
    return JFC.load()


@pytest.fixture(scope="module")
def selector() -> JumpSelector:
    return JumpSelector()


def terrain_of(name: str) -> Terrain:
    return segment(rasterize_scene(load_scene(SCENES / f"{name}.yaml")))


@pytest.fixture(scope="module")
def lateral() -> Terrain:
    return terrain_of("lateral-jump")


def lateral_edge(t: Terrain) -> int:
    """Ground -> platform edge along the corridor (normal +y)."""
    for k, e in enumerate(t.edges):
        if e.to_surface is not None and e.height_diff_m > 0 and e.normal_world[1] > 0.99:
            return k
    raise AssertionError("no corridor edge")


# ---------------------------------------------------------------- grids and distances
def four_axes() -> tuple[Axis, ...]:
    return (
        Axis("d_i_m", 0.1, 0.6, 11),
        Axis("psi_i_rad", -2.0, 2.0, 17),
        Axis("d_f_m", 0.1, 0.6, 9),
        Axis("psi_f_rad", -2.2, 2.2, 13),
    )


def test_grid_interpolation_reproduces_multilinear_functions() -> None:
    axes = four_axes()
    pts = np.meshgrid(*[a.points() for a in axes], indexing="ij")
    f = 1.0 + 2.0 * pts[0] - pts[1] + 0.5 * pts[2] * pts[3] + pts[0] * pts[1] * pts[2]
    g = Grid(axes, (0, 1, 2, 3), f)
    x = np.random.default_rng(0).uniform([0.1, -2, 0.1, -2.2], [0.6, 2, 0.6, 2.2], (500, 4))
    want = 1.0 + 2.0 * x[:, 0] - x[:, 1] + 0.5 * x[:, 2] * x[:, 3] + x[:, 0] * x[:, 1] * x[:, 2]
    np.testing.assert_allclose(g(x), want, atol=1e-12)


def test_grid_box_maximum_is_exact_and_an_upper_bound() -> None:
    axes = four_axes()[:2]
    rng = np.random.default_rng(1)
    g = Grid(axes, (0, 1), rng.normal(size=(axes[0].n, axes[1].n)))
    for _ in range(50):
        # A box within two neighbouring cells along each axis (one grid line inside at most).
        lo, hi = np.zeros(4), np.zeros(4)
        for k, a in enumerate(axes):
            j = rng.integers(0, a.n - 2)
            ends = np.sort(rng.uniform(a.lo + j * a.step, a.lo + (j + 2) * a.step, 2))
            lo[k], hi[k] = ends
        # Samples across the box, its grid lines included (where the maximum can sit).
        ticks = []
        for k, a in enumerate(axes):
            pts = a.points()
            ticks.append(
                np.union1d(np.linspace(lo[k], hi[k], 41), pts[(pts > lo[k]) & (pts < hi[k])])
            )
        u, v = np.meshgrid(*ticks)
        dense = g(np.column_stack([u.ravel(), v.ravel(), np.zeros(u.size), np.zeros(u.size)])).max()
        bound = g.max_over_boxes(lo[None], hi[None])[0]
        assert bound >= dense - 1e-12
        assert bound <= dense + 1e-9  # the maximum sits on a grid line or a box corner


def test_max_pyramid_holds_block_maxima() -> None:
    v = np.random.default_rng(2).normal(size=(7, 9, 5))
    cells = cell_max(v)
    assert cells.shape == (6, 8, 4)
    assert cells[2, 3, 1] == v[2:4, 3:5, 1:3].max()
    pyr = max_pyramid(cells, -np.inf)
    assert pyr[-1].shape == (1, 1, 1) and pyr[-1][0, 0, 0] == v.max()
    assert pyr[1][1, 2, 0] == cells[2:4, 4:6, 0:2].max()


def _padded_pyramid(cells: np.ndarray, fill: float) -> list[np.ndarray]:
    """The pyramid by padding each level to even sizes and reshaping (the plain form)."""
    levels = [cells]
    while max(levels[-1].shape) > 1:
        m = np.pad(levels[-1], [(0, n % 2) for n in levels[-1].shape], constant_values=fill)
        shape = [k for n in m.shape for k in (n // 2, 2)]
        levels.append(m.reshape(shape).max(axis=tuple(range(1, 2 * m.ndim, 2))))
    return levels


def test_max_pyramid_agrees_with_padding_on_odd_and_unit_axes() -> None:
    rng = np.random.default_rng(5)
    for shape, dtype, fill in (
        ((7, 9, 5), np.float64, -np.inf), ((1, 6), np.float64, 0.25),
        ((13, 1, 3), np.int8, -128), ((2, 2), np.int8, 5),
    ):  # fmt: skip
        cells = (rng.normal(size=shape) * 40).astype(dtype)
        got, want = max_pyramid(cells, fill), _padded_pyramid(cells, fill)
        assert len(got) == len(want)
        for g, w in zip(got, want, strict=True):
            assert g.dtype == w.dtype and g.shape == w.shape
            np.testing.assert_array_equal(g, w)


def test_signed_distance_of_a_disc_is_accurate_below_the_grid_step() -> None:
    n, step = 81, 0.05
    x = (np.arange(n) - 40) * step
    u, v = np.meshgrid(x, x, indexing="ij")
    r = np.hypot(u, v)
    sdf = signed_distance(1.0 - r, 0.0, (step, step))
    exact = 1.0 - r
    assert np.all(np.sign(sdf[np.abs(exact) > step]) == np.sign(exact[np.abs(exact) > step]))
    assert np.abs(sdf - exact).max() < 0.25 * step


# ---------------------------------------------------------------- J_P's distance field
def test_grid_decision_equals_the_classifier(jfc: JFC) -> None:
    axes = default_axes(jfc)
    k = 5
    d = decision_grid(jfc, axes, k)
    rng = np.random.default_rng(3)
    idx = [rng.integers(0, a.n, 300) for a in axes[1:]]
    pts = np.column_stack(
        [np.full(300, axes[0].points()[k])]
        + [a.points()[i] for a, i in zip(axes[1:], idx, strict=True)]
    )
    np.testing.assert_allclose(d[tuple(idx)], jfc.decision(pts), atol=1e-9)


def test_shipped_field_belongs_to_the_shipped_classifier_and_is_symmetric(jfc: JFC) -> None:
    field = FeasibleField.load()
    assert field.jfc_sha256 == jfc_fingerprint(jfc)
    field.check_for(jfc, NOISE)
    q = field.sdf_q
    np.testing.assert_array_equal(q, q[:, :, ::-1, :, ::-1])
    # Its sign agrees with the classifier at grid points (the zero level lies between).
    axes = field.axes
    dec = decision_grid(jfc, axes, 10)
    inside = dec >= jfc.threshold
    assert np.all(q[10][inside] >= 0)
    assert np.all(q[10][~inside] <= 0)


def test_field_rebuilt_from_a_small_grid_round_trips_and_refuses_other_models(
    jfc: JFC, tmp_path: Path
) -> None:
    ranges = jfc.param_ranges
    axes = tuple(
        Axis(n, lo, hi, k)
        for (n, (lo, hi)), k in zip(ranges.items(), (3, 6, 9, 6, 11), strict=True)
    )
    field = build_field(jfc, NOISE, axes)
    path = field.save(tmp_path / "field.npz")
    back = FeasibleField.load(path)
    np.testing.assert_array_equal(back.sdf_q, field.sdf_q)
    other = dataclasses.replace(jfc, threshold=jfc.threshold + 0.1)
    with pytest.raises(ModelFileError, match="classifier"):
        back.check_for(other, NOISE)
    with pytest.raises(ModelFileError, match="sigmas"):
        back.check_for(jfc, NoiseScale(0.05, 0.1))
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ModelFileError):
        FeasibleField.load(tmp_path / "bad.npz")


# ---------------------------------------------------------------- J_T
def test_clearance_is_negative_over_disallowed_cells_and_outline_needs_no_islands() -> None:
    allowed = np.ones((60, 60), dtype=bool)
    allowed[:, 40:] = False  # a wall from x = 0.8 m
    cmap = ClearanceMap.from_mask(allowed, 0.01, 0.01, 0.02)
    samples, cover = footprint_samples(0.0)
    poses = np.array([[0.4, 0.6, 0.0], [0.7, 0.6, 0.0], [0.6, 0.6, math.pi / 2]])
    c = cmap.footprint_clearance(poses, samples, cover)
    # Half length 0.22: 0.4 m clears the wall at 0.8 by ~0.18; 0.7 m overlaps it; turned by
    # 90 deg the half width 0.135 faces it: 0.8 - 0.6 - 0.135 = 0.065.
    assert c[0] == pytest.approx(0.18, abs=0.03)
    assert c[1] < 0
    assert c[2] == pytest.approx(0.065, abs=0.03)
    assert not has_islands(allowed)
    holed = allowed.copy()
    holed[20:23, 20:23] = False
    assert has_islands(holed)


def test_corridor_only_admits_a_sideways_take_off(lateral: Terrain, selector: JumpSelector) -> None:
    k = lateral_edge(lateral)
    crossing = crossing_on_edge(lateral, k, (1.1, 0.14))
    assert crossing.h_obs_m == pytest.approx(0.20, abs=0.01)
    ts = selector.terrain_set(lateral, crossing)
    x = np.array(
        [[0.2, 0.0, 0.3, 0.0], [0.2, math.pi / 2, 0.3, 0.0], [0.2, -math.pi / 2, 0.3, 0.0]]
    )
    t = ts.takeoff(x)
    assert t[0] < 0  # facing the platform, the 0.44 m robot does not fit the 0.44 m corridor
    assert t[1] > 0 and t[2] > 0
    assert ts.landing(x)[0] > 0  # the platform is wide open


def test_down_into_the_corridor_only_a_sideways_landing_fits(
    lateral: Terrain, selector: JumpSelector
) -> None:
    """J_T of a jump down: from the platform into the 0.44 m corridor beside it, the mirror of
    the jump up. The rest footprint must fit the corridor: side-on it does, facing across
    (along the edge normal) the robot is longer than the corridor is wide."""
    k = next(
        k
        for k, e in enumerate(lateral.edges)
        if e.to_surface is not None and e.height_diff_m < 0 and e.normal_world[1] < -0.99
    )
    crossing = crossing_on_edge(lateral, k, (1.1, 0.14))
    assert crossing.h_obs_m == pytest.approx(-0.20, abs=0.01)
    ts = selector.terrain_set(lateral, crossing)
    x = np.array(
        [[0.3, 0.0, 0.2, 0.0], [0.3, 0.0, 0.2, math.pi / 2], [0.3, 0.0, 0.2, -math.pi / 2]]
    )
    assert ts.takeoff(x)[0] > 0  # the platform is wide open
    rest = ts.landing(x)
    assert rest[0] < 0 and rest[1] > 0 and rest[2] > 0
    # The platform the jump leaves is taller than the corridor it lands in: a rest this near
    # the edge has its touchdown box reaching back under the platform.
    assert ts.landing(np.array([[0.3, 0.0, 0.12, math.pi / 2]]))[0] < 0


def test_crossing_point_must_lie_on_the_edge(lateral: Terrain) -> None:
    k = lateral_edge(lateral)
    with pytest.raises(InvalidInputError, match="crossing"):
        crossing_on_edge(lateral, k, (1.1, 0.8))
    with pytest.raises(InvalidInputError, match="edge"):
        crossing_on_edge(lateral, 999)


# ---------------------------------------------------------------- PIA
def ball_set(centre: np.ndarray, radius_sigma: float) -> FeasibleActionSet:
    """J_T-free set whose J_P part is a ball in sigma units: the PIA is known exactly."""
    axes = tuple(Axis(a.name, a.lo, a.hi, a.n) for a in default_axes(JFC.load())[1:])
    pts = np.stack(np.meshgrid(*[a.points() for a in axes], indexing="ij"), axis=-1)
    dist = np.linalg.norm((pts - centre) / NOISE.sigmas(), axis=-1)
    q = np.clip(np.rint((radius_sigma - dist) / 0.1), -127, 127).astype(np.int8)
    from omnijump.robust.physical import PhysicalSlice

    grid = Grid(axes, (0, 1, 2, 3), q, 0.1)
    pyr = max_pyramid(cell_max(q), -128)
    phys = PhysicalSlice(0.2, (grid, grid), (1.0, 0.0), (pyr, pyr))
    lo = np.array([a.lo for a in axes])
    hi = np.array([a.hi for a in axes])
    return FeasibleActionSet(axes, 0.2, phys, None, lo, hi, NOISE)  # type: ignore[arg-type]


def test_pia_of_a_ball_is_its_centre() -> None:
    centre = np.array([0.325, 0.4, 0.375, -0.5])  # a grid point: the cone's peak is sampled
    fa = ball_set(centre, 3.0)
    r = pia_search(fa)
    assert not r.empty
    assert r.gamma_sigma >= 3.0 - 0.1 - r.tolerance_sigma  # quantised to 0.1 sigma
    assert np.linalg.norm((r.x - centre) / NOISE.sigmas()) < 0.1
    assert r.upper_bound_sigma - r.gamma_sigma <= r.tolerance_sigma + 1e-9


def test_pia_reports_an_empty_set() -> None:
    fa = ball_set(np.array([0.33, 0.41, 0.37, -0.52]), -0.5)
    r = pia_search(fa)
    assert r.empty and r.x is None and r.upper_bound_sigma <= r.tolerance_sigma


def test_pia_matches_a_dense_grid_on_the_lateral_jump(
    lateral: Terrain, selector: JumpSelector
) -> None:
    crossing = crossing_on_edge(lateral, lateral_edge(lateral), (1.1, 0.14))
    fa = selector.feasible_set(lateral, crossing)
    assert fa is not None
    r = pia_search(fa)
    assert not r.empty and r.gamma_sigma > 0
    best, _ = dense_grid_max(fa, (26, 81, 26, 89))
    assert best <= r.gamma_sigma + r.tolerance_sigma  # global optimum within the tolerance
    assert r.gamma_sigma <= r.upper_bound_sigma
    assert fa.value(r.x[None])[0] == pytest.approx(r.gamma_sigma)


def test_restricted_domain_and_bad_arguments(lateral: Terrain, selector: JumpSelector) -> None:
    crossing = crossing_on_edge(lateral, lateral_edge(lateral), (1.1, 0.14))
    fa = selector.feasible_set(lateral, crossing)
    assert fa is not None
    lo, hi = fa.box_lo.copy(), fa.box_hi.copy()
    lo[[1, 3]] = hi[[1, 3]] = 0.0
    r = pia_search(fa, lo, hi)
    assert r.empty  # facing the platform does not fit the corridor
    with pytest.raises(InvalidInputError, match="tolerance"):
        pia_search(fa, tolerance_sigma=0.0)
    with pytest.raises(InvalidInputError, match="domain"):
        pia_search(fa, fa.box_hi, fa.box_lo)


# ---------------------------------------------------------------- selection methods
def test_methods_on_the_lateral_jump(lateral: Terrain, selector: JumpSelector) -> None:
    crossing = crossing_on_edge(lateral, lateral_edge(lateral), (1.1, 0.14))
    sel = {m: selector.select(lateral, crossing, m, seed=1) for m in
           ("pia", "random-feasible", "terrain-centre", "sagittal", "frontal")}  # fmt: skip
    # The corridor is 0.44 m wide: the legs' flight envelope against the wall behind the
    # take-off leaves under half a sigma (1.3 sigma with the standing footprint alone).
    assert sel["pia"].found and sel["pia"].gamma_sigma > 0.25
    assert sel["sagittal"].empty and not sel["sagittal"].found
    assert sel["frontal"].found
    for m in ("random-feasible", "frontal"):
        assert sel[m].gamma_sigma <= sel["pia"].gamma_sigma + selector.tolerance_sigma
    assert sel["random-feasible"].gamma_sigma >= 0
    again = selector.select(lateral, crossing, "random-feasible", seed=1)
    assert again.params == sel["random-feasible"].params
    # terrain-centre maximises the terrain's margin, whatever the classifier says.
    fa = sel["pia"].feasible_set
    assert fa is not None

    def jt(s):
        p = s.params
        x = np.array([[p.d_i_m, p.psi_i_rad, p.d_f_m, p.psi_f_rad]])
        parts = fa.parts(x)
        return min(parts[k][0] for k in ("takeoff", "landing", "sweep", "flight", "box"))

    assert jt(sel["terrain-centre"]) >= jt(sel["pia"]) - selector.tolerance_sigma
    # Poses agree with the parameters in the crossing's frame.
    takeoff, landing = sel["pia"].poses_world()  # type: ignore[misc]
    p = sel["pia"].params
    assert math.dist(takeoff[:2], crossing.point_world_m) == pytest.approx(p.d_i_m)
    assert math.dist(landing[:2], crossing.point_world_m) == pytest.approx(p.d_f_m)
    assert landing[1] > 0.14 > takeoff[1]
    with pytest.raises(InvalidInputError, match="method"):
        selector.select(lateral, crossing, "best")


def test_rotational_jump_lands_turned(selector: JumpSelector) -> None:
    t = terrain_of("rotational-jump")
    k = next(
        k for k, e in enumerate(t.edges) if e.to_surface is not None and e.height_diff_m > 0.15
    )
    crossing = crossing_on_edge(t, k)
    pia = selector.select(t, crossing, "pia")
    assert pia.found
    assert abs(abs(pia.params.psi_f_rad) - math.pi / 2) < 0.35  # type: ignore[union-attr]
    assert selector.select(t, crossing, "sagittal").empty


def test_a_step_beyond_the_classifier_range_has_no_jump(selector: JumpSelector) -> None:
    """A drop, judged by a classifier of jumps up only (the shipped field cut at h_obs 0)."""
    from tests.test_plan import up_only

    t = terrain_of("lateral-jump")
    k = next(k for k, e in enumerate(t.edges) if e.to_surface is not None and e.height_diff_m < 0)
    sel = JumpSelector(up_only(selector.field)).select(t, crossing_on_edge(t, k))
    assert sel.empty and "range" in sel.reason
    assert not selector.select(t, crossing_on_edge(t, k)).empty  # the shipped one jumps down


def test_slices_plot(lateral: Terrain, selector: JumpSelector, tmp_path: Path) -> None:
    from omnijump.viz.pia_plot import plot_selection

    crossing = crossing_on_edge(lateral, lateral_edge(lateral), (1.1, 0.14))
    for method in ("pia", "sagittal"):
        out = plot_selection(
            selector.select(lateral, crossing, method), lateral, tmp_path / f"{method}.png"
        )
        assert out.stat().st_size > 10_000
    with pytest.raises(InvalidInputError, match="png"):
        plot_selection(selector.select(lateral, crossing), lateral, tmp_path / "x.jpg")
