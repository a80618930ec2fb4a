"""Hostile and careless terrain files: every header field checked, no silent truncation, no
huge allocation from a declared size, positions that keep their precision, fuzzed loaders."""

import io
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from omnijump.errors import InputFileError, InvalidInputError
from omnijump.terrain import HeightMap, PointCloud, load_cloud
from omnijump.terrain.pointcloud import remove_outliers
from omnijump.terrain.sources import load_source

XYZ = "property float x\nproperty float y\nproperty float z\n"
ROWS = "".join(f"{0.1 * i:.1f} {0.05 * i:.2f} 0.0\n" for i in range(20))


def _pcd(head: str, body: str | bytes = ROWS, kind: str = "ascii") -> bytes:
    data = body.encode() if isinstance(body, str) else body
    return f"VERSION 0.7\n{head}DATA {kind}\n".encode() + data


PCD_HEAD = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 20\nHEIGHT 1\nPOINTS 20\n"


def _ply(head: str, body: str | bytes = ROWS, fmt: str = "ascii 1.0") -> bytes:
    data = body.encode() if isinstance(body, str) else body
    return f"ply\nformat {fmt}\n{head}end_header\n".encode() + data


def _load(tmp_path: Path, name: str, content: bytes) -> InputFileError:
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(InputFileError) as info:
        load_cloud(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    return info.value


def test_good_headers_still_load(tmp_path: Path) -> None:
    for name, content in [
        ("a.pcd", _pcd(PCD_HEAD)),
        ("b.pcd", _pcd(PCD_HEAD.replace("WIDTH 20\nHEIGHT 1\n", "WIDTH 4\nHEIGHT 5\n"))),
        ("c.pcd", _pcd(PCD_HEAD.replace("POINTS 20\n", ""))),  # WIDTH x HEIGHT points
        ("d.pcd", _pcd(PCD_HEAD, ROWS + "\n\n")),  # blank lines at the end
        ("e.ply", _ply("element vertex 20\n" + XYZ)),
        ("f.ply", _ply("element vertex 20\n" + XYZ, bytes(240), "binary_little_endian 1.0")),
        (
            "g.ply",
            _ply(
                "element vertex 20\n" + XYZ + "element face 0\n"
                "property list uchar int vertex_indices\n"
            ),
        ),
    ]:
        path = tmp_path / name
        path.write_bytes(content)
        assert len(load_cloud(path)) == 20, name


@pytest.mark.parametrize(
    ("content", "words"),
    [
        # item 8 of the issue: POINTS smaller than the data was truncated without a word
        (_pcd(PCD_HEAD.replace("20", "15")), ("PCD data", "15 lines", "20 lines")),
        (_pcd(PCD_HEAD, ROWS + "1 2 3\n"), ("PCD data", "20 lines", "21 lines")),
        (
            _pcd(PCD_HEAD.replace("WIDTH 20", "WIDTH 7")),
            ("PCD WIDTH", "WIDTH x HEIGHT", "7"),
        ),
        (_pcd(PCD_HEAD, bytes(240 + 4), "binary"), ("PCD data", "240 bytes", "244")),
        (_pcd(PCD_HEAD, bytes(200), "binary"), ("PCD data", "240 bytes", "200")),
        (_pcd(PCD_HEAD + "POINTS 20\n"), ("PCD POINTS", "once")),
        (_pcd(PCD_HEAD + "COLOUR red\n"), ("PCD header", "COLOUR red")),
        (b"X 0.7\n" + _pcd(PCD_HEAD)[12:], ("PCD header", "X 0.7")),
        (b"VERSION 9.1\n" + _pcd(PCD_HEAD)[12:], ("PCD VERSION", "9.1")),
        (_pcd(PCD_HEAD.replace("TYPE F F F", "TYPE F F Q")), ("PCD TYPE", "Q")),
        (_pcd(PCD_HEAD.replace("SIZE 4 4 4", "SIZE 4 4 3")), ("PCD SIZE", "3")),
        (_pcd(PCD_HEAD.replace("SIZE 4 4 4", "SIZE 4 4 x")), ("PCD SIZE", "'4 4 x'")),
        (_pcd(PCD_HEAD.replace("COUNT 1 1 1", "COUNT 1 1 0")), ("PCD COUNT", "0")),
        (_pcd(PCD_HEAD.replace("COUNT 1 1 1", "COUNT 1 1 99999999999")), ("PCD COUNT",)),
        (_pcd(PCD_HEAD.replace("FIELDS x y z", "FIELDS x y x")), ("PCD FIELDS", "once")),
        (_pcd(PCD_HEAD.replace("POINTS 20", "POINTS -20")), ("PCD POINTS", "-20")),
        (_pcd(PCD_HEAD.replace("POINTS 20", "POINTS 9" * 5000)), ("PCD POINTS",)),
        (_pcd(PCD_HEAD + "VIEWPOINT 0 0 1e300 1 0 0 0\n"), ("PCD VIEWPOINT", "1000")),
        (_pcd(PCD_HEAD + "VIEWPOINT 0 0 1\n"), ("PCD VIEWPOINT", "7 finite numbers")),
        (_pcd(PCD_HEAD, ROWS.replace("0.0\n", "0.0 7\n", 1)), ("PCD data", "line 1")),
        (_pcd(PCD_HEAD, ROWS.replace("0.0\n", "zero\n", 1)), ("PCD data", "'zero'")),
        (_pcd(PCD_HEAD, ROWS.replace("0.0\n", "1e300\n", 1)), ("PCD point 0", "1000 m")),
        (_pcd(PCD_HEAD, ROWS.replace("0.0\n", "nan\n", 12)), ("PCD data", "finite", "8 of 20")),
        (_pcd(PCD_HEAD, "", "binary_compressed"), ("PCD DATA", "binary_compressed")),
    ],
)
def test_bad_pcd_headers_and_data_name_the_field(
    tmp_path: Path, content: bytes, words: tuple[str, ...]
) -> None:
    message = str(_load(tmp_path, "bad.pcd", content))
    for word in words:
        assert word in message, message


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (_ply("element vertex 20\n" + XYZ, fmt="ascii 2.0"), ("PLY format", "ascii 2.0", "1.0")),
        (_ply("element vertex 20\n" + XYZ, fmt="ascii"), ("PLY format", "'ascii'")),
        (b"plyx\n" + _ply("element vertex 20\n" + XYZ)[4:], ("PLY header", "plyx")),
        (_ply("element vertex 20\n" + XYZ, ROWS + "1 2 3\n"), ("PLY data", "21 lines", "20")),
        (_ply("element vertex 15\n" + XYZ), ("PLY data", "15 lines", "20")),
        (
            _ply("element vertex 20\n" + XYZ, bytes(244), "binary_little_endian 1.0"),
            ("PLY data", "240 bytes", "244"),
        ),
        (_ply("element vertex 20\n" + XYZ + "property float x\n"), ("PLY property", "once")),
        (_ply("element vertex 20\n" + XYZ + "element vertex 20\n"), ("PLY element", "once")),
        (
            _ply("element vertex 20\n" + XYZ + "property list uchar foo v\n"),
            ("PLY property", "foo"),
        ),
        (_ply("element vertex " + "9" * 5000 + "\n" + XYZ), ("PLY element",)),
        (_ply("element vertex 20\n" + XYZ + "format ascii 1.0\n"), ("PLY format", "once")),
        (
            _ply("element vertex 20\n" + XYZ, ROWS.replace("0.0\n", "-2e3\n", 1)),
            ("PLY vertex 0", "1000 m"),
        ),
        (
            _ply("comment omnijump viewpoint_world_m 0 0 5000\nelement vertex 20\n" + XYZ),
            ("PLY viewpoint comment", "1000"),
        ),
    ],
)
def test_bad_ply_headers_and_data_name_the_field(
    tmp_path: Path, content: bytes, words: tuple[str, ...]
) -> None:
    message = str(_load(tmp_path, "bad.ply", content))
    for word in words:
        assert word in message, message


