"""Hostile and careless model and trajectory files: one clear error naming the file, never a
traceback, a pickle or an unbounded allocation (issue 19, items 7 to 9).

The shipped models are copied to a temporary folder and cut, flipped and edited; a small
trajectory is made without solving (the loader checks the file, not the physics).
"""

from __future__ import annotations

import io
import json
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from omnijump.errors import InputFileError, InvalidInputError, ModelFileError
from omnijump.files import NpzError, read_npz
from omnijump.jump import JumpParams, JumpTrajectory, SolveInfo, TrajectoryFileError
from omnijump.jump.terrain import SigmoidTerrain
from omnijump.learn.jfc import JFC
from omnijump.learn.modelfile import shipped_path
from omnijump.learn.warmstart import WarmStartModel
from omnijump.robust.physical import FeasibleField

LOADERS: dict[str, Callable[[Path], Any]] = {
    "jfc": JFC.load,
    "warmstart": WarmStartModel.load,
    "jfc_field": FeasibleField.load,
    "trajectory": JumpTrajectory.load,
}
# What each loader may raise: its own file error and nothing else.
ERRORS: dict[str, type[Exception]] = {
    "jfc": ModelFileError,
    "warmstart": ModelFileError,
    "jfc_field": ModelFileError,
    "trajectory": TrajectoryFileError,
}
META = {"trajectory": "meta"}  # the metadata entry's name (models: metadata_json)
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))


