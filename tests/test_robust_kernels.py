"""The compiled kernels (`omnijump.robust.kernels`) against numpy references on random inputs.

Each reference is the numpy form the kernel replaced, written out here: the footprint
clearance, F = min of the parts, the exact bound over boxes inside a cell, and the pattern
search that polishes incumbents.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from omnijump.bench.pia import _pick_edge, random_crossing_scene
from omnijump.geometry import FloatArray
from omnijump.robust import FeasibleActionSet, JumpSelector, crossing_on_edge
from omnijump.robust import pia as pia_module
from omnijump.robust.grid import cell_box_max_and_centre
from omnijump.robust.pia import box_distance
from omnijump.robust.terrain_set import ClearanceMap, bilinear, footprint_samples
from omnijump.terrain.heightmap import rasterize_scene
from omnijump.terrain.segment import segment


@pytest.fixture(scope="module")
def sets() -> list[FeasibleActionSet]:
    """J_FA at a few random crossings (walls beside some), as `bench pia` draws them."""
    selector = JumpSelector(warm=False)
    rng = np.random.default_rng(3)
    out: list[FeasibleActionSet] = []
    while len(out) < 3:
        scene, normal_yaw = random_crossing_scene(rng)
        terrain = segment(rasterize_scene(scene))
        k = _pick_edge(terrain, normal_yaw)
        if k is None:
            continue
        fa = selector.feasible_set(terrain, crossing_on_edge(terrain, k))
        if fa is not None:
            out.append(fa)
    return out


def footprint_reference(
    cmap: ClearanceMap, poses: FloatArray, samples: FloatArray, cover: float
) -> FloatArray:
    c = np.cos(poses[:, 2])[:, None]
    s = np.sin(poses[:, 2])[:, None]
    px = poses[:, 0:1] + c * samples[None, :, 0] - s * samples[None, :, 1]
    py = poses[:, 1:2] + s * samples[None, :, 0] + c * samples[None, :, 1]
    tx, ty = (px - cmap.x0_m) / cmap.res_m, (py - cmap.y0_m) / cmap.res_m
    out: FloatArray = bilinear(cmap.values_m, tx, ty).min(axis=1) - cover
    return out


def test_footprint_clearance_equals_its_numpy_form_to_the_bit() -> None:
    rng = np.random.default_rng(0)
    allowed = rng.random((60, 80)) < 0.9
    allowed[20:40, 30:60] = True
    cmap = ClearanceMap.from_mask(allowed, -0.5, 0.2, 0.02)
    # Poses on the map, near it and well beyond it (the border value is used there).
    poses = np.column_stack(
        [rng.uniform(-1.0, 1.6, 500), rng.uniform(-0.5, 1.9, 500), rng.uniform(-7, 7, 500)]
    )
    for interior in (True, False):
        samples, cover = footprint_samples(0.02, interior)
        got = cmap.footprint_clearance(poses, samples, cover)
        assert np.array_equal(got, footprint_reference(cmap, poses, samples, cover))
    assert cmap.footprint_clearance(np.zeros((0, 3)), samples, cover).shape == (0,)


def test_footprint_clearance_of_poses_in_sequence_equals_its_numpy_form_to_the_bit() -> None:
    """Poses each near the one before (a turn in place, a walk that turns as it goes, a
    grid by yaw) are where the kernel skips samples that cannot be a pose's least: its
    values stay those of every sample. With a bound on the map's slope that is too small
    they would not (the check can fail)."""
    from omnijump.robust import kernels

    rng = np.random.default_rng(8)
    allowed = rng.random((70, 90)) < 0.97
    allowed[10:25, 5:40] = False  # a wall beside the poses
    cmap = ClearanceMap.from_mask(allowed, -0.6, -0.4, 0.02)
    assert 1.0 <= cmap.lipschitz_per_m <= math.sqrt(2.0) + 1e-12  # a distance map's
    n = 400
    turn = np.column_stack([np.full(n, 0.3), np.full(n, 0.1), np.linspace(-3.0, 3.0, n)])
    walk = np.column_stack(
        [np.linspace(-0.4, 1.0, n), 0.2 * np.sin(np.linspace(0, 4, n)), np.linspace(0, 2, n)]
    )
    d, yaw = np.meshgrid(np.linspace(-0.3, 0.5, 21), np.linspace(-2.2, 2.2, 45), indexing="ij")
    grid = np.column_stack([d.ravel(), 0.05 * d.ravel(), yaw.ravel()])
    skipped_wrongly = False
    for poses in (turn, walk, grid):
        for interior in (True, False):
            samples, cover = footprint_samples(0.02, interior)
            ref = footprint_reference(cmap, poses, samples, cover)
            assert np.array_equal(cmap.footprint_clearance(poses, samples, cover), ref)
            values = np.ascontiguousarray(cmap.values_m)
            px, py = np.ascontiguousarray(poses[:, 0]), np.ascontiguousarray(poses[:, 1])
            c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
            su, sv = np.ascontiguousarray(samples[:, 0]), np.ascontiguousarray(samples[:, 1])
            at = (cmap.x0_m, cmap.y0_m, cmap.res_m, 0.0, 0.0)
            low = kernels.footprint_min(values, px, py, c, s, su, sv, *at, 0.05) - cover
            skipped_wrongly |= not np.array_equal(low, ref)
    assert skipped_wrongly
    with pytest.raises(ValueError, match="lip"):
        kernels.footprint_min(values, px, py, c, s, su, sv, *at, math.inf)


def test_a_footprint_fits_where_every_poses_clearance_is_at_least_zero() -> None:
    """`ClearanceMap.footprint_fits` (stopping at the first sample below the cover,
    skipping those its slope bound keeps above it) against ``np.all(clearance >= 0)`` on
    walks beside a wall, close enough to touch it on some and clear of it on others; with
    too small a slope bound it skips a sample that was below the cover (the check can
    fail)."""
    from omnijump.plan.plan import interpolate_walk
    from omnijump.robust import kernels

    rng = np.random.default_rng(21)
    allowed = np.ones((80, 100), dtype=bool)
    allowed[30:50, 40:60] = False  # a box in the middle of the map
    cmap = ClearanceMap.from_mask(allowed, 0.0, 0.0, 0.02)
    samples, cover = footprint_samples(0.0)
    answers = []
    wrong_lip_said_yes = False
    for _ in range(300):
        pts = rng.uniform([0.1, 0.1, -3.0], [1.9, 1.5, 3.0], (int(rng.integers(2, 5)), 3))
        poses = interpolate_walk(tuple(tuple(float(v) for v in p) for p in pts))
        want = bool(np.all(cmap.footprint_clearance(poses, samples, cover) >= 0))
        assert cmap.footprint_fits(poses, samples, cover) == want
        answers.append(want)
        args = (
            np.ascontiguousarray(cmap.values_m), np.ascontiguousarray(poses[:, 0]),
            np.ascontiguousarray(poses[:, 1]), np.cos(poses[:, 2]), np.sin(poses[:, 2]),
            np.ascontiguousarray(samples[:, 0]), np.ascontiguousarray(samples[:, 1]),
            cmap.x0_m, cmap.y0_m, cmap.res_m, 0.0, 0.0,
        )  # fmt: skip
        wrong_lip_said_yes |= kernels.footprint_clear(*args, 0.0, cover) and not want
    assert 0 < sum(answers) < len(answers)  # both answers were asked for
    assert wrong_lip_said_yes
    with pytest.raises(ValueError, match="lip"):
        kernels.footprint_clear(*args, -1.0, cover)


def test_region_clearances_are_each_regions_footprint_clearance(monkeypatch) -> None:
    """`ClearanceMap.region_clearances`, every region at the poses marked for it in one
    call (serial and threaded), against `footprint_clearance` of each region at its poses
    alone; NaN where a region was not asked for."""
    from omnijump.robust import kernels

    rng = np.random.default_rng(13)
    allowed = rng.random((70, 90)) < 0.95
    allowed[20:35, 30:50] = False
    cmap = ClearanceMap.from_mask(allowed, -0.4, -0.3, 0.02)
    d = np.linspace(-0.2, 0.9, 40)
    poses = np.column_stack([d, 0.1 * d, np.full(len(d), 0.4)])
    regions = [
        (rng.uniform(-0.4, 0.4, (int(rng.integers(1, 60)), 2)), float(rng.uniform(0, 0.02)))
        for _ in range(9)
    ]
    need = rng.random((len(poses), len(regions))) < 0.6
    need[:, 3] = False  # a region not asked for at all
    for threaded in (False, True):
        monkeypatch.setattr(kernels, "parallel", lambda work, on=threaded: on)
        got = cmap.region_clearances(poses, regions, need)
        for j, (samples, cover) in enumerate(regions):
            rows = need[:, j]
            want = cmap.footprint_clearance(poses[rows], samples, cover)
            assert np.array_equal(got[rows, j], want)
            assert np.isnan(got[~rows, j]).all()
    assert np.isnan(cmap.region_clearances(poses, regions, np.zeros_like(need))).all()


def test_crossing_distances_equal_a_k_d_tree_over_the_crossings() -> None:
    """`kernels.crossing_sq_distance` (separable passes) against the nearest of the zero
    crossings on the grid's edges by scipy's k-d tree, on grids of one to four axes with
    steps of their own, exact zeros among the values; both forms agree to the bit."""
    from scipy.spatial import cKDTree

    from omnijump.robust import kernels

    rng = np.random.default_rng(9)
    checked = 0
    while checked < 120:
        shape = tuple(int(v) for v in rng.integers(1, 12, int(rng.integers(1, 5))))
        v = rng.normal(size=shape)
        if checked % 3 == 0:
            v = np.round(v)  # crossings at grid points
        if not ((v >= 0).any() and (v < 0).any()):
            continue
        steps = rng.uniform(0.3, 2.0, len(shape))
        crossings = []
        for k in range(v.ndim):
            a, b = v.take(range(shape[k] - 1), axis=k), v.take(range(1, shape[k]), axis=k)
            idx = np.nonzero((a >= 0) != (b >= 0))
            pts = np.column_stack(idx).astype(float)
            pts[:, k] += a[idx] / (a[idx] - b[idx])
            crossings.append(pts * steps)
        points = np.indices(shape).reshape(len(shape), -1).T * steps
        ref = cKDTree(np.concatenate(crossings)).query(points)[0]
        flat, dims = np.ascontiguousarray(v).reshape(-1), np.array(shape, dtype=np.intp)
        serial = kernels._crossing_sq_distance_serial(flat, dims, steps)
        np.testing.assert_allclose(np.sqrt(serial), ref, rtol=1e-12, atol=1e-12)
        threaded = kernels._crossing_sq_distance_parallel(flat, dims, steps, 3)
        assert np.array_equal(serial, threaded)
        checked += 1
    none = kernels.crossing_sq_distance(np.ones(6), np.array([2, 3], dtype=np.intp), np.ones(2))
    assert np.all(np.isinf(none))


def value_reference(fa: FeasibleActionSet, x: FloatArray) -> FloatArray:
    return np.asarray(np.min(np.stack(list(fa.parts(x).values())), axis=0))


def random_points(fa: FeasibleActionSet, rng: np.random.Generator, n: int) -> FloatArray:
    """Points across the box and a little beyond it (clamped look-ups)."""
    span = fa.box_hi - fa.box_lo
    return rng.uniform(fa.box_lo - 0.05 * span, fa.box_hi + 0.05 * span, size=(n, 4))


def test_set_value_equals_the_least_of_its_parts(sets: list[FeasibleActionSet]) -> None:
    rng = np.random.default_rng(1)
    for fa in sets:
        x = random_points(fa, rng, 3000)
        np.testing.assert_allclose(fa.value(x), value_reference(fa, x), rtol=0, atol=1e-12)
        # One point alone, as a 1-D array.
        assert fa.value(x[0]).shape == (1,)
    # Without a terrain part or without a classifier part.
    fa = sets[0]
    for part in ({"terrain": None}, {"physical": None}):
        other = FeasibleActionSet(
            **{**{f: getattr(fa, f) for f in ("axes", "h_obs_m", "physical", "terrain")}, **part},
            box_lo=fa.box_lo,
            box_hi=fa.box_hi,
            noise=fa.noise,
        )
        x = random_points(other, rng, 500)
        np.testing.assert_allclose(other.value(x), value_reference(other, x), rtol=0, atol=1e-12)


def box_bound_reference(
    fa: FeasibleActionSet, lo: FloatArray, hi: FloatArray, tolerance: float
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """The numpy form of `FeasibleActionSet.box_bound` (exact bounds per part)."""
    mid = 0.5 * (lo + hi)
    box_max = fa._box_max(lo, hi)
    box_mid = box_distance(mid, fa.box_lo, fa.box_hi, fa.sigmas)
    bound, centre = box_max.copy(), box_mid.copy()
    useful = np.zeros(lo.shape, dtype=bool)
    useful |= (box_max - box_mid > 0.25 * tolerance)[:, None]
    parts = []
    if fa.physical is not None:
        p_max, p_mid = cell_box_max_and_centre(fa.physical.grids, fa.physical.weights, lo, hi)
        parts.append((p_max, p_mid, (0, 1, 2, 3)))
    for g, offset, _ in fa._terrain_pyramids:
        if offset == 0:
            t_max, t_mid = cell_box_max_and_centre((g,), (1.0,), lo, hi)
        else:
            t_max, t_mid = g.max_over_boxes(lo, hi), g(mid)
        parts.append((t_max, t_mid, g.dims))
    for p_max, p_mid, dims in parts:
        np.minimum(bound, p_max, out=bound)
        np.minimum(centre, p_mid, out=centre)
        gap = p_max - p_mid > 0.25 * tolerance
        for d in dims:
            useful[:, d] |= gap
    return bound, centre, useful


def random_boxes(
    fa: FeasibleActionSet, rng: np.random.Generator, n: int
) -> tuple[FloatArray, FloatArray]:
    """Boxes each inside one classifier-grid cell, some flat along some axes."""
    steps = np.array([a.step for a in fa.axes])
    cells = np.column_stack([rng.integers(0, a.n - 1, n) for a in fa.axes])
    cell_lo = np.array([a.lo for a in fa.axes]) + cells * steps
    lo = cell_lo + rng.random((n, 4)) * steps
    hi = lo + rng.random((n, 4)) * (cell_lo + steps - lo)
    flat = rng.random((n, 4)) < 0.1
    hi[flat] = lo[flat]
    return lo, hi


def test_box_bound_equals_its_numpy_form(sets: list[FeasibleActionSet]) -> None:
    rng = np.random.default_rng(2)
    for fa in sets:
        lo, hi = random_boxes(fa, rng, 2000)
        for tol in (0.1, 0.02):
            bound, centre, useful = fa.box_bound(lo, hi, tol)
            r_bound, r_centre, r_useful = box_bound_reference(fa, lo, hi, tol)
            np.testing.assert_allclose(bound, r_bound, rtol=0, atol=1e-12)
            np.testing.assert_allclose(centre, r_centre, rtol=0, atol=1e-12)
            assert np.array_equal(useful, r_useful)
        # The bound is an upper bound: no point of a box exceeds it.
        x = lo + rng.random(lo.shape) * (hi - lo)
        assert np.all(fa.value(x) <= bound + 1e-9)


def test_block_bounds_equal_their_numpy_form_to_the_bit(sets: list[FeasibleActionSet]) -> None:
    """The compiled block phase (`FeasibleActionSet.block_bounds`) against `block_bound`
    and `block_extent`, at every level of the search, with and without the classifier's
    part (J_T alone, as the terrain-centre baseline searches it) and the terrain's."""
    rng = np.random.default_rng(4)
    for fa in sets:
        variants = [
            fa,
            FeasibleActionSet(
                fa.axes, fa.h_obs_m, None, fa.terrain, fa.box_lo, fa.box_hi, fa.noise
            ),
            FeasibleActionSet(
                fa.axes, fa.h_obs_m, fa.physical, None, fa.box_lo, fa.box_hi, fa.noise
            ),
        ]
        top = max(math.ceil(math.log2(a.n - 1)) for a in fa.axes)
        for v in variants:
            for level in range(top, -1, -1):
                n_blocks = [max(1, ((a.n - 2) >> level) + 1) for a in fa.axes]
                blocks = np.column_stack([rng.integers(0, n, 300) for n in n_blocks])
                bound, lo, hi = v.block_bounds(level, blocks)
                r_lo, r_hi = v.block_extent(level, blocks)
                assert np.array_equal(bound, v.block_bound(level, blocks))
                assert np.array_equal(lo, r_lo) and np.array_equal(hi, r_hi)