def _npy_header(shape: tuple[int, ...], descr: str = "<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": descr, "fortran_order": False, "shape": shape}
    )
    return b"\x93NUMPY\x01\x00" + buf.getvalue()[8:]


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (_npy_header((10**11, 3)), ("array", "100000000000", "at most")),  # no 2.4 TB allocation
        (_npy_header((20, 3)) + bytes(100), ("array", "480 bytes", "100")),
        (_npy_header((20, 3)) + bytes(490), ("array", "480 bytes", "490")),
        (_npy_header((20, 3), "<c16") + bytes(960), ("array", "complex")),
        (_npy_header((20, 3), "|b1") + bytes(60), ("array", "bool")),
        (_npy_header((20, 2)) + bytes(320), ("array", "N x 3")),
    ],
)
def test_npy_clouds_are_checked_from_their_header(
    tmp_path: Path, content: bytes, words: tuple[str, ...]
) -> None:
    t0 = time.perf_counter()
    message = str(_load(tmp_path, "bad.npy", content))
    assert time.perf_counter() - t0 < 1.0
    for word in words:
        assert word in message, message


def test_npy_clouds_of_other_dtypes_and_orders_load(tmp_path: Path) -> None:
    pts = np.random.default_rng(0).uniform(0, 5, (30, 3))
    for i, a in enumerate([pts, pts.astype(">f4"), np.asfortranarray(pts), pts.astype("<i2")]):
        np.save(tmp_path / f"{i}.npy", a)
        np.testing.assert_allclose(load_cloud(tmp_path / f"{i}.npy").points_world_m, a, 1e-6)