def small_trajectory(n: int = 12) -> JumpTrajectory:
    return JumpTrajectory(
        params=JumpParams(0.2, 0.3, 0.0, 0.25, 0.0),
        terrain=SigmoidTerrain.canonical(0.2),
        mu=0.6,
        info=SolveInfo("ipopt", "optimal", "", 10, 0.5, 1.0, 3.0),
        t_s=np.linspace(0.0, 0.6, n),
        phase=(np.arange(n) >= n // 2).astype(np.int8),
        com_pos_m=np.full((n, 3), 0.1),
        com_vel_mps=np.full((n, 3), 0.2),
        ang_mom=np.full((n, 3), 0.3),
        foot_pos_m=np.full((n, 4, 3), 0.4),
        grf_n=np.full((n, 4, 3), 0.5),
        joint_torque_nm=np.full((n, 12), 0.6),
        q=np.full((n, 18), 0.7),
        v=np.full((n, 18), 0.8),
        qpos=np.full((n, 19), 0.9),
        qvel=np.full((n, 18), 1.0),
        flight_time_s=0.3,
        solution_x=np.arange(30.0),
    )


@pytest.fixture(scope="module")
def originals(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Copies of the shipped files (never the package's own) and a small trajectory."""
    folder = tmp_path_factory.mktemp("originals")
    files = {
        n: Path(shutil.copy(shipped_path(n), folder / f"{n}.npz"))
        for n in LOADERS
        if n != "trajectory"
    }
    files["trajectory"] = small_trajectory().save(folder / "trajectory.npz")
    return files


def arrays_of(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def only_its_error(kind: str, data: bytes, folder: Path) -> Exception | None:
    """Load ``data`` as a ``kind`` file: it loads (None) or raises that kind's error,
    whose message names the file."""
    path = folder / f"fuzzed_{kind}.npz"
    path.write_bytes(data)
    try:
        LOADERS[kind](path)
    except ERRORS[kind] as exc:
        assert str(path) in str(exc)
        return exc
    return None


def test_the_originals_load_unchanged(originals: dict[str, Path]) -> None:
    for kind, path in originals.items():
        LOADERS[kind](path)
    back = JumpTrajectory.load(originals["trajectory"])
    want = small_trajectory()
    assert back.params == want.params and back.info == want.info and back.mu == want.mu
    for name in ("t_s", "phase", "q", "qpos", "foot_pos_m", "solution_x"):
        np.testing.assert_array_equal(getattr(back, name), getattr(want, name))
    assert back.solution_lam_x is None


@FUZZ
@given(kind=st.sampled_from(sorted(LOADERS)), share=st.floats(0.0, 1.0, exclude_max=True))
def test_a_truncated_file_is_refused(
    kind: str, share: float, originals: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
) -> None:
    data = originals[kind].read_bytes()
    cut = data[: int(share * len(data))]
    assert only_its_error(kind, cut, tmp_path_factory.getbasetemp()) is not None


@FUZZ
@given(
    kind=st.sampled_from(sorted(LOADERS)),
    flips=st.lists(
        st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(0, 255)), max_size=4
    ),
)
def test_flipped_bytes_are_refused_or_harmless(
    kind: str,
    flips: list[tuple[float, int]],
    originals: dict[str, Path],
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    data = bytearray(originals[kind].read_bytes())
    for share, byte in flips:
        data[int(share * len(data))] = byte
    only_its_error(kind, bytes(data), tmp_path_factory.getbasetemp())


@FUZZ
@given(kind=st.sampled_from(sorted(LOADERS)), junk=st.binary(max_size=600), zip_magic=st.booleans())
def test_random_bytes_are_refused(
    kind: str, junk: bytes, zip_magic: bool, tmp_path_factory: pytest.TempPathFactory
) -> None:
    data = (b"PK\x03\x04" if zip_magic else b"") + junk
    assert only_its_error(kind, data, tmp_path_factory.getbasetemp()) is not None


ODD_ARRAYS = st.sampled_from(
    [
        np.zeros(0),
        np.zeros((3, 0, 2)),
        np.full(7, np.nan),
        np.full((2, 2), np.inf),
        np.array(1.0),
        np.array("text"),
        np.array([True, False]),
        np.arange(6, dtype=np.int64).reshape(2, 3),
        np.zeros((1495, 2)),
        np.zeros(5, dtype=np.complex128),
    ]
)


@FUZZ
@given(
    kind=st.sampled_from(sorted(LOADERS)),
    pick=st.integers(0, 10**6),
    action=st.sampled_from(["drop", "replace", "nan", "extra", "reshape"]),
    odd=ODD_ARRAYS,
)
def test_missing_extra_misshaped_or_nan_arrays_are_refused_or_harmless(
    kind: str,
    pick: int,
    action: str,
    odd: np.ndarray,
    originals: dict[str, Path],
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    arrays = arrays_of(originals[kind])
    names = sorted(k for k in arrays if k != META.get(kind, "metadata_json"))
    name = names[pick % len(names)]
    if action == "drop":
        del arrays[name]
    elif action == "replace":
        arrays[name] = odd
    elif action == "nan" and arrays[name].dtype.kind == "f" and arrays[name].size:
        arrays[name] = arrays[name].astype(np.float64)
        arrays[name].flat[pick % arrays[name].size] = np.nan
    elif action == "extra":
        arrays[f"extra_{pick}"] = odd
    elif action == "reshape":
        arrays[name] = arrays[name].reshape(-1)[: max(arrays[name].size - 1, 0)]
    nan_made = action == "nan" and arrays[name].dtype.kind == "f" and arrays[name].size > 0
    err = only_its_error(kind, npz_bytes(arrays), tmp_path_factory.getbasetemp())
    # Every array a loader reads is needed, whole and finite; solution_x is optional and of
    # any length, and an unsolved jump's flight time is NaN.
    if action in ("drop", "reshape") and name != "solution_x":
        assert err is not None
    if nan_made and name != "flight_time_s":
        assert err is not None


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=8,
)


@FUZZ
@given(
    kind=st.sampled_from(sorted(LOADERS)),
    pick=st.integers(0, 10**6),
    value=JSON_VALUES,
    action=st.sampled_from(["set", "drop", "whole", "text"]),
)
def test_bad_metadata_is_refused_or_harmless(
    kind: str,
    pick: int,
    value: Any,
    action: str,
    originals: dict[str, Path],
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    arrays = arrays_of(originals[kind])
    key = META.get(kind, "metadata_json")
    meta = json.loads(str(arrays[key]))
    field = sorted(meta)[pick % len(meta)]
    if action == "set":
        meta[field] = value
    elif action == "drop":
        del meta[field]
    elif action == "whole":
        meta = value
    text = "{not json" + str(value) if action == "text" else json.dumps(meta)
    arrays[key] = np.array(text)
    only_its_error(kind, npz_bytes(arrays), tmp_path_factory.getbasetemp())


def test_deeply_nested_metadata_is_refused(originals: dict[str, Path], tmp_path: Path) -> None:
    for kind in LOADERS:
        arrays = arrays_of(originals[kind])
        arrays[META.get(kind, "metadata_json")] = np.array("[" * 100_000 + "]" * 100_000)
        assert only_its_error(kind, npz_bytes(arrays), tmp_path) is not None


def npy_member(header_shape: tuple[int, ...], data: bytes, dtype: str = "<f8") -> bytes:
    """A .npy member whose header claims ``header_shape`` whatever data follows."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": dtype, "fortran_order": False, "shape": header_shape}
    )
    return buf.getvalue() + data


def test_an_array_larger_than_its_data_is_refused_before_it_is_allocated(tmp_path: Path) -> None:
    path = tmp_path / "liar.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("metadata_json.npy", npy_member((), "{}".encode("utf-32-le"), "<U2"))
        z.writestr("support_vectors.npy", npy_member((10**12, 6), b"\0" * 64))
    with pytest.raises(NpzError, match=r"needs 48000000000000 bytes, 64 follow"):
        read_npz(path)
    with pytest.raises(ModelFileError, match=r"liar\.npz: not a readable"):
        JFC.load(path)


def test_a_zip_bomb_is_refused_by_its_declared_size(tmp_path: Path) -> None:
    path = tmp_path / "bomb.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("a.npy", npy_member((2**21,), b"\0" * 2**24))  # 16 MB of zeros
    assert path.stat().st_size < 2**16
    with pytest.raises(NpzError, match="bytes unpacked, at most 8388608"):
        read_npz(path, max_bytes=2**23)  # the default is 256 MB, 40 times the largest model
    assert read_npz(path)["a"].shape == (2**21,)


def test_an_object_array_is_refused_and_nothing_is_unpickled(tmp_path: Path) -> None:
    path = tmp_path / "pickle.npz"
    np.savez(path, metadata_json=np.array("{}"), evil=np.array([{"a": 1}], dtype=object))
    with pytest.raises(NpzError, match=r"dtype \|O"):
        read_npz(path)
    with pytest.raises(TrajectoryFileError, match=r"pickle\.npz: file"):
        JumpTrajectory.load(path)


def test_a_member_that_is_no_array_or_a_corrupt_one_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "odd.npz"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("readme.txt", "hello")
    with pytest.raises(NpzError, match=r"not a \.npy array"):
        read_npz(path)
    good = tmp_path / "good.npz"
    np.savez(good, a=np.arange(1000.0))  # stored, not deflated: a flipped byte is data
    data = bytearray(good.read_bytes())
    data[len(data) // 2] ^= 0xFF
    good.write_bytes(bytes(data))
    with pytest.raises(NpzError, match="CRC"):
        read_npz(good)


def test_inconsistent_classifier_arrays_are_named_with_their_shapes(
    originals: dict[str, Path], tmp_path: Path
) -> None:
    arrays = arrays_of(originals["jfc"])
    arrays["support_vectors"] = arrays["support_vectors"][:, :2]
    path = tmp_path / "narrow.npz"
    path.write_bytes(npz_bytes(arrays))
    with pytest.raises(ModelFileError) as info:
        JFC.load(path)
    message = str(info.value)
    assert str(path) in message
    m = JFC.load(shipped_path("jfc")).n_support
    assert f"support_vectors ({m}, 2)" in message and f"dual_coef ({m},)" in message
    assert "scaler_mean (6,)" in message and "support_vectors (m, 6)" in message
    model = JFC.load(originals["jfc"])
    with pytest.raises(InvalidInputError, match="scaler_scale"):
        JFC(
            model.support_vectors, model.dual_coef, model.intercept, model.gamma,
            model.scaler_mean, np.zeros(6), model.threshold, "mirror", {},
        )  # fmt: skip


def test_inconsistent_warm_start_arrays_are_named_with_their_shapes(
    originals: dict[str, Path], tmp_path: Path
) -> None:
    arrays = arrays_of(originals["warmstart"])
    arrays["w1"] = arrays["w1"][:100]
    path = tmp_path / "chain.npz"
    path.write_bytes(npz_bytes(arrays))
    with pytest.raises(ModelFileError, match=r"chain.npz: warm-start arrays: .*\(100, 128\)"):
        WarmStartModel.load(path)


def test_the_field_refuses_a_half_of_the_wrong_shape(
    originals: dict[str, Path], tmp_path: Path
) -> None:
    arrays = arrays_of(originals["jfc_field"])
    arrays["sdf_q"] = arrays["sdf_q"].reshape(-1)  # once: an IndexError while unfolding
    path = tmp_path / "flat.npz"
    path.write_bytes(npz_bytes(arrays))
    with pytest.raises(ModelFileError, match=r"flat.npz: sdf_q is \|i1 \(\d+,\), expected int8"):
        FeasibleField.load(path)


@pytest.mark.parametrize(
    ("name", "value", "words"),
    [
        ("q", np.zeros((12, 17)), ("q:", "shape (12, 18)", "(12, 17)")),
        ("qpos", np.zeros((11, 19)), ("qpos:", "(12, 19)")),
        ("grf_n", np.full((12, 4, 3), np.nan), ("grf_n:", "finite")),
        ("t_s", np.zeros(12), ("t_s:", "increasing")),
        ("phase", np.array([1] * 12, dtype=np.int8), ("phase:", "0 on the ground")),
        ("phase", np.full(12, 0.5), ("phase:",)),
        ("params", np.array([1e308, 0.3, 0, 0.25, 0]), ("h_obs_m:", "documented")),
        ("params", np.zeros(4), ("params:", "(5,)")),
        ("flight_time_s", np.array(np.inf), ("flight_time_s:", "finite")),
        ("solution_x", np.zeros((2, 2)), ("solution_x:", "(n,)")),
    ],
)
def test_a_trajectory_with_a_bad_array_names_it(
    name: str, value: np.ndarray, words: tuple[str, ...], originals: dict[str, Path], tmp_path: Path
) -> None:
    arrays = arrays_of(originals["trajectory"])
    arrays[name] = value
    path = tmp_path / "bad.npz"
    path.write_bytes(npz_bytes(arrays))
    with pytest.raises(TrajectoryFileError) as info:
        JumpTrajectory.load(path)
    assert isinstance(info.value, InputFileError)
    assert str(info.value).startswith(f"{path}: ")
    for word in words:
        assert word in str(info.value)


def test_an_unsolved_trajectory_round_trips(tmp_path: Path) -> None:
    failed = JumpTrajectory.failed(
        JumpParams(0.2, 0.3, 0.0, 0.25, 0.0), SigmoidTerrain.canonical(0.2), 0.6, "infeasible",
        "no solution", 1.0,
    )  # fmt: skip
    back = JumpTrajectory.load(failed.save(tmp_path / "failed.npz"))
    assert back.n_knots == 0 and back.status == "infeasible" and np.isnan(back.flight_time_s)