def polish_reference(
    fa: FeasibleActionSet, starts: FloatArray, values: FloatArray, dlo: FloatArray,
    dhi: FloatArray, tol: float,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    x, f = starts.copy(), values.copy()
    step = 0.5
    while step >= tol:
        for _ in range(2):
            cand = np.clip(
                x[:, None, :] + step * pia_module._DIRECTIONS[None] * fa.sigmas, dlo, dhi
            )
            fc = value_reference(fa, cand.reshape(-1, 4)).reshape(len(x), -1)
            j = np.argmax(fc, axis=1)
            better = fc[np.arange(len(x)), j] > f
            if not better.any():
                break
            x[better] = cand[better, j[better]]
            f[better] = fc[better, j[better]]
        step *= 0.5
    return x, f


def test_polish_equals_its_numpy_form(sets: list[FeasibleActionSet]) -> None:
    rng = np.random.default_rng(4)
    for fa in sets:
        starts = random_points(fa, rng, 5).clip(fa.box_lo, fa.box_hi)
        f0 = fa.value(starts)
        for tol in (0.1, 0.03):
            x, f = pia_module._polish(fa, starts, f0, fa.box_lo, fa.box_hi, tol)
            rx, rf = polish_reference(fa, starts, f0, fa.box_lo, fa.box_hi, tol)
            np.testing.assert_allclose(f, rf, rtol=0, atol=1e-9)
            np.testing.assert_allclose(x, rx, rtol=0, atol=1e-9)
            assert np.all(f >= f0)
    assert math.isfinite(float(f.max()))


def test_squared_edt_equals_scipys_transform_to_the_bit() -> None:
    from scipy import ndimage

    from omnijump.robust import kernels

    rng = np.random.default_rng(5)
    for _ in range(60):
        ny, nx = (int(v) for v in rng.integers(1, 50, 2))
        mask = rng.random((ny, nx)) < rng.uniform(0.02, 0.98)
        if mask.all() or not mask.any():
            assert np.all(np.isinf(kernels.squared_edt(np.zeros_like(mask))))
            continue
        ref = ndimage.distance_transform_edt(mask)  # from set cells to the nearest unset
        assert np.array_equal(np.sqrt(kernels.squared_edt(~mask)), ref)


def test_a_walk_map_on_its_window_is_the_whole_maps() -> None:
    from omnijump.geometry import Box, Pose2
    from omnijump.plan.plan import walk_map, walk_surfaces
    from omnijump.terrain.scene_file import Bounds, Scene

    boxes = (Box((1.0, 0.0, 0.1), (0.8, 1.2, 0.2), 0.4), Box((-0.5, 1.0, 0.3), (0.2, 1.0, 0.6), 0))
    scene = Scene("w", boxes, Pose2(0, 0, 0), Bounds((-1.5, 2.5), (-1.5, 2.0)))
    terrain = segment(rasterize_scene(scene))
    hm = terrain.heightmap
    res = hm.resolution_m
    rng = np.random.default_rng(6)
    for sid in range(len(terrain.surfaces)):
        window = walk_map(terrain, sid, {})
        allowed = np.isin(terrain.labels, walk_surfaces(terrain, sid))
        whole = ClearanceMap.from_mask(
            allowed, hm.origin_m[0] + 0.5 * res, hm.origin_m[1] + 0.5 * res, res
        )
        x0, x1, y0, y1 = hm.extent_m
        x, y = rng.uniform(x0, x1, 4000), rng.uniform(y0, y1, 4000)
        a, b = window(x, y), whole(x, y)
        assert np.array_equal(np.sign(a), np.sign(b))
        i, j, _ = hm.cell_index(x, y)
        near = (
            (j - window.col0 >= 1)
            & (j - window.col0 < window.values_m.shape[1] - 1)
            & (i - window.row0 >= 1)
            & (i - window.row0 < window.values_m.shape[0] - 1)
        )
        assert near.any() and np.array_equal(a[near], b[near])


def test_the_motion_check_equals_surface_at_and_valid() -> None:
    """`TerrainIndex.segment` and `point_valid` (compiled) against the numpy look-ups on
    random segments."""
    from omnijump.geometry import Box, Pose2
    from omnijump.plan.coarse import TerrainIndex
    from omnijump.terrain.scene_file import Bounds, Scene

    boxes = (Box((1.0, 0.2, 0.1), (0.8, 1.2, 0.2), 0.4), Box((-0.4, 1.0, 0.3), (0.2, 1.0, 0.6), 0))
    scene = Scene("m", boxes, Pose2(0, 0, 0), Bounds((-1.5, 2.5), (-1.5, 2.0)))
    index = TerrainIndex(segment(rasterize_scene(scene)))
    x0, x1, y0, y1 = index.terrain.heightmap.extent_m
    rng = np.random.default_rng(7)
    for _ in range(300):
        p0 = rng.uniform((x0 - 0.2, y0 - 0.2), (x1 + 0.2, y1 + 0.2))
        p1 = p0 + rng.normal(0, 0.5, 2)
        n = max(2, math.ceil(float(np.linalg.norm(p1 - p0)) / 0.02) + 1)
        sid, ok = index.segment(p0, p1, n, 0.135)
        t = np.linspace(0.0, 1.0, n)
        pts = p0[None, :] + t[:, None] * (p1 - p0)[None, :]
        assert np.array_equal(sid, index.surface_at(pts[:, 0], pts[:, 1]))
        assert np.array_equal(ok, index.valid(pts[:, 0], pts[:, 1], 0.135))
        # One point at a time (the planner's state check): the same answers.
        assert [index.point_valid(x, y, 0.135) for x, y in pts[:: max(1, n // 7)]] == list(
            ok[:: max(1, n // 7)]
        )
    answers = {index.point_valid(x, y, 0.135) for x, y in rng.uniform((x0, y0), (x1, y1), (99, 2))}
    assert answers == {True, False}


def test_clearance_values_equal_their_scipy_form() -> None:
    from scipy import ndimage

    rng = np.random.default_rng(8)
    for _ in range(40):
        ny, nx = (int(v) for v in rng.integers(2, 60, 2))
        allowed = rng.random((ny, nx)) < rng.uniform(0.05, 0.95)
        allowed[0, 0], allowed[-1, -1] = True, False
        res = 0.02
        inside = ndimage.distance_transform_edt(allowed) * res
        outside = ndimage.distance_transform_edt(~allowed) * res
        ref = np.where(allowed, inside - 0.5 * res, -(outside - 0.5 * res))
        assert np.array_equal(ClearanceMap.from_mask(allowed, 0.0, 0.0, res).values_m, ref)


def test_the_kernels_threaded_forms_give_their_serial_forms_values_to_the_bit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Every kernel with a threaded form, forced on and forced off, on the work of whole
    selections at random crossings: J_T's grids, F at random points, the bounds over boxes
    and the jump selected, all the same."""
    from omnijump.robust import kernels

    selector = JumpSelector(warm=False)
    rng = np.random.default_rng(5)
    picked = []
    while len(picked) < 3:
        scene, normal_yaw = random_crossing_scene(rng)
        terrain = segment(rasterize_scene(scene))
        k = _pick_edge(terrain, normal_yaw)
        if k is not None:
            picked.append((terrain, crossing_on_edge(terrain, k)))
    mask = rng.random((120, 150)) < 0.7
    out: dict[bool, list[object]] = {}
    for threaded in (False, True):
        # Both forms must be compiled for the threads to matter: numba's pool has two here.
        assert kernels.threads() > 1 or not threaded
        monkeypatch.setattr(kernels, "parallel", lambda work, on=threaded: on)
        got: list[object] = [ClearanceMap.from_mask(mask, 0.0, 0.0, 0.02).values_m]
        for terrain, crossing in picked:
            ts = selector.terrain_set(terrain, crossing)
            got += [g.values for g in ts.terms]
            fa = selector.feasible_set(terrain, crossing, ts)
            assert fa is not None
            pts = random_points(fa, np.random.default_rng(6), 3000)
            lo, hi = random_boxes(fa, np.random.default_rng(7), 3000)
            got += [fa.value(pts), *fa.box_bound(lo, hi, 0.05)]
            sel = selector.select(terrain, crossing, "pia", seed=0)
            got.append((sel.params, sel.gamma_sigma, sel.reason))
        out[threaded] = got
    assert len(out[False]) == len(out[True])
    for a, b in zip(out[False], out[True], strict=True):
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b)
        else:
            assert a == b


def _islands_by_labels(allowed: np.ndarray) -> bool:
    from scipy import ndimage

    labels, n = ndimage.label(~allowed)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    return bool(n > np.count_nonzero(border > 0))


def test_enclosed_regions_are_found_as_scipys_labels_find_them() -> None:
    """`has_islands` against labelling the disallowed regions (4-connected) and looking for
    one off the border, on random masks of every density and thin shapes, and on a ring
    whose hole a single diagonal gap does not open (4-connectivity)."""
    from omnijump.robust.terrain_set import has_islands

    rng = np.random.default_rng(11)
    found = set()
    for _ in range(400):
        shape = (int(rng.integers(1, 30)), int(rng.integers(1, 30)))
        allowed = rng.random(shape) < rng.uniform(0.0, 1.0)
        expect = _islands_by_labels(allowed)
        assert has_islands(allowed) == expect, allowed
        found.add(expect)
    assert found == {True, False}  # both answers were asked for
    ring = np.ones((7, 7), dtype=bool)
    ring[3, 3] = False
    assert has_islands(ring) and _islands_by_labels(ring)
    ring[2, 2] = ring[1, 1] = ring[0, 0] = False  # touches the border only diagonally
    assert has_islands(ring) and _islands_by_labels(ring)
    ring[2, 2] = ring[1, 1] = ring[0, 0] = True
    ring[2, 3] = ring[1, 3] = ring[0, 3] = False  # a 4-connected way out
    assert not has_islands(ring) and not _islands_by_labels(ring)


def test_terrain_pyramids_are_the_numpy_pyramids_of_the_cells_maxima() -> None:
    """`kernels.terrain_pyramid` against `pack_pyramid(max_pyramid(cell_max(v), -inf))`,
    level by level to the bit, on 2-D and 3-D grids of odd and even sizes (and ones of two
    points an axis); a grid it cannot take is refused."""
    from omnijump.robust import kernels
    from omnijump.robust.grid import cell_max, max_pyramid
    from omnijump.robust.pia import unpack_pyramid

    rng = np.random.default_rng(5)
    for _ in range(200):
        shape = tuple(int(n) for n in rng.integers(2, 24, int(rng.integers(2, 4))))
        v = rng.normal(size=shape)
        v[rng.random(shape) < 0.05] = np.inf
        got = kernels.terrain_pyramid(v)
        levels = max_pyramid(cell_max(v), -np.inf)
        want = kernels.pack_pyramid(levels)
        assert np.array_equal(got.values, want.values)
        assert np.array_equal(got.starts, want.starts)
        assert np.array_equal(got.shapes, want.shapes)
        for a, b in zip(unpack_pyramid(got, v.ndim), levels, strict=True):
            assert np.array_equal(a, b)
    for bad in (np.zeros(5), np.zeros((1, 4)), np.zeros((2, 2, 2, 2))):
        with pytest.raises(ValueError, match="2-D or 3-D"):
            kernels.terrain_pyramid(bad)


def test_the_searchs_children_and_halves_are_their_numpy_forms() -> None:
    """The PIA search's block children and its pruning and halving of boxes, compiled,
    against their numpy forms on random blocks, domains and boxes (flat sides, no axis
    allowed, ties, none kept)."""
    from omnijump.robust import kernels
    from omnijump.robust.pia import _children

    offsets = np.array(np.meshgrid(*[[0, 1]] * 4, indexing="ij")).reshape(4, -1).T
    rng = np.random.default_rng(17)
    for _ in range(200):
        level = int(rng.integers(0, 5))
        cell_lo = rng.integers(0, 20, 4)
        cell_hi = cell_lo + rng.integers(0, 30, 4)
        blocks = rng.integers(0, (cell_hi >> (level + 1)) + 2, (int(rng.integers(0, 40)), 4))
        kids = (2 * blocks[:, None, :] + offsets[None, :, :]).reshape(-1, 4)
        ok = np.all((kids >= (cell_lo >> level)) & (kids <= (cell_hi >> level)), axis=1)
        assert np.array_equal(_children(blocks, level, cell_lo, cell_hi), kids[ok])
    sigmas = np.array([0.05, 0.1, 0.05, 0.1])
    for _ in range(200):
        n = int(rng.integers(1, 30))
        lo = rng.uniform(-1, 1, (n, 4))
        hi = lo + rng.choice([0.0, 0.1, 0.2], (n, 4))  # ties and flat sides
        allowed = rng.random((n, 4)) < 0.5
        width = (hi - lo) / sigmas
        pick = np.where(allowed, width, -1.0)
        k = np.argmax(pick, axis=1)
        flat = pick[np.arange(n), k] <= 0
        k[flat] = np.argmax(width[flat], axis=1)
        mid = 0.5 * (lo[np.arange(n), k] + hi[np.arange(n), k])
        a_hi, b_lo = hi.copy(), lo.copy()
        a_hi[np.arange(n), k] = mid
        b_lo[np.arange(n), k] = mid
        got_lo, got_hi = kernels.halve_longest(lo, hi, sigmas, allowed)
        assert np.array_equal(got_lo, np.concatenate([lo, b_lo]))
        assert np.array_equal(got_hi, np.concatenate([a_hi, hi]))
        # Pruned first: the kept boxes (in order) halved, the largest pruned bound.
        bound = rng.choice([-1.0, 0.0, 0.5, 1.0], n) + rng.normal(0, 0.1, n)
        threshold = float(rng.choice([-5.0, 0.3, 5.0]))
        keep = bound > threshold
        kept_lo, kept_hi, pruned = kernels.prune_and_halve(
            lo, hi, bound, allowed, threshold, sigmas
        )
        want_lo, want_hi = kernels.halve_longest(
            lo[keep].copy(), hi[keep].copy(), sigmas, allowed[keep].copy()
        )
        assert np.array_equal(kept_lo, want_lo) and np.array_equal(kept_hi, want_hi)
        assert pruned == (bound[~keep].max() if (~keep).any() else -np.inf)
