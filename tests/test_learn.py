"""The JFC, the warm-start model and their pickle-free files (synthetic data: fast)."""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from omnijump.errors import InvalidInputError, ModelFileError
from omnijump.jump.params import PARAM_NAMES, PARAM_RANGES
from omnijump.learn.jfc import (
    DEFAULT_MAX_FALSE_FEASIBLE,
    JFC,
    STANCE_REJECTED,
    conservative_threshold,
    evaluate,
    features,
    in_ranges,
    metrics,
    mirror_params,
    train_jfc,
)
from omnijump.learn.modelfile import load_model_file, robot_sha256, save_model_file
from omnijump.learn.stance import StanceCheck
from omnijump.learn.warmstart import WarmStartModel, train_warmstart

LO = np.array([PARAM_RANGES[n][0] for n in PARAM_NAMES])
HI = np.array([PARAM_RANGES[n][1] for n in PARAM_NAMES])


def synthetic(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A mirror-symmetric feasible set: low steps, moderate yaws, not too far."""
    x = np.random.default_rng(seed).uniform(LO, HI, size=(n, 5))
    h, d_i, psi_i, d_f, psi_f = x.T
    score = 1.0 - h / 0.22 - (psi_i**2 + psi_f**2) / 3.0 - (d_i + d_f - 0.7) ** 2 / 0.1
    return x, score > 0


@pytest.fixture(scope="module")
def trained() -> tuple[JFC, object]:
    x, y = synthetic(700)
    report = train_jfc(x, y, c_grid=(10.0, 100.0), gamma_grid=(0.3, 1.0), folds=3)
    return report.model, report


def test_mirror_features_are_invariant_and_separate_non_mirror_pairs() -> None:
    x, _ = synthetic(50)
    np.testing.assert_array_equal(features(x), features(mirror_params(x)))
    flipped_one = x.copy()
    flipped_one[:, 2] *= -1.0  # only psi_i: not a mirror image unless a yaw is 0
    assert np.all(np.any(features(flipped_one) != features(x), axis=1))
    with pytest.raises(InvalidInputError, match="features"):
        features(x, "polar")
    with pytest.raises(InvalidInputError, match="params"):
        features(x[:, :4])


def test_training_learns_the_set_and_holds_out(trained: tuple[JFC, object]) -> None:
    model, report = trained
    hold = report.holdout_metrics  # type: ignore[attr-defined]
    assert hold.samples == 140
    assert hold.balanced_accuracy > 0.85
    fresh_x, fresh_y = synthetic(2000, seed=7)
    m = evaluate(model, fresh_x, fresh_y)
    assert m.balanced_accuracy > 0.85
    assert m.false_feasible_rate < 0.08
    assert model.metadata["robot_mjcf_sha256"] == robot_sha256()
    assert set(report.coarse_scores) == {  # type: ignore[attr-defined]
        "C=10,gamma=0.3",
        "C=10,gamma=1",
        "C=100,gamma=0.3",
        "C=100,gamma=1",
    }
    # The refinement: the 3 x 3 neighbourhood of the coarse best, which it contains.
    fine = report.cv_scores  # type: ignore[attr-defined]
    assert len(fine) == 9 and max(report.coarse_scores, key=report.coarse_scores.get) in fine  # type: ignore[attr-defined]
    assert f"C={model.metadata['C']:g},gamma={model.gamma:g}" in fine


def test_calibrated_probability_is_monotone_and_honest(trained: tuple[JFC, object]) -> None:
    model = trained[0]
    cal = model.metadata["calibration"]
    assert cal["method"] == "platt" and cal["a"] < 0  # higher decision, likelier feasible
    x, y = synthetic(3000, seed=11)
    p = model.probability(x)
    assert np.all((p >= 0) & (p <= 1))
    order = np.argsort(model.decision(x))
    assert np.all(np.diff(p[order][in_ranges(x[order], model.param_ranges)]) >= -1e-12)
    # Honest on fresh rows: in bins of predicted probability, the feasible share is near.
    for lo, hi in ((0.0, 0.2), (0.8, 1.0)):
        inside = (p >= lo) & (p < hi)
        assert inside.sum() > 100 and lo - 0.1 <= y[inside].mean() <= hi + 0.1
    brier = float(np.mean((p - y) ** 2))
    assert brier < 0.1 and brier < float(np.mean((y.mean() - y) ** 2))  # beats the base rate
    bare = dataclasses.replace(model, metadata={})
    with pytest.raises(InvalidInputError, match="calibration"):
        bare.probability(x[:2])


def test_numpy_decision_equals_sklearn() -> None:
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    x, y = synthetic(400, seed=3)
    scaler = StandardScaler().fit(features(x))
    svc = SVC(kernel="rbf", C=30.0, gamma=0.7, class_weight="balanced")
    svc.fit(scaler.transform(features(x)), y)
    model = JFC.from_svc(svc, scaler, 0.0, "mirror", {})
    q, _ = synthetic(5000, seed=4)  # more than one block of the kernel matrix
    expected = svc.decision_function(scaler.transform(features(q)))
    np.testing.assert_allclose(model.decision(q), expected, rtol=1e-10, atol=1e-10)
    # The fast single-precision kernel that feasible() uses stays within 1e-4.
    np.testing.assert_allclose(model.decision(q, "float32"), expected, atol=1e-4)
    np.testing.assert_array_equal(model.feasible(q), expected >= 0)
    with pytest.raises(InvalidInputError, match="precision"):
        model.decision(q, "float16")


def test_classifier_respects_mirror_symmetry(trained: tuple[JFC, object]) -> None:
    model, _ = trained
    x, _ = synthetic(500, seed=9)
    np.testing.assert_array_equal(model.decision(x), model.decision(mirror_params(x)))


def test_out_of_range_is_never_feasible(trained: tuple[JFC, object]) -> None:
    model, _ = trained
    inside = np.array([[0.05, 0.35, 0.0, 0.35, 0.0]])
    assert model.feasible(inside)[0]
    outside = inside.copy()
    outside[0, 0] = -0.45  # a drop deeper than the documented space (h_obs -0.30..0.30)
    assert not model.feasible(outside)[0]


def test_conservative_threshold_bounds_false_feasible() -> None:
    rng = np.random.default_rng(0)
    y = rng.random(1000) < 0.4
    dec = np.where(y, 1.0, -1.0) + rng.normal(0, 1.0, 1000)
    for target in (0.0, 0.01, 0.05, 0.2):
        t = conservative_threshold(dec, y, target)
        assert t >= 0.0
        m = metrics(dec, y, t)
        assert m.false_feasible_rate <= target + 1e-12
    loose = conservative_threshold(dec, y, 1.0)
    assert loose == 0.0  # never below the SVM's own boundary


def test_metrics_counts() -> None:
    y = np.array([True, True, False, False, False])
    dec = np.array([1.0, -1.0, 1.0, -1.0, -2.0])
    m = metrics(dec, y, 0.0)
    assert (m.true_feasible, m.false_infeasible, m.false_feasible, m.true_infeasible) == (
        1,
        1,
        1,
        2,
    )
    assert m.false_feasible_rate == pytest.approx(1 / 3)
    assert m.false_infeasible_rate == pytest.approx(0.5)
    assert m.balanced_accuracy == pytest.approx(1 - 0.5 * (1 / 3 + 0.5))
    assert m.feasible_but_failed_share == pytest.approx(0.5)


def test_the_threshold_is_set_on_the_rows_asked_for() -> None:
    # Rows chosen near the boundary among the training rows: the threshold is read off the
    # uniform draws' cross-validated decisions, the SVM fitted on every row.
    x, y = synthetic(600, seed=3)
    near = synthetic(3000, seed=4)
    score = np.abs(near[0][:, 0] / 0.22 - 0.5)  # a band of step heights about the boundary
    pick = np.argsort(score)[:300]
    xa, ya = np.vstack([x, near[0][pick]]), np.concatenate([y, near[1][pick]])
    uniform = np.arange(len(ya)) < len(y)
    grid = {"c_grid": (10.0,), "gamma_grid": (0.3,), "folds": 3, "seed": 0}
    by_all = train_jfc(xa, ya, **grid)
    by_uniform = train_jfc(xa, ya, threshold_rows=uniform, **grid)
    # Both fitted on every training row; only the scored rows differ (the search may so
    # choose another C or gamma).
    assert by_all.model.metadata["svm_rows"] == by_uniform.model.metadata["svm_rows"]
    assert by_uniform.model.metadata["svm_rows"] == by_uniform.model.metadata["train_rows"]
    n_tr = by_uniform.model.metadata["threshold_rows"]
    assert 0.7 * len(y) < n_tr < 0.9 * len(y)  # the uniform rows of the 80 % training split
    assert by_uniform.cv_metrics.samples == n_tr
    assert by_all.cv_metrics.samples == by_all.model.metadata["threshold_rows"] > n_tr
    assert by_uniform.cv_metrics.false_feasible_rate <= DEFAULT_MAX_FALSE_FEASIBLE + 1e-9
    with pytest.raises(InvalidInputError, match="threshold_rows"):
        train_jfc(xa, ya, threshold_rows=np.zeros(len(ya), dtype=bool), **grid)


def test_an_svm_with_many_support_vectors_is_refitted_on_fewer_centres(tmp_path: Path) -> None:
    x, y = synthetic(1500, seed=5)
    grid = {"c_grid": (30.0,), "gamma_grid": (0.5,), "folds": 3, "seed": 0}
    full = train_jfc(x, y, centres=None, **grid)
    n_sv = full.model.n_support
    assert n_sv > 100 and full.model.metadata["reduced_set"] is None
    # More centres than support vectors: the SVM as fitted.
    assert train_jfc(x, y, centres=n_sv, **grid).model.n_support == n_sv
    small = train_jfc(x, y, centres=100, **grid)
    model = small.model
    assert model.n_support == 100
    info = model.metadata["reduced_set"]
    assert info["svm_support_vectors"] == n_sv and info["centres"] == 100
    # The refit's error on the training rows is small beside the decisions it fits.
    assert 0.0 <= info["fit_error_median"] < 0.1 * np.median(np.abs(full.model.decision(x)))
    assert info["fit_error_median"] <= info["fit_error_p99"]
    # The refitted decision follows the SVM's: the same answer on nearly every fresh jump,
    # and about the same balanced accuracy on the held-out rows.
    q, truth = synthetic(4000, seed=6)
    ref = full.model.decision(q)
    assert np.mean((model.decision(q) >= 0) == (ref >= 0)) > 0.97
    assert full.holdout_metrics is not None and small.holdout_metrics is not None
    assert small.holdout_metrics.balanced_accuracy > full.holdout_metrics.balanced_accuracy - 0.03
    # The threshold is the refitted model's own, from its cross-validated decisions.
    assert small.cv_metrics.false_feasible_rate <= DEFAULT_MAX_FALSE_FEASIBLE + 1e-9
    assert evaluate(model, q, truth).balanced_accuracy > 0.9
    again = JFC.load(model.save(tmp_path / "small.npz"), check_robot=None)
    np.testing.assert_allclose(again.decision(q), model.decision(q), rtol=1e-12, atol=1e-12)
    with pytest.raises(InvalidInputError, match="centres"):
        train_jfc(x, y, centres=0, **grid)


def test_only_the_scored_rows_are_tested_the_others_always_train() -> None:
    from omnijump.learn.jfc import _folds

    y = np.arange(60) % 3 == 0
    scored = np.arange(60) < 45
    splits = _folds(y, scored, 3, seed=0)
    tested = np.concatenate([te for _, te in splits])
    np.testing.assert_array_equal(np.sort(tested), np.flatnonzero(scored))  # each once
    for train, test in splits:
        assert set(np.flatnonzero(~scored)) <= set(train) and not set(train) & set(test)
        assert len(train) + len(test) == 60 and 4 <= y[test].sum() <= 6  # stratified
    plain = _folds(y, np.ones(60, dtype=bool), 3, seed=0)
    assert all(len(tr) == 40 and len(te) == 20 for tr, te in plain)


def test_training_refuses_one_class_data() -> None:
    x, _ = synthetic(100)
    with pytest.raises(InvalidInputError, match="at least 10 of each class"):
        train_jfc(x, np.zeros(100, dtype=bool))


def test_model_file_round_trip_without_pickle(tmp_path: Path, trained: tuple[JFC, object]) -> None:
    model, _ = trained
    path = model.save(tmp_path / "jfc.npz")
    with zipfile.ZipFile(path) as z:  # plain .npy members and a JSON string, nothing else
        assert all(name.endswith(".npy") for name in z.namelist())
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["metadata_json"]))
    assert meta["format"] == "omnijump_jfc" and meta["kernel"] == "rbf"
    loaded = JFC.load(path)
    x, _ = synthetic(300, seed=5)
    np.testing.assert_array_equal(loaded.decision(x), model.decision(x))
    assert loaded.threshold == model.threshold


def test_model_file_for_another_robot_is_refused(tmp_path: Path) -> None:
    path = save_model_file(
        tmp_path / "m.npz", "omnijump_jfc", 1, {"a": np.zeros(3)}, {"robot_mjcf_sha256": "ab" * 32}
    )
    with pytest.raises(ModelFileError, match="trained for the robot MJCF with SHA-256 ababab"):
        load_model_file(path, "omnijump_jfc", 1, robot_sha256())
    assert load_model_file(path, "omnijump_jfc", 1, None).arrays["a"].shape == (3,)


def test_bad_model_files_give_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match="not found"):
        JFC.load(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ModelFileError, match="not a readable"):
        JFC.load(junk)
    other = save_model_file(
        tmp_path / "w.npz", "omnijump_warmstart", 1, {}, {"robot_mjcf_sha256": robot_sha256()}
    )
    with pytest.raises(ModelFileError, match="expected 'omnijump_jfc'"):
        JFC.load(other)
    with pytest.raises(TypeError, match="object array"):
        save_model_file(tmp_path / "o.npz", "k", 1, {"o": np.array([{}], dtype=object)}, {})
    with pytest.raises(ModelFileError, match=r"must end in \.npz"):
        save_model_file(tmp_path / "m.pkl", "k", 1, {}, {})


def test_warm_start_model_learns_and_round_trips(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    x = rng.uniform(LO, HI, size=(300, 5))
    basis = rng.normal(size=(5, 60))
    y = np.tanh(x @ basis) + 0.01 * rng.normal(size=(300, 60))
    y[:, :4] = 1.5  # entries fixed by bounds: no spread
    report = train_warmstart(x, y, n_takeoff=8, n_flight=8, components=20, hidden=(32,))
    assert report.validation_rmse < 0.5 * report.mean_guess_rmse
    model = report.model
    path = model.save(tmp_path / "ws.npz")
    loaded = WarmStartModel.load(path)
    np.testing.assert_allclose(loaded.predict(x[:7]), model.predict(x[:7]))
    np.testing.assert_allclose(loaded.predict(x[:7])[:, :4], 1.5)
    assert loaded.n_decision == 60


def test_warm_start_refuses_another_problem() -> None:
    from types import SimpleNamespace

    model = WarmStartModel(
        in_mean=np.zeros(5),
        in_scale=np.ones(5),
        weights=(np.zeros((5, 2)),),
        biases=(np.zeros(2),),
        pca_components=np.zeros((2, 10)),
        pca_mean=np.zeros(10),
        out_mean=np.zeros(10),
        out_scale=np.ones(10),
        metadata={"n_takeoff": 8, "n_flight": 8},
    )
    problem = SimpleNamespace(n_decision=997, config=SimpleNamespace(n_takeoff=8, n_flight=8))
    with pytest.raises(ModelFileError, match="10 entries"):
        model.check_problem(problem)


def test_boundary_rows_are_the_candidates_nearest_the_threshold(
    trained: tuple[JFC, object],
) -> None:
    from omnijump.learn.boundary import BOUNDARY_STREAM, boundary_params

    model = trained[0]
    ranges = {n: PARAM_RANGES[n] for n in PARAM_NAMES}
    rows, dec = boundary_params(model, 0, 1, 30, 16, ranges)
    again, _ = boundary_params(model, 0, 1, 30, 16, ranges)
    np.testing.assert_array_equal(rows, again)  # seeded: a resumed run chooses the same rows
    other, _ = boundary_params(model, 0, 2, 30, 16, ranges)
    assert not np.allclose(rows, other)  # another round, other draws
    lo = np.array([ranges[n][0] for n in PARAM_NAMES])
    hi = np.array([ranges[n][1] for n in PARAM_NAMES])
    assert np.all((rows >= lo) & (rows <= hi))
    for j in (0, 17):  # each row is the nearest of its own candidates, recomputed here
        rng = np.random.default_rng(np.random.SeedSequence([0, BOUNDARY_STREAM, 1, j]))
        cand = rng.uniform(lo, hi, size=(16, 5))
        gaps = np.abs(model.decision(cand) - model.threshold)
        np.testing.assert_array_equal(rows[j], cand[np.argmin(gaps)])
        assert abs(dec[j] - model.threshold) == pytest.approx(gaps.min())
    # Nearer the boundary than uniform rows are: what the extra rows are for.
    uniform = np.abs(model.decision(rng.uniform(lo, hi, size=(300, 5))) - model.threshold)
    assert np.median(np.abs(dec - model.threshold)) < 0.5 * np.median(uniform)


@pytest.fixture(scope="module")
def stance() -> StanceCheck:
    return StanceCheck.for_robot()


def test_the_stance_check_is_the_optimisers_precheck(stance: StanceCheck) -> None:
    """Exactly the jumps the optimiser refuses before solving (`JumpProblem._precheck`),
    over the whole space (jumps down and up, every yaw, the edge's neighbourhood)."""
    from omnijump.dataset import dataset_config
    from omnijump.jump import JumpParams, JumpProblem
    from omnijump.jump.terrain import SigmoidTerrain

    problem = JumpProblem(config=dataset_config())
    rng = np.random.default_rng(3)
    x = rng.uniform(LO, HI, size=(400, 5))
    x[:100, 1] = rng.uniform(0.1, 0.3, 100)  # near the edge, where the stance decides
    valid = stance.valid(x)
    for row, ok in zip(x, valid, strict=True):
        params = JumpParams.from_array(row)
        terrain = SigmoidTerrain.canonical(params.h_obs_m, dataset_config().terrain_gamma_per_m)
        refused = problem._precheck(params, terrain, problem.initial_state(params)[0])
        assert (refused is None) == ok, (row, refused)
    assert 0.1 < valid.mean() < 0.9  # both answers are exercised


def test_a_model_with_the_stance_check_never_passes_a_refused_stance(
    stance: StanceCheck, tmp_path: Path
) -> None:
    from omnijump.robust.physical import decision_grid, default_axes

    x, y = synthetic(800)
    ok = stance.valid(x)
    y = y & ok  # as the dataset labels them: a refused stance fails
    with pytest.raises(InvalidInputError, match="stance check"):
        train_jfc(x, y | ~ok, stance=stance, c_grid=(10.0,), gamma_grid=(1.0,), folds=3)
    report = train_jfc(x, y, stance=stance, c_grid=(10.0, 100.0), gamma_grid=(1.0,), folds=3)
    model = report.model
    assert model.metadata["svm_rows"] < model.metadata["train_rows"]
    fresh, fresh_y = synthetic(3000, seed=5)
    refused = ~stance.valid(fresh)
    assert refused.sum() > 100
    assert not model.feasible(fresh[refused]).any()
    assert np.all(model.probability(fresh[refused]) == 0.0)
    assert evaluate(model, fresh, fresh_y & ~refused).balanced_accuracy > 0.85
    loaded = JFC.load(model.save(tmp_path / "m.npz"), check_robot=None)
    assert loaded.stance is not None and loaded.metadata["stance_check"] == "exact"
    np.testing.assert_array_equal(loaded.decision(fresh), model.decision(fresh))
    # The kernel runs only on the stances the check accepts: there each row keeps the SVM's
    # own decision (the same model without the check), in its own place (to the rounding of
    # a product blocked otherwise).
    svm_only = dataclasses.replace(model, stance=None)
    for precision, tol in (("float64", 1e-12), ("float32", 1e-5)):
        both, alone = model.decision(fresh, precision), svm_only.decision(fresh, precision)
        np.testing.assert_allclose(both[~refused], alone[~refused], rtol=0, atol=tol)
        assert np.all(both[refused] == STANCE_REJECTED)
    assert model.decision(fresh[refused]).tolist() == [STANCE_REJECTED] * int(refused.sum())
    # The classifier field's grid applies the same check (J_P for the robust selection).
    axes = default_axes(model)
    k = 6
    grid = decision_grid(model, axes, k)
    h = axes[0].points()[k]
    di, pi = np.meshgrid(axes[1].points(), axes[2].points(), indexing="ij")
    rows = np.column_stack([np.full(di.size, h), di.ravel(), pi.ravel(), np.full(di.size, 0.3),
                            np.zeros(di.size)])  # fmt: skip
    assert np.all(grid[~stance.valid(rows).reshape(di.shape)] == STANCE_REJECTED)
    sample = grid[stance.valid(rows).reshape(di.shape)]
    assert sample.max() > model.threshold  # the valid stances keep the SVM's decision