def test_cloud_positions_and_viewpoints_are_bounded_like_scene_coordinates() -> None:
    pts = np.zeros((20, 3))
    pts[:, 0] = np.arange(20)
    pts[7, 1] = 1e300
    with pytest.raises(InvalidInputError, match=r"points_world_m.*1000 m.*row 7"):
        PointCloud(pts)
    with pytest.raises(InvalidInputError, match=r"viewpoint_world_m.*1000 m"):
        PointCloud(np.zeros((20, 3)), (0.0, 5e3, 0.0))
    # The outlier filter's own limit names the extent it found (item 9 of the issue).
    with pytest.raises(
        InvalidInputError, match=r"cloud: expected at most \d+ m across .*, got '1500 m across'"
    ):
        remove_outliers(np.array([[0.0, 0, 0]] * 10 + [[1500.0, 0, 0]] * 10), voxel_m=0.0005)


def _npz(path: Path, **arrays: object) -> Path:
    np.savez(path, **arrays)  # type: ignore[arg-type]
    return path


@pytest.mark.parametrize(
    ("arrays", "words"),
    [
        ({"origin_m": [1e300, 0.0]}, ("origin_m", "1002 m")),
        ({"origin_m": [999.0, 0.0]}, ("origin_m", "1002 m", "1019")),  # the far edge
        ({"origin_m": [0.0, 0.0, 0.0]}, ("origin_m", "two")),
        ({"origin_m": "ab"}, ("origin_m",)),
        ({"heights_m": np.full((20, 20), 1e300)}, ("heights_m", "3000 m")),
        ({"heights_m": np.zeros((20, 20), bool)}, ("heights_m", "numbers")),
        ({"resolution_m": [0.1, 0.1]}, ("resolution_m", "one number")),
        ({"observed": np.ones((3, 3), bool)}, ("observed", "(20, 20)")),
    ],
)
def test_bad_height_map_fields_are_named(
    tmp_path: Path, arrays: dict[str, object], words: tuple[str, ...]
) -> None:
    good: dict[str, object] = {
        "heights_m": np.zeros((20, 20)),
        "resolution_m": 1.0,
        "origin_m": [0.0, 0.0],
    }
    path = _npz(tmp_path / "bad.npz", **(good | arrays))
    with pytest.raises(InputFileError) as info:
        HeightMap.load(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    for word in words:
        assert word in message, message


def _npz_with_member(path: Path, name: str, member: bytes) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr(name, member)
    return path


def test_height_map_arrays_are_checked_from_their_header(tmp_path: Path) -> None:
    # A member that declares 10^10 cells: refused before anything is allocated.
    path = _npz_with_member(tmp_path / "huge.npz", "heights_m.npy", _npy_header((10**5, 10**5)))
    t0 = time.perf_counter()
    with pytest.raises(
        InputFileError, match=r"huge.npz: heights_m: expected at most 25000000 items"
    ):
        HeightMap.load(path)
    assert time.perf_counter() - t0 < 1.0
    path = _npz_with_member(tmp_path / "short.npz", "heights_m.npy", _npy_header((4, 4)))
    with pytest.raises(InputFileError, match=r"short.npz: heights_m"):
        HeightMap.load(path)
    path = _npz_with_member(tmp_path / "pickle.npz", "heights_m.npy", _npy_header((4,), "|O"))
    with pytest.raises(InputFileError, match=r"pickle.npz: heights_m"):
        HeightMap.load(path)


def test_gridding_problems_of_a_cloud_file_name_the_file(tmp_path: Path) -> None:
    pts = np.zeros((20, 3))
    pts[:, 0] = np.linspace(0, 1, 20)
    pts[10:] += (900.0, 900.0, 0.0)  # two clusters: too large an area at 1 mm
    np.save(tmp_path / "far.npy", pts)
    with pytest.raises(InvalidInputError, match="resolution_m"):  # the CLI: --resolution
        load_source(tmp_path / "far.npy", 0.001)
    # Ten points and one flying pixel: nine are left for the map once the filter drops it.
    few = np.vstack([np.random.default_rng(0).uniform(0, 0.5, (10, 3)) * (1, 1, 0), (5, 5, 0)])
    np.save(tmp_path / "few.npy", few[1:])
    with pytest.raises(InputFileError, match=r"few.npy: cloud: expected at least 10 points"):
        load_source(tmp_path / "few.npy")


# ---------------------------------------------------------------------- fuzzing
def _assert_loads_or_names_the_file(path: Path) -> None:
    t0 = time.perf_counter()
    try:
        if path.suffix == ".npz":
            HeightMap.load(path)
        else:
            cloud = load_cloud(path)
            assert np.all(np.abs(cloud.points_world_m) <= 1000.0)
    except InputFileError as exc:
        assert str(exc).startswith(f"{path}: "), str(exc)
    assert time.perf_counter() - t0 < 2.0


PCD_WORDS = st.sampled_from(
    ["VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "POINTS", "VIEWPOINT",
     "x", "y", "z", "F", "U", "I", "4", "8", "1", "0", "-1", "20", "12", "3", "99999999999",
     "0.7", "nan", "inf", "1e300", "#", "\n", " "]
)  # fmt: skip
PLY_WORDS = st.sampled_from(
    ["element", "vertex", "face", "property", "list", "float", "double", "uchar", "int",
     "x", "y", "z", "comment", "obj_info", "format", "ascii", "binary_little_endian", "1.0",
     "20", "12", "0", "-1", "99999999999", "omnijump viewpoint_world_m", "\n", " "]
)  # fmt: skip
BODIES = st.one_of(
    st.binary(max_size=300),
    st.lists(
        st.sampled_from(["1 2 3", "0 0 0", "nan nan nan", "1e300 0 0", "inf 1 1", "1 2", "a b c"]),
        max_size=30,
    ).map(lambda rows: "\n".join(rows).encode()),
)


@settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(PCD_WORDS, max_size=60).map(" ".join), st.sampled_from(["ascii", "binary"]),
       BODIES)  # fmt: skip
