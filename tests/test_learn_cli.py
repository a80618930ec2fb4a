"""``omnijump classifier``, ``warmstart`` and ``bench jfc`` as a user runs them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from tests.test_cli import assert_user_error, run_cli
from tests.test_learn import synthetic

from omnijump.dataset import DATASET_MAX_ITER
from omnijump.jump.params import PARAM_NAMES
from omnijump.learn.jfc import JFC, data_sha256, load_labelled
from omnijump.learn.modelfile import SHIPPED_FILES, shipped_path
from omnijump.learn.warmstart import WarmStartModel


def write_rows(path: Path, n: int, seed: int) -> Path:
    x, y = synthetic(n, seed)
    table = pa.table({**{name: x[:, i] for i, name in enumerate(PARAM_NAMES)}, "label": y})
    table = table.replace_schema_metadata({b"seed": json.dumps(seed).encode()})
    pq.write_table(table, path)
    return path


@pytest.fixture(scope="module")
def model_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    root = tmp_path_factory.mktemp("jfc")
    train = write_rows(root / "train.parquet", 500, 0)
    test = write_rows(root / "test.parquet", 400, 1)
    model = root / "jfc.npz"
    result = run_cli(
        "classifier", "train", str(train), "--out", str(model), "--c-grid", "10,100",
        "--gamma-grid", "0.3,1", "--stance", "learned", "--json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["rows"] == 500 and summary["holdout"]["samples"] == 100
    assert "best C=" in result.stdout and "holdout" in result.stdout
    assert "coarse: best" in result.stdout and summary["calibration"]["method"] == "platt"
    return model, train, test


def test_predict_last_line(model_file: tuple[Path, Path, Path]) -> None:
    model, _, _ = model_file
    args = ("--h-obs", "0.05", "--d-i", "0.35", "--psi-i", "0.1", "--d-f", "0.35", "--psi-f", "0")
    result = run_cli("classifier", "predict", *args, "--model", str(model), "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert out["feasible"] is True and out["decision"] > out["threshold"]
    assert 0.5 < out["probability"] <= 1.0 and "P(feasible)" in result.stdout
    high = ("--h-obs", "0.29", "--d-i", "0.35", "--psi-i", "1.9", "--d-f", "0.35", "--psi-f", "2")
    out = json.loads(
        run_cli("classifier", "predict", *high, "--model", str(model), "--json")
        .stdout.strip()
        .splitlines()[-1]
    )
    assert out["feasible"] is False and out["probability"] < 0.5


def test_report_and_bench(model_file: tuple[Path, Path, Path], tmp_path: Path) -> None:
    model, train, test = model_file
    result = run_cli(
        "classifier", "report", "--out", str(tmp_path / "rep"), "--model", str(model),
        "--train-data", str(train), "--test-data", str(test), "--json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    for name in ("slices.png", "roc.png", "metrics.json", "report.md"):
        assert (tmp_path / "rep" / name).stat().st_size > 0
    assert summary["mirror_gap_max"] == 0.0
    assert summary["test"]["samples"] == 400
    bench = run_cli("bench", "jfc", "--model", str(model), "--test-data", str(test), "--json")
    assert bench.returncode == 0, bench.stderr
    last = json.loads(bench.stdout.strip().splitlines()[-1])
    for key in ("balanced_accuracy", "false_feasible_rate", "query_us_per_point", "test_samples"):
        assert key in last
    assert last["test_samples"] == 400 and last["test_seed"] == 1
    assert last["balanced_accuracy"] > 0.8
    # The threshold read off the test set is at least as good as the model's at its target.
    best = last["best_threshold_at_target"]
    assert best["false_feasible_rate"] <= 0.03
    cal = last["calibration"]
    assert cal["brier"] < cal["brier_base_rate"]  # calibrated probabilities beat the base rate
    assert sum(b["samples"] for b in cal["bins"]) == 400
    assert set(last["by_direction"]) <= {"up", "down"} and "calibrated P(feasible)" in bench.stdout
    lo, hi = last["balanced_accuracy_interval_95"]
    assert lo < last["balanced_accuracy"] < hi and hi - lo < 0.2
    lo, hi = last["false_feasible_rate_interval_95"]
    assert lo <= last["false_feasible_rate"] <= hi


def test_bench_pools_test_sets_and_refuses_the_training_seed(
    model_file: tuple[Path, Path, Path], tmp_path: Path
) -> None:
    model, train, test = model_file
    other = write_rows(tmp_path / "seed2.parquet", 300, 2)
    bench = run_cli(
        "bench", "jfc", "--model", str(model), "--test-data", str(test), str(other), "--json"
    )
    assert bench.returncode == 0, bench.stderr
    last = json.loads(bench.stdout.strip().splitlines()[-1])
    assert last["test_samples"] == 700 and last["test_seeds"] == [1, 2]
    per_set = last["by_test_set"]
    assert [t["samples"] for t in per_set] == [400, 300]
    # The pooled confusion counts are the sum of the sets' own.
    for key in ("true_feasible", "false_feasible", "true_infeasible", "false_infeasible"):
        assert last[key] == sum(t[key] for t in per_set)
    assert "seed 2 alone (300 samples)" in bench.stdout
    # The report measures on the same pooled rows, and refuses the same.
    rep = run_cli(
        "classifier", "report", "--out", str(tmp_path / "rep"), "--model", str(model),
        "--train-data", str(train), "--test-data", str(test), str(other), "--json",
    )  # fmt: skip
    assert rep.returncode == 0, rep.stderr
    summary = json.loads(rep.stdout.strip().splitlines()[-1])
    assert summary["test"]["samples"] == 700 and summary["test_seeds"] == [1, 2]
    assert summary["test"]["false_feasible"] == last["false_feasible"]
    assert "fresh rows (seeds 1, 2)" in (tmp_path / "rep" / "report.md").read_text()
    bad = ("--out", str(tmp_path / "r2"), "--train-data", str(train), "--test-data", str(train))
    assert_user_error(
        run_cli("classifier", "report", "--model", str(model), *bad), "--test-data", "another seed"
    )
    # Rows of the training seed are not fresh; one seed twice counts rows twice.
    assert_user_error(
        run_cli("bench", "jfc", "--model", str(model), "--test-data", str(train)),
        "--test-data",
        "another seed",
    )
    assert_user_error(
        run_cli("bench", "jfc", "--model", str(model), "--test-data", str(test), str(test)),
        "different seeds",
    )


def test_user_errors(model_file: tuple[Path, Path, Path], tmp_path: Path) -> None:
    model, train, _ = model_file
    args = ("--h-obs", "0.1", "--d-i", "0.3", "--psi-i", "0", "--d-f", "0.3", "--psi-f", "0")
    assert_user_error(
        run_cli("classifier", "train", str(train), "--out", str(tmp_path / "m.pkl")), ".npz"
    )
    assert_user_error(
        run_cli("classifier", "train", str(tmp_path / "none"), "--out", str(tmp_path / "m.npz")),
        "dataset",
    )
    assert_user_error(
        run_cli("classifier", "predict", *args, "--model", str(tmp_path / "no.npz")), "not found"
    )
    assert_user_error(run_cli("classifier", "predict", "--h-obs", "x"), "--h-obs")
    assert_user_error(
        run_cli("classifier", "report", "--out", str(tmp_path / "r"), "--centre", "1,2"),
        "--centre",
    )
    assert_user_error(
        run_cli("classifier", "train", str(train), "--out", str(model), "--c-grid", "-1"),
        "--c-grid",
    )
    assert_user_error(
        run_cli("classifier", "train", str(train), "--out", str(model), "--centres", "-5"),
        "--centres",
    )
    # Synthetic labels ignore the take-off stance: the exact check (the default) refuses them.
    assert_user_error(
        run_cli("classifier", "train", str(train), "--out", str(tmp_path / "s.npz")),
        "stance check",
        "feasible rows refused",
    )


def test_shipped_models_load_and_match_the_shipped_rows() -> None:
    for name in SHIPPED_FILES:
        assert shipped_path(name).is_file(), name
    jfc = JFC.load()
    x, y, info = load_labelled(shipped_path("train_rows"))
    assert jfc.metadata["data_sha256"] == data_sha256(x, y)
    # Dataset v2: the widened space (jumps down), the dataset's optimiser settings, and
    # the exact stance check; the fresh test rows from another seed, the same code.
    assert info["seed"] == 0 and info["optimiser"]["max_iter"] == DATASET_MAX_ITER
    assert info["param_ranges"]["h_obs_m"] == [-0.3, 0.3] and len(x) >= 12_000
    assert jfc.stance is not None and jfc.param_ranges["h_obs_m"] == (-0.3, 0.3)
    for name, seed in (("test_rows", 1), ("test_rows_seed2", 2), ("test_rows_seed3", 3)):
        test_x, _, test_info = load_labelled(shipped_path(name))
        assert test_info["seed"] == seed and len(test_x) >= 1000
        assert test_info["pipeline_sha256"] == info["pipeline_sha256"]
    warm = WarmStartModel.load()
    assert warm.predict(x[:3]).shape == (3, warm.n_decision)
    assert np.all(np.isfinite(warm.predict(x[:3])))


def test_shipped_classifier_answers_from_the_command_line() -> None:
    args = ("--h-obs", "0.1", "--d-i", "0.3", "--psi-i", "0", "--d-f", "0.3", "--psi-f", "0")
    result = run_cli("classifier", "predict", *args, "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert isinstance(out["feasible"], bool) and isinstance(out["decision"], float)


def test_learned_warm_start_solves_the_references_in_fewer_iterations() -> None:
    result = run_cli("bench", "to", "--samples", "0", "--warm-start", "learned", "--json")
    assert result.returncode == 0, result.stderr
    r = json.loads(result.stdout.strip().splitlines()[-1])
    assert r["warm_start"] == "learned"
    warm = r["warm"]
    assert warm["optimal_fraction"] == 1.0 and r["optimal_fraction"] == 1.0
    assert warm["iterations_median"] < r["iterations_median"]
    assert "learned warm start (same jumps)" in result.stdout


def test_jump_command_takes_the_learned_warm_start() -> None:
    args = ("--h-obs", "0.15", "--d-i", "0.30", "--psi-i", "0", "--d-f", "0.25", "--psi-f", "0")
    result = run_cli("jump", *args, "--warm-start", "learned", "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["status"] == "optimal" and summary["warm_start"] == "learned"
    assert "learned start" in result.stdout
