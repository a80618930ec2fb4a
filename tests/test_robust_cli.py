"""``omnijump jump select``, ``classifier field`` and ``bench pia`` as a user runs them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from tests.test_cli import assert_user_error, run_cli

SCENES = Path(__file__).resolve().parents[1] / "scenes"
LATERAL = str(SCENES / "lateral-jump.yaml")


def corridor_edge() -> str:
    result = run_cli("terrain", "segment", LATERAL, "--json")
    edges = json.loads(result.stdout.strip().splitlines()[-1])["edges"]
    k = next(
        i for i, e in enumerate(edges)
        if e["to_surface"] is not None and e["height_diff_m"] > 0 and e["normal"][1] > 0.99
    )  # fmt: skip
    return str(k)


@pytest.fixture(scope="module")
def edge() -> str:
    return corridor_edge()


def test_jump_select_finds_the_lateral_jump_and_draws_it(edge: str, tmp_path: Path) -> None:
    out = tmp_path / "slices.png"
    result = run_cli(
        "jump", "select", LATERAL, "--edge", edge, "--crossing", "1.1,0.14", "--out", str(out),
        "--json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    last = json.loads(result.stdout.strip().splitlines()[-1])
    assert {"params", "gamma_sigma", "empty"} <= set(last)
    assert last["empty"] is False and last["gamma_sigma"] > 0
    assert abs(abs(last["params"]["psi_i_rad"]) - 1.5708) < 0.3  # side-on in the corridor
    assert out.stat().st_size > 10_000


def test_jump_select_sagittal_finds_nothing_in_the_corridor(edge: str) -> None:
    result = run_cli("jump", "select", LATERAL, "--edge", edge, "--method", "sagittal", "--json")
    assert result.returncode == 3, result.stderr
    last = json.loads(result.stdout.strip().splitlines()[-1])
    assert last["empty"] is True and last["params"] is None and last["gamma_sigma"] is None


@pytest.mark.parametrize(
    ("extra", "word"),
    [
        (["--edge", "99"], "--edge"),
        (["--edge", "5"], "--edge"),  # a wall
        (["--edge", "3", "--crossing", "1.1"], "--crossing"),
        (["--edge", "3", "--crossing", "1.1,0.9"], "crossing"),
        (["--edge", "3", "--out", "x.jpg"], "--out"),
        (["--edge", "3", "--margin-m", "-1"], "--margin-m: expected"),
        (["--edge", "3", "--landing-slide-m", "0.05"], "unrecognized arguments: --landing-slide-m"),
        (["--edge", "3", "--tolerance-sigma", "0"], "--tolerance-sigma: expected"),
    ],
)
def test_jump_select_user_errors(extra: list[str], word: str) -> None:
    assert_user_error(run_cli("jump", "select", LATERAL, *extra), word)


def test_jump_select_missing_files(tmp_path: Path) -> None:
    assert_user_error(run_cli("jump", "select", str(tmp_path / "none.yaml"), "--edge", "0"))
    assert_user_error(
        run_cli("jump", "select", LATERAL, "--edge", "3", "--field", str(tmp_path / "f.npz")),
        "not found",
    )


def test_classifier_field_user_errors(tmp_path: Path) -> None:
    assert_user_error(run_cli("classifier", "field", "--out", str(tmp_path / "f.txt")), "--out")
    assert_user_error(
        run_cli("classifier", "field", "--out", str(tmp_path / "f.npz"), "--sigma-d-m", "0"),
        "--sigma-d-m: expected",
    )


@pytest.mark.slow
def test_classifier_field_rebuilds_the_shipped_field(tmp_path: Path) -> None:
    import numpy as np

    from omnijump.robust import FeasibleField

    out = tmp_path / "field.npz"
    result = run_cli("classifier", "field", "--out", str(out), "--json")
    assert result.returncode == 0, result.stderr
    np.testing.assert_array_equal(FeasibleField.load(out).sdf_q, FeasibleField.load().sdf_q)


def test_bench_pia_json() -> None:
    result = run_cli("bench", "pia", "--trials", "1", "--repeats", "1", "--json")
    assert result.returncode == 0, result.stderr
    last = json.loads(result.stdout.strip().splitlines()[-1])
    assert {"pia_time_median_s", "max_gap_sigma", "trials"} <= set(last)
    assert last["trials"] == 1
    assert last["max_gap_sigma"] <= last["tolerance_sigma"] + 1e-9
    assert_user_error(run_cli("bench", "pia", "--trials", "0"), "--trials")