def test_fuzz_pcd_headers(tmp_path: Path, head: str, kind: str, body: bytes) -> None:
    path = tmp_path / "fuzz.pcd"
    path.write_bytes(f"{head}\nDATA {kind}\n".encode() + body)
    _assert_loads_or_names_the_file(path)


@settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(PLY_WORDS, max_size=60).map(" ".join), BODIES)
def test_fuzz_ply_headers(tmp_path: Path, head: str, body: bytes) -> None:
    path = tmp_path / "fuzz.ply"
    path.write_bytes(f"ply\n{head}\nend_header\n".encode() + body)
    _assert_loads_or_names_the_file(path)


SHAPES = st.lists(st.integers(-1, 10**12), max_size=3).map(tuple)
DESCRS = st.sampled_from(["<f8", ">f4", "<i4", "|u1", "|b1", "<c16", "|O", "<U3", "|V8", "<f2"])


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(SHAPES, DESCRS, st.booleans(), st.binary(max_size=400))
def test_fuzz_npy_clouds(
    tmp_path: Path, shape: tuple[int, ...], descr: str, fortran: bool, body: bytes
) -> None:
    path = tmp_path / "fuzz.npy"
    head = io.BytesIO()
    try:
        np.lib.format.write_array_header_1_0(
            head, {"descr": descr, "fortran_order": fortran, "shape": shape}
        )
    except ValueError:
        return
    path.write_bytes(b"\x93NUMPY\x01\x00" + head.getvalue()[8:] + body)
    _assert_loads_or_names_the_file(path)


NPZ_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**63), 2**63 - 1),
    st.lists(st.floats(-1e308, 1e308), max_size=4),
    st.sampled_from(["a", b"b", True]),
    st.tuples(st.integers(0, 30), st.integers(0, 30), st.floats(-2e3, 2e3)).map(
        lambda t: np.full((t[0], t[1]), t[2])
    ),
    st.tuples(st.integers(0, 30), st.integers(0, 30)).map(lambda t: np.ones(t, bool)),
)


@settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.dictionaries(
        st.sampled_from(["heights_m", "resolution_m", "origin_m", "observed", "extra"]),
        NPZ_VALUES,
        max_size=5,
    )
)
def test_fuzz_height_map_files(tmp_path: Path, arrays: dict[str, object]) -> None:
    path = _npz(tmp_path / "fuzz.npz", **arrays)
    _assert_loads_or_names_the_file(path)


@settings(
    max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.sampled_from(["heights_m.npy", "origin_m.npy", "x"]), SHAPES, DESCRS, st.binary(max_size=200)
)
def test_fuzz_height_map_members(
    tmp_path: Path, name: str, shape: tuple[int, ...], descr: str, body: bytes
) -> None:
    head = io.BytesIO()
    try:
        np.lib.format.write_array_header_1_0(
            head, {"descr": descr, "fortran_order": False, "shape": shape}
        )
    except ValueError:
        return
    member = b"\x93NUMPY\x01\x00" + head.getvalue()[8:] + body
    path = _npz_with_member(tmp_path / "fuzz.npz", name, member)
    _assert_loads_or_names_the_file(path)
