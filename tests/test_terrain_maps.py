"""Height maps and point clouds: rasters, files in every format, outliers, shadows, holes."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from omnijump.errors import InputFileError, InvalidInputError
from omnijump.terrain import (
    HeightMap,
    PointCloud,
    heightmap_from_cloud,
    load_cloud,
    parse_scene,
    rasterize_scene,
    save_cloud,
    segment,
)
from omnijump.terrain.pointcloud import remove_outliers

STEP = """
omnijump_scene: 1
bounds_m: {x: [0.0, 2.0], y: [0.0, 1.0]}
boxes: [{center_m: [1.5, 0.5, 0.1], size_m: [1.0, 2.0, 0.2]}]
start: {x_m: 0.4, y_m: 0.5}
"""


def test_raster_follows_the_grid_convention() -> None:
    hm = rasterize_scene(parse_scene(STEP), 0.02)
    assert hm.shape == (50, 100) and hm.origin_m == (0.0, 0.0)
    assert hm.extent_m == pytest.approx((0.0, 2.0, 0.0, 1.0))
    # Row i is y, column j is x; the step is at x = 1.0, between columns 49 and 50.
    assert np.all(hm.heights_m[:, :50] == 0.0) and np.all(hm.heights_m[:, 50:] == 0.2)
    assert hm.heights_at_m(1.01, 0.3) == pytest.approx(0.2)
    assert np.isnan(hm.heights_at_m(2.5, 0.3))
    assert not hm.heights_m.flags.writeable


def test_heightmap_npz_round_trip_and_errors(tmp_path: Path) -> None:
    hm = rasterize_scene(parse_scene(STEP), 0.05)
    path = hm.save(tmp_path / "map.npz")
    back = HeightMap.load(path)
    np.testing.assert_array_equal(back.heights_m, hm.heights_m)
    assert back.resolution_m == 0.05 and back.origin_m == hm.origin_m
    np.savez(tmp_path / "nores.npz", heights_m=np.zeros((4, 4)), origin_m=np.zeros(2))
    with pytest.raises(InputFileError, match="resolution_m"):
        HeightMap.load(tmp_path / "nores.npz")
    np.savez(
        tmp_path / "nan.npz", heights_m=np.full((4, 4), np.nan), resolution_m=0.1, origin_m=[0, 0]
    )
    with pytest.raises(InputFileError, match=r"heights_m.*finite"):
        HeightMap.load(tmp_path / "nan.npz")
    np.savez(tmp_path / "neg.npz", heights_m=np.zeros((4, 4)), resolution_m=-1, origin_m=[0, 0])
    with pytest.raises(InputFileError, match="resolution_m"):
        HeightMap.load(tmp_path / "neg.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(InputFileError, match="npz"):
        HeightMap.load(tmp_path / "junk.npz")
    with pytest.raises(InputFileError, match="not found"):
        HeightMap.load(tmp_path / "missing.npz")
    with pytest.raises(InvalidInputError, match="heights_m"):
        HeightMap(np.zeros(5), 0.1, (0.0, 0.0))


def _cloud(rng: np.random.Generator) -> PointCloud:
    pts = np.column_stack([rng.uniform(0, 2, 5000), rng.uniform(0, 1, 5000), np.zeros(5000)])
    pts[pts[:, 0] > 1.0, 2] = 0.2
    return PointCloud(pts, viewpoint_world_m=(0.1, 0.5, 0.35))


@pytest.mark.parametrize("name", ["c.npy", "c.ply", "c_ascii.ply", "c.pcd"])
def test_cloud_files_round_trip(tmp_path: Path, name: str) -> None:
    cloud = _cloud(np.random.default_rng(0))
    path = save_cloud(cloud, tmp_path / name, ascii="ascii" in name)
    back = load_cloud(path)
    np.testing.assert_allclose(back.points_world_m, cloud.points_world_m, atol=1e-5)
    if path.suffix != ".npy":
        assert back.viewpoint_world_m == pytest.approx(cloud.viewpoint_world_m)


def test_binary_pcd_and_ply_with_extra_properties(tmp_path: Path) -> None:
    pts = _cloud(np.random.default_rng(1)).points_world_m[:50]
    rec = np.zeros(50, dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("i", "<u1")])
    rec["x"], rec["y"], rec["z"] = pts.T
    header = (
        "VERSION 0.7\nFIELDS x y z intensity\nSIZE 8 8 8 1\nTYPE F F F U\nCOUNT 1 1 1 1\n"
        "WIDTH 50\nHEIGHT 1\nPOINTS 50\nDATA binary\n"
    )
    (tmp_path / "b.pcd").write_bytes(header.encode() + rec.tobytes())
    np.testing.assert_allclose(load_cloud(tmp_path / "b.pcd").points_world_m, pts)
    header = (
        "ply\nformat binary_little_endian 1.0\nelement vertex 50\nproperty double x\n"
        "property double y\nproperty double z\nproperty uchar i\nelement face 0\n"
        "property list uchar int vertex_indices\nend_header\n"
    )
    (tmp_path / "b.ply").write_bytes(header.encode() + rec.tobytes())
    cloud = load_cloud(tmp_path / "b.ply")
    np.testing.assert_allclose(cloud.points_world_m, pts)
    assert cloud.viewpoint_world_m is None


@pytest.mark.parametrize(
    ("name", "content", "words"),
    [
        ("a.xyz", b"", ("npy, .ply or .pcd",)),
        ("a.ply", b"solid\n", ("ply",)),
        (
            "a.ply",
            b"ply\nformat binary_big_endian 1.0\nelement vertex 20\nproperty float x\n"
            b"property float y\nproperty float z\nend_header\n" + bytes(240),
            ("big_endian",),
        ),
        (
            "a.ply",
            b"ply\nformat ascii 1.0\nelement vertex 20\nproperty float x\nproperty float y\n"
            b"end_header\n",
            ("x, y, z",),
        ),
        (
            "a.ply",
            b"ply\nformat ascii 1.0\nelement vertex 20\nproperty float x\nproperty float y\n"
            b"property float z\nend_header\n1 2 3\n",
            ("20 lines",),
        ),
        (
            "a.ply",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 20\nproperty float x\n"
            b"property float y\nproperty float z\nend_header\n" + bytes(10),
            ("240 bytes",),
        ),
        ("a.pcd", b"FIELDS x y\nSIZE 4 4\nTYPE F F\nPOINTS 20\nDATA ascii\n", ("x, y and z",)),
        (
            "a.pcd",
            b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 20\n"
            b"DATA binary_compressed\n",
            ("binary_compressed",),
        ),
        ("a.npy", b"garbage", ("npy",)),
    ],
)
def test_bad_cloud_files_are_clear(
    tmp_path: Path, name: str, content: bytes, words: tuple[str, ...]
) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(InputFileError) as info:
        load_cloud(path)
    for word in words:
        assert word in str(info.value)


def test_npy_cloud_shape_and_nan_rows(tmp_path: Path) -> None:
    np.save(tmp_path / "flat.npy", np.zeros((20, 2)))
    with pytest.raises(InputFileError, match="N x 3"):
        load_cloud(tmp_path / "flat.npy")
    pts = np.random.default_rng(2).uniform(size=(30, 3))
    pts[::3] = np.nan  # a depth camera's missing returns: dropped, not an error
    np.save(tmp_path / "nan.npy", pts)
    assert len(load_cloud(tmp_path / "nan.npy")) == 20


def test_outlier_removal_drops_flying_points() -> None:
    rng = np.random.default_rng(3)
    ground = np.column_stack([rng.uniform(0, 1, 4000), rng.uniform(0, 1, 4000), np.zeros(4000)])
    flying = rng.uniform([0, 0, 0.3], [1, 1, 1.0], size=(20, 3))
    keep = remove_outliers(np.vstack([ground, flying]))
    assert keep[:4000].mean() > 0.98
    assert keep[4000:].mean() < 0.2


def test_shadows_fill_low_and_sampling_gaps_fill_from_their_surface() -> None:
    """A platform seen from x < 1: its top has a sampling gap, the ground behind it a shadow."""
    rng = np.random.default_rng(4)
    n = 40000
    x = rng.uniform(0.0, 3.0, n)
    y = rng.uniform(0.0, 1.0, n)
    top = (x >= 1.0) & (x < 2.0)
    z = np.where(top, 0.2, 0.0)
    seen = ~((x >= 2.0) & (x < 2.6)) & ~((x > 1.4) & (x < 1.5))  # shadow; gap on the top
    pts = np.column_stack([x, y, z])[seen]
    g = heightmap_from_cloud(PointCloud(pts, (0.0, 0.5, 0.35)), 0.02, ((0, 3), (0, 1)))
    hm = g.heightmap
    assert g.fill_method == "line_of_sight"
    assert not hm.observed[:, 72].any() and not hm.observed[:, 110].any()
    # The gap on the top (but in the map's first and last rows, where the line of sight
    # leaves the map before it meets the top again: nothing beyond, so the floor).
    np.testing.assert_allclose(hm.heights_m[1:-1, 72], 0.2)
    np.testing.assert_allclose(hm.heights_m[:, 110], 0.0, atol=1e-9)  # the shadow
    # Without a viewpoint the nearest observed cell is used up to 10 cm, the floor beyond.
    g2 = heightmap_from_cloud(PointCloud(pts), 0.02, ((0, 3), (0, 1)))
    assert g2.fill_method == "nearest"
    np.testing.assert_allclose(g2.heightmap.heights_m[:, 72], 0.2)
    assert np.all(g2.heightmap.heights_m[:, 115] == pytest.approx(0.0))


def test_median_per_cell_resists_noise() -> None:
    rng = np.random.default_rng(5)
    pts = np.column_stack(
        [rng.uniform(0, 1, 50000), rng.uniform(0, 1, 50000), rng.normal(0.1, 0.01, 50000)]
    )
    hm = heightmap_from_cloud(PointCloud(pts), 0.05, ((0, 1), (0, 1))).heightmap
    assert np.abs(hm.heights_m - 0.1).max() < 0.01


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.sampled_from([".ply", ".pcd", ".npy"]), st.binary(max_size=400))
def test_fuzz_cloud_files(tmp_path: Path, suffix: str, content: bytes) -> None:
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(content)
    try:
        load_cloud(path)
    except InputFileError as exc:
        assert str(exc).startswith(str(path))


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.sampled_from(
        [
            b"ply\nformat ascii 1.0\n",
            b"ply\nformat binary_little_endian 1.0\n",
            b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n",
        ]
    ),
    st.lists(
        st.sampled_from(
            [
                b"element vertex 12\n",
                b"property float x\n",
                b"property float y\n",
                b"property float z\n",
                b"property list uchar int v\n",
                b"comment x\n",
                b"end_header\n",
                b"POINTS 12\n",
                b"COUNT 1 1 1\n",
                b"DATA ascii\n",
                b"DATA binary\n",
                b"1 2 3\n",
                b"nan 1 2\n",
                bytes(48),
                b"element face 1\n",
            ]
        ),
        max_size=25,
    ).map(b"".join),
)
def test_fuzz_cloud_headers(tmp_path: Path, head: bytes, body: bytes) -> None:
    suffix = ".ply" if head.startswith(b"ply") else ".pcd"
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(head + body)
    try:
        cloud = load_cloud(path)
        assert np.all(np.isfinite(cloud.points_world_m))
    except InputFileError as exc:
        assert str(exc).startswith(str(path))


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 40), st.integers(2, 40), st.integers(0, 2**32 - 1), st.floats(0.0, 0.5))
def test_fuzz_segment_any_map(ny: int, nx: int, seed: int, roughness: float) -> None:
    rng = np.random.default_rng(seed)
    steps = np.cumsum(rng.choice([0.0, 0.0, 0.0, 0.1, -0.1, 0.4], size=(ny, nx)), axis=1)
    heights = steps + rng.normal(0, roughness * 0.01, (ny, nx))
    terrain = segment(HeightMap(heights, 0.02, (0.0, 0.0)))
    assert terrain.check_ok(), terrain.check()
