"""The jump feasibility classifier (JFC, paper Section IV-B): an RBF SVM over jump parameters.

Training (scikit-learn): the five parameters are mapped to mirror-invariant features,
standardised, and an RBF ``SVC`` with balanced class weights is fitted, its ``C`` and
``gamma`` chosen by stratified cross-validation on balanced accuracy at the operating
threshold (below). The decision threshold
is then moved, on cross-validated decision values, until at most ``max_false_feasible`` of
the failed jumps are called feasible: calling a failing jump feasible loses the robot, calling
a feasible one infeasible only costs a detour.

Use (numpy only): the trained model is a set of arrays (support vectors, dual coefficients,
intercept, gamma, scaler) evaluated by a vectorised RBF expansion that equals scikit-learn's
``decision_function``; it is saved without pickle (``omnijump.learn.modelfile``).

Mirror symmetry: the robot is symmetric about its sagittal plane, so the jump
(h, d_i, psi_i, d_f, psi_f) is feasible exactly when (h, d_i, -psi_i, d_f, -psi_f) is. The
features (h, d_i, d_f, psi_i^2, psi_f^2, psi_i psi_f) are unchanged by that reflection and
tell apart any two parameter sets that are not mirror images, so the classifier respects
the symmetry exactly and every sample teaches it about its mirror image too.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# The estimator base classes, for `_ReducedSVC` to be cloned and cross-validated; the rest of
# scikit-learn is imported where a model is trained.
from sklearn.base import BaseEstimator, ClassifierMixin

from omnijump import __version__
from omnijump.dataset import DatasetError, read_manifest, read_rows
from omnijump.errors import (
    InvalidInputError,
    ModelFileError,
    check_count,
    check_seed,
    short_repr,
)
from omnijump.geometry import FloatArray
from omnijump.jump.params import PARAM_NAMES, PARAM_RANGES
from omnijump.learn.modelfile import (
    ModelFile,
    open_model,
    robot_sha256,
    save_model_file,
)
from omnijump.learn.stance import StanceCheck

KIND = "omnijump_jfc"
VERSION = 1
FEATURE_MODES = ("mirror", "raw")
N_FEATURES = {"mirror": 6, "raw": 5}  # columns of `features` per mode
# The coarse search's grid: two decades past the settings chosen so far on either side (C
# stopped at the old grid's top, 1000, in dataset v1), a fit costing 4 s at C=100 and 44 s
# at C=1e4 on 9,600 rows; so it is searched on a subsample (COARSE_ROWS) and only the best
# setting's neighbourhood on every row (REFINE_STEPS).
DEFAULT_C_GRID = (0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0)
DEFAULT_GAMMA_GRID = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
COARSE_ROWS = 3000
REFINE_STEPS = {"C": (10**-0.5, 1.0, 10**0.5), "gamma": (3**-0.5, 1.0, 3**0.5)}
# On cross-validation, the target on fresh data (3 %): the cross-validated rate has run above
# the fresh one (2.0 % against 1.0-1.9 % on dataset v2's models), so the target itself is a
# margin already, and a lower one cost 1-2 points of balanced accuracy (docs/CLASSIFIER.md).
DEFAULT_MAX_FALSE_FEASIBLE = 0.03
# A query costs one kernel term per support vector, and an SVM fitted on dataset v2's 18,000
# rows has about 4,100 (15 us a point; the target is 5 us). Past this many, its decision is
# refitted on as many k-means centres of the training rows (`_ReducedSVC`): 0.1-0.2 points
# of balanced accuracy for a query 4 times faster.
DEFAULT_CENTRES = 1000
_RIDGE_ALPHA = 1e-3  # the refit's penalty on kernel weights: it only keeps the solve stable
_CHUNK = 128  # rows per block of the kernel matrix: a block stays in the L2 cache
# The decision of a jump whose take-off stance the optimiser refuses: far below any SVM
# decision (|d| stays within a few units), so no threshold lets it through.
STANCE_REJECTED = -10.0


def param_rows(params: FloatArray) -> FloatArray:
    """``params`` as float rows ``(n, 5)`` in ``PARAM_NAMES`` order, or a user error."""
    x = np.asarray(params, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(PARAM_NAMES):
        raise InvalidInputError("params", x.shape, f"an array of shape (n, {len(PARAM_NAMES)})")
    return x


def features(params: FloatArray, mode: str = "mirror") -> FloatArray:
    """Classifier features of parameter rows ``(n, 5)`` in ``PARAM_NAMES`` order."""
    x = param_rows(params)
    if mode == "raw":
        return x
    if mode != "mirror":
        raise InvalidInputError("features", mode, f"one of {FEATURE_MODES}")
    h, d_i, psi_i, d_f, psi_f = x.T
    return np.column_stack([h, d_i, d_f, psi_i**2, psi_f**2, psi_i * psi_f])


def mirror_params(params: FloatArray) -> FloatArray:
    """The left-right mirror images of parameter rows: yaws change sign."""
    out = np.array(params, dtype=float)
    out[:, [2, 4]] *= -1.0
    return out


@dataclass(frozen=True)
class JFC:
    """A trained classifier: ``decision(params) >= threshold`` means feasible."""

    support_vectors: FloatArray  # (m, f), standardised features
    dual_coef: FloatArray  # (m,)
    intercept: float
    gamma: float
    scaler_mean: FloatArray  # (f,)
    scaler_scale: FloatArray  # (f,)
    threshold: float
    feature_mode: str
    metadata: dict[str, Any]
    # The take-off stance checked exactly (`learn.stance`); the SVM then judges only jumps
    # whose stance the optimiser accepts. None: the SVM judges every jump (models before it).
    stance: StanceCheck | None = None

    def __post_init__(self) -> None:
        self._check_arrays()
        # -gamma |z - sv|^2 = [z, 1, |z|^2] . [2 gamma sv, -gamma |sv|^2, -gamma]: with the
        # rows so extended, one matrix product gives a block's exponents, where a product
        # and two broadcast additions over the block took a third longer. The support-vector
        # side, in each precision ``decision`` offers, is computed once here.
        sv = self.support_vectors
        sv_sq = np.einsum("ij,ij->i", sv, sv)
        side = np.column_stack(
            [2.0 * self.gamma * sv, -self.gamma * sv_sq, np.full(len(sv), -self.gamma)]
        )
        terms = {
            dtype: (np.ascontiguousarray(side.T, dtype=dtype), self.dual_coef.astype(dtype))
            for dtype in (np.float64, np.float32)
        }
        object.__setattr__(self, "_kernel_terms", terms)

    def _check_arrays(self) -> None:
        """Refuse arrays that do not make one classifier, saying which and their shapes."""
        if self.feature_mode not in FEATURE_MODES:
            raise InvalidInputError("feature_mode", self.feature_mode, f"one of {FEATURE_MODES}")
        f = N_FEATURES[self.feature_mode]
        named = {
            "support_vectors": self.support_vectors,
            "dual_coef": self.dual_coef,
            "scaler_mean": self.scaler_mean,
            "scaler_scale": self.scaler_scale,
        }
        shapes = ", ".join(f"{k} {np.shape(v)}" for k, v in named.items())
        sv = self.support_vectors
        m = sv.shape[0] if np.ndim(sv) == 2 else -1
        if not (
            m >= 1
            and sv.shape == (m, f)
            and np.shape(self.dual_coef) == (m,)
            and np.shape(self.scaler_mean) == (f,)
            and np.shape(self.scaler_scale) == (f,)
        ):
            raise InvalidInputError(
                "JFC arrays",
                shapes,
                f"support_vectors (m, {f}) for {self.feature_mode} features, dual_coef (m,), "
                f"scaler_mean and scaler_scale ({f},), m >= 1",
            )
        if not np.all(np.asarray(self.scaler_scale) > 0):
            raise InvalidInputError("scaler_scale", self.scaler_scale, "positive scales")
        for name in ("intercept", "threshold"):
            if not math.isfinite(getattr(self, name)):
                raise InvalidInputError(name, getattr(self, name), "a finite number")
        if not (math.isfinite(self.gamma) and self.gamma > 0):
            raise InvalidInputError("gamma", self.gamma, "a positive number")

    @property
    def n_support(self) -> int:
        return int(self.support_vectors.shape[0])

    def standardise(self, params: FloatArray) -> FloatArray:
        return (features(params, self.feature_mode) - self.scaler_mean) / self.scaler_scale

    def decision(self, params: FloatArray, precision: str = "float64") -> FloatArray:
        """Decision value of each parameter row (n, 5): the SVM's, and `STANCE_REJECTED`
        where the take-off stance is invalid (`stance`; never below for a valid one).

        ``float64`` equals scikit-learn's ``decision_function`` (to 1e-10); ``float32``, what
        ``feasible`` uses, computes the kernel in single precision, about 3 times faster
        (numpy's float32 ``exp`` is vectorised) and within 1e-4 of it: far below the
        distance between the threshold and any decision the SVM is sure of.
        """
        if precision not in ("float64", "float32"):
            raise InvalidInputError("precision", precision, "float64 or float32")
        dtype: Any = np.float64 if precision == "float64" else np.float32
        x = param_rows(np.atleast_2d(params))
        out = np.full(len(x), STANCE_REJECTED)
        # The stance check first: a row it refuses takes STANCE_REJECTED whatever the SVM
        # says, so the kernel (the cost) is evaluated only for the others (about 72 % of
        # uniform draws).
        keep = self.stance.valid(x) if self.stance is not None else np.ones(len(x), dtype=bool)
        z = self.standardise(x[keep])
        rows: Any = np.column_stack([z, np.ones(len(z)), np.einsum("ij,ij->i", z, z)])
        rows = rows.astype(dtype)
        side, coef = self._kernel_terms[dtype]  # type: ignore[attr-defined]
        svm = np.empty(len(z))
        block = np.empty((_CHUNK, side.shape[1]), dtype=dtype)
        for start in range(0, len(z), _CHUNK):
            k = block[: min(_CHUNK, len(z) - start)]
            np.matmul(rows[start : start + _CHUNK], side, out=k)
            np.minimum(k, 0.0, out=k)  # rounding can make a tiny squared distance negative
            np.exp(k, out=k)
            svm[start : start + len(k)] = k @ coef
        out[keep] = svm + self.intercept
        return out

    def probability(self, params: FloatArray) -> FloatArray:
        """Calibrated P(feasible) of each row (Platt, `platt_calibration`); 0 out of range."""
        cal = self.metadata.get("calibration")
        if not isinstance(cal, dict) or cal.get("method") != "platt":
            raise InvalidInputError(
                "model", "no calibration", "a model trained with calibration (retrain it)"
            )
        x = np.atleast_2d(np.asarray(params, dtype=float))
        dec = self.decision(x)
        p = 1.0 / (1.0 + np.exp(float(cal["a"]) * dec + float(cal["b"])))
        # Out of range, or a stance the optimiser refuses: certainly not feasible.
        return np.where(in_ranges(x, self.param_ranges) & (dec > STANCE_REJECTED), p, 0.0)

    def feasible(self, params: FloatArray) -> np.ndarray:
        """Boolean feasibility of each row; outside ``PARAM_RANGES`` a jump is never feasible."""
        x = np.atleast_2d(np.asarray(params, dtype=float))
        feasible = self.decision(x, "float32") >= self.threshold
        return np.asarray(feasible & in_ranges(x, self.param_ranges))

    @property
    def param_ranges(self) -> dict[str, tuple[float, float]]:
        ranges = self.metadata.get("param_ranges", PARAM_RANGES)
        return {n: (float(ranges[n][0]), float(ranges[n][1])) for n in PARAM_NAMES}

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        return save_model_file(
            path,
            KIND,
            VERSION,
            {
                "support_vectors": self.support_vectors,
                "dual_coef": self.dual_coef,
                "intercept": np.array(self.intercept),
                "gamma": np.array(self.gamma),
                "scaler_mean": self.scaler_mean,
                "scaler_scale": self.scaler_scale,
                "threshold": np.array(self.threshold),
                **({} if self.stance is None else self.stance.to_arrays()),
            },
            {
                **self.metadata,
                "feature_mode": self.feature_mode,
                "kernel": "rbf",
                "stance_check": "exact" if self.stance is not None else "learned",
            },
        )

    @classmethod
    def load(cls, path: str | Path | None = None, *, check_robot: str | None = "default") -> JFC:
        """Load a model file (default: the shipped one). ``check_robot``: an MJCF path whose
        hash the file must carry, ``"default"`` for the shipped robot, None for no check."""
        mf = open_model(path, "jfc", KIND, VERSION, check_robot)
        return cls.from_file(mf)

    @classmethod
    def from_svc(
        cls,
        svc: Any,
        scaler: Any,
        threshold: float,
        feature_mode: str,
        metadata: dict[str, Any],
        stance: StanceCheck | None = None,
    ) -> JFC:
        """The arrays of a fitted binary RBF ``sklearn.svm.SVC`` and its ``StandardScaler``."""
        if getattr(svc, "kernel", None) != "rbf" or len(svc.classes_) != 2:
            raise InvalidInputError("svc", svc, "a fitted binary SVC with an RBF kernel")
        if isinstance(svc.gamma, str):
            raise InvalidInputError("svc.gamma", svc.gamma, "a number (not 'scale'/'auto')")
        return cls(
            support_vectors=np.asarray(svc.support_vectors_, dtype=float),
            dual_coef=np.asarray(svc.dual_coef_, dtype=float).ravel(),
            intercept=float(svc.intercept_[0]),
            gamma=float(svc.gamma),
            scaler_mean=np.asarray(scaler.mean_, dtype=float),
            scaler_scale=np.asarray(scaler.scale_, dtype=float),
            threshold=float(threshold),
            feature_mode=feature_mode,
            metadata=metadata,
            stance=stance,
        )

    @classmethod
    def from_file(cls, mf: ModelFile) -> JFC:
        mode = mf.meta("feature_mode")
        if mode not in FEATURE_MODES:
            raise ModelFileError(
                f"{mf.source}: feature_mode {short_repr(mode)}, expected one of {FEATURE_MODES}"
            )
        if "param_ranges" in mf.metadata:
            _check_ranges(mf.source, mf.metadata["param_ranges"])
        try:
            return cls(
                support_vectors=mf.array("support_vectors", 2),
                dual_coef=mf.array("dual_coef", 1),
                intercept=mf.scalar("intercept"),
                gamma=mf.scalar("gamma"),
                scaler_mean=mf.array("scaler_mean", 1),
                scaler_scale=mf.array("scaler_scale", 1),
                threshold=mf.scalar("threshold"),
                feature_mode=mode,
                metadata=mf.metadata,
                stance=_stance_of(mf),
            )
        except InvalidInputError as exc:
            raise ModelFileError(f"{mf.source}: {exc}") from None


def _stance_of(mf: ModelFile) -> StanceCheck | None:
    # A model trained with the check says so; then every array of it must be there (a
    # file missing one would otherwise load as a model that judges every stance).
    names = ("stance_feet_xy_m", "stance_points_m", "stance_clearance_m", "stance_gamma_per_m")
    if mf.metadata.get("stance_check") != "exact" and not any(n in mf.arrays for n in names):
        return None
    return StanceCheck(
        feet_xy_m=mf.array("stance_feet_xy_m", shape=(4, 2)),
        points_m=mf.array("stance_points_m", shape=(None, 3)),
        clearance_m=mf.scalar("stance_clearance_m"),
        gamma_per_m=mf.scalar("stance_gamma_per_m"),
    )


def _check_ranges(source: str, ranges: Any) -> None:
    """A model file's ``param_ranges``: finite [lo, hi] with lo <= hi for each parameter."""

    def ok(r: Any) -> bool:
        return (
            isinstance(r, list)
            and len(r) == 2
            and all(isinstance(v, int | float) and math.isfinite(v) for v in r)
            and r[0] <= r[1]
        )

    if not (isinstance(ranges, dict) and all(ok(ranges.get(n)) for n in PARAM_NAMES)):
        raise ModelFileError(
            f"{source}: param_ranges {short_repr(ranges)}, expected [lo, hi] for each of "
            f"{', '.join(PARAM_NAMES)}"
        )


def in_ranges(params: FloatArray, ranges: dict[str, tuple[float, float]]) -> np.ndarray:
    lo = np.array([ranges[n][0] for n in PARAM_NAMES])
    hi = np.array([ranges[n][1] for n in PARAM_NAMES])
    return np.asarray(np.all((params >= lo) & (params <= hi), axis=1))


# ---------------------------------------------------------------------------- metrics


@dataclass(frozen=True)
class Metrics:
    """Confusion counts and rates of feasibility predictions against labels."""

    samples: int
    positives: int  # jumps that succeeded
    true_feasible: int
    false_feasible: int  # predicted feasible, failed: the dangerous error
    true_infeasible: int
    false_infeasible: int
    roc_auc: float

    @property
    def false_feasible_rate(self) -> float:
        """Share of the failed jumps that the classifier calls feasible."""
        neg = self.false_feasible + self.true_infeasible
        return self.false_feasible / neg if neg else float("nan")

    @property
    def false_infeasible_rate(self) -> float:
        """Share of the successful jumps that the classifier calls infeasible."""
        pos = self.true_feasible + self.false_infeasible
        return self.false_infeasible / pos if pos else float("nan")

    @property
    def balanced_accuracy(self) -> float:
        return 1.0 - 0.5 * (self.false_feasible_rate + self.false_infeasible_rate)

    @property
    def feasible_but_failed_share(self) -> float:
        """Of the jumps called feasible, the share that failed (what a planner sees)."""
        called = self.true_feasible + self.false_feasible
        return self.false_feasible / called if called else float("nan")

    def to_dict(self) -> dict[str, Any]:
        return {
            "samples": self.samples,
            "positives": self.positives,
            "true_feasible": self.true_feasible,
            "false_feasible": self.false_feasible,
            "true_infeasible": self.true_infeasible,
            "false_infeasible": self.false_infeasible,
            "balanced_accuracy": self.balanced_accuracy,
            "false_feasible_rate": self.false_feasible_rate,
            "false_infeasible_rate": self.false_infeasible_rate,
            "feasible_but_failed_share": self.feasible_but_failed_share,
            "roc_auc": self.roc_auc,
        }


def metrics(decision: FloatArray, labels: np.ndarray, threshold: float) -> Metrics:
    from sklearn.metrics import roc_auc_score

    y = np.asarray(labels, dtype=bool)
    pred = np.asarray(decision) >= threshold
    auc = float(roc_auc_score(y, decision)) if 0 < y.sum() < len(y) else float("nan")
    return Metrics(
        samples=len(y),
        positives=int(y.sum()),
        true_feasible=int(np.sum(pred & y)),
        false_feasible=int(np.sum(pred & ~y)),
        true_infeasible=int(np.sum(~pred & ~y)),
        false_infeasible=int(np.sum(~pred & y)),
        roc_auc=auc,
    )


def evaluate(model: JFC, params: FloatArray, labels: np.ndarray) -> Metrics:
    x = np.asarray(params, dtype=float)
    dec = model.decision(x)
    # Out of range means infeasible whatever the SVM says (a finite stand-in for -inf, which
    # the ROC computation refuses).
    dec[~in_ranges(x, model.param_ranges)] = min(float(dec.min()), model.threshold) - 1.0
    return metrics(dec, labels, model.threshold)


# ---------------------------------------------------------------------------- training


@dataclass(frozen=True)
class TrainReport:
    model: JFC
    cv_scores: dict[str, float]  # "C=..,gamma=.." -> mean CV balanced accuracy (all rows)
    coarse_scores: dict[str, float]  # the coarse search's, on COARSE_ROWS rows at most
    cv_metrics: Metrics  # cross-validated predictions at the chosen threshold
    holdout_metrics: Metrics | None
    train_time_s: float


def data_sha256(params: FloatArray, labels: np.ndarray) -> str:
    """Hash of what a model learned from: the parameter rows and their labels."""
    digest = hashlib.sha256(np.ascontiguousarray(params, dtype="<f8").tobytes())
    digest.update(np.ascontiguousarray(labels, dtype=bool).tobytes())
    return digest.hexdigest()


def _check_training_data(params: FloatArray, labels: np.ndarray) -> tuple[FloatArray, np.ndarray]:
    x = np.asarray(params, dtype=float)
    y = np.asarray(labels, dtype=bool)
    if x.ndim != 2 or x.shape[1] != len(PARAM_NAMES) or len(y) != len(x):
        raise InvalidInputError("training data", (x.shape, y.shape), "(n, 5) parameters, n labels")
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if min(n_pos, n_neg) < 10:
        raise InvalidInputError(
            "training data", f"{n_pos} feasible, {n_neg} infeasible", "at least 10 of each class"
        )
    return x, y


def train_jfc(
    params: FloatArray,
    labels: np.ndarray,
    *,
    seed: int = 0,
    feature_mode: str = "mirror",
    c_grid: tuple[float, ...] = DEFAULT_C_GRID,
    gamma_grid: tuple[float, ...] = DEFAULT_GAMMA_GRID,
    folds: int = 5,
    holdout_fraction: float = 0.2,
    max_false_feasible: float = DEFAULT_MAX_FALSE_FEASIBLE,
    coarse_rows: int = COARSE_ROWS,
    stance: StanceCheck | None = None,
    threshold_rows: np.ndarray | None = None,
    centres: int | None = DEFAULT_CENTRES,
    metadata: dict[str, Any] | None = None,
    progress: Callable[[str], None] | None = None,
) -> TrainReport:
    """Fit the JFC on labelled parameter rows (module doc); hold out a stratified split.

    ``stance``: the exact take-off stance check (`learn.stance`). Rows it refuses are left
    out of the SVM's fit (their label is known: infeasible) but counted, at
    `STANCE_REJECTED`, where the threshold and the metrics are computed.

    ``threshold_rows``: a mask of the rows whose cross-validated decisions set the
    operating threshold and the cross-validated metrics (default: all). Where the rows
    include batches chosen near the boundary (`learn.boundary`), pass the uniform draws
    (`uniform_mask`): the share of failures that pass is then that of jumps drawn over the
    whole space, as the planner asks about them, not of the hard cases the batches
    over-represent. The SVM is fitted on every row either way.

    ``centres``: where the fitted SVM has more support vectors than this, the model is its
    decision refitted on this many centres (`_ReducedSVC`), and the threshold and metrics
    are those of the refitted decision (refitted within each fold); None keeps the SVM.
    """
    from sklearn.model_selection import StratifiedKFold, train_test_split
    from sklearn.preprocessing import StandardScaler

    t0 = time.perf_counter()
    check_seed(seed)
    x, y = _check_training_data(params, labels)
    thr = _check_options(y, coarse_rows, folds, centres, holdout_fraction, threshold_rows)
    ok = _stance_rows(stance, x, y)
    if holdout_fraction > 0:
        x_tr, x_te, y_tr, y_te, ok_tr, _, thr_tr, _ = train_test_split(
            x, y, ok, thr, test_size=holdout_fraction, stratify=y, random_state=seed
        )
    else:
        x_tr, y_tr, ok_tr, thr_tr, x_te, y_te = x, y, ok, thr, None, None
    xs, ys = _check_training_data(x_tr[ok_tr], y_tr[ok_tr])
    f_tr = features(xs, feature_mode)
    scaler = StandardScaler().fit(f_tr)
    z_tr = scaler.transform(f_tr)
    # The threshold is read, and P(feasible) calibrated, off cross-validated decisions of
    # the model shipped (the SVM's or the refitted one's, refitted in each fold) on the
    # threshold rows (the uniform draws) alone, in folds where the other rows (boundary
    # batches) always train (`_folds`): jumps drawn as the planner draws them.
    scored = thr_tr[ok_tr]
    say = progress or (lambda _msg: None)
    say(
        f"grid search: {len(c_grid)} x {len(gamma_grid)} settings on at most {coarse_rows} "
        f"rows, then 3 x 3 about the best on {len(ys)} rows, {folds}-fold CV"
        + ("" if stance is None else f" ({int((~ok_tr).sum())} rows of invalid stance apart)")
    )
    # The share of the fitted rows' failures that may pass, so that of all failures (those
    # of invalid stance always refused) at most max_false_feasible do.
    cap = min(1.0, max_false_feasible * int((~y_tr).sum()) / max(1, int((~ys).sum())))
    # The search scores every row. Scoring the uniform rows alone (dataset v2, 2026-12-24)
    # chose C = 1e4 on a tie of the coarse grid (0.9010 against 0.9007 at C = 10), an SVM
    # the refit follows worse (median error 0.65 against 0.13): 93.1 % against 94.2 % on
    # cross-validation at the operating threshold, and 38 min against 2.5 to train.
    cv = StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed)
    found = _search(z_tr, ys, cv, cap, c_grid, gamma_grid, coarse_rows, seed, say)
    best = found.best
    fitted, reduced = _fit(z_tr, ys, best, centres, seed, say)
    cv_dec = np.full(len(y_tr), STANCE_REJECTED)
    # NaN where not scored: the rows outside threshold_rows (they only ever train).
    cv_dec[ok_tr] = _cv_decisions(fitted, z_tr, ys, _folds(ys, scored, folds, seed))
    threshold = conservative_threshold(cv_dec[thr_tr], y_tr[thr_tr], max_false_feasible)
    calibration = platt_calibration(cv_dec[ok_tr][scored], ys[scored])
    meta = {
        "param_names": list(PARAM_NAMES),
        "param_ranges": {n: list(PARAM_RANGES[n]) for n in PARAM_NAMES},
        "C": float(best["C"]),
        "class_weight": "balanced",
        "cv_folds": folds,
        "max_false_feasible_cv": max_false_feasible,
        # Of the training split, the rows whose cross-validated decisions set the threshold.
        "threshold_rows": int(thr_tr.sum()),
        "reduced_set": reduced,
        "calibration": calibration,
        "train_rows": len(y_tr),
        "svm_rows": len(ys),
        "holdout_rows": 0 if y_te is None else len(y_te),
        "data_sha256": data_sha256(x, y),
        "seed": seed,
        "robot_mjcf_sha256": robot_sha256(),
        "library_versions": _versions(),
        "trained_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        **(metadata or {}),
    }
    model = JFC.from_svc(fitted, scaler, threshold, feature_mode, meta, stance)
    cv_metrics = metrics(cv_dec[thr_tr], y_tr[thr_tr], threshold)
    hold = evaluate(model, x_te, y_te) if x_te is not None and y_te is not None else None
    meta["metrics"] = {
        "cv": cv_metrics.to_dict(),
        "holdout": None if hold is None else hold.to_dict(),
        "cv_grid": found.scores,
        "coarse_grid": {"rows": found.coarse_rows, "scores": found.coarse_scores},
    }
    return TrainReport(
        model=model,
        cv_scores=found.scores,
        coarse_scores=found.coarse_scores,
        cv_metrics=cv_metrics,
        holdout_metrics=hold,
        train_time_s=time.perf_counter() - t0,
    )


def _check_options(
    y: np.ndarray,
    coarse_rows: int,
    folds: int,
    centres: int | None,
    holdout_fraction: float,
    threshold_rows: np.ndarray | None,
) -> np.ndarray:
    """`train_jfc`'s options checked, naming the field; the threshold rows' mask."""
    check_count("coarse_rows", coarse_rows, 10 * folds)
    if centres is not None:
        check_count("centres", centres, 1)
    if not 0.0 <= holdout_fraction < 0.9:
        raise InvalidInputError("holdout_fraction", holdout_fraction, "a share in [0, 0.9)")
    thr = np.ones(len(y), dtype=bool) if threshold_rows is None else np.asarray(threshold_rows)
    if thr.shape != y.shape or thr.dtype != bool or not thr.any():
        raise InvalidInputError(
            "threshold_rows", thr.shape, f"a boolean mask of the {len(y)} rows, some true"
        )
    return thr


def _svc(**params: float) -> Any:
    """The JFC's scikit-learn SVM: RBF kernel, balanced class weights."""
    from sklearn.svm import SVC

    return SVC(kernel="rbf", class_weight="balanced", cache_size=500, **params)


def _fit(
    z: FloatArray,
    y: np.ndarray,
    best: dict[str, float],
    centres: int | None,
    seed: int,
    say: Callable[[str], None],
) -> tuple[Any, dict[str, Any] | None]:
    """The SVM of the chosen setting on every row, refitted on ``centres`` centres when it
    has more support vectors (`_ReducedSVC`); and what the refit did, for the metadata."""
    svc = _svc(C=best["C"], gamma=best["gamma"]).fit(z, y)
    if list(svc.classes_) != [False, True]:  # pragma: no cover - sklearn orders classes
        raise RuntimeError(f"unexpected class order {svc.classes_}")
    n_sv = int(svc.n_support_.sum())
    if centres is None or n_sv <= centres:
        return svc, None
    say(f"{n_sv} support vectors: the decision refitted on {centres} centres")
    fitted = _ReducedSVC(best["C"], best["gamma"], centres, seed).refit(svc, z)
    return fitted, {
        "method": "k-means centres of the training rows, ridge fit to the SVM's decision",
        "centres": centres,
        "svm_support_vectors": n_sv,
        **fitted.fit_error_,
    }


class _ReducedSVC(ClassifierMixin, BaseEstimator):  # type: ignore[misc]
    """An RBF SVM's decision refitted on fewer kernel centres (a reduced-set expansion).

    The SVM (scikit-learn's ``SVC``, balanced class weights) is fitted; k-means
    (scikit-learn) puts ``centres`` centres among the training rows, and a ridge regression
    fits weights on the centres' kernel columns (the same gamma) to the SVM's decision on
    those rows. The result is again ``sum_j w_j exp(-gamma |z - c_j|^2) + b``, the arrays a
    `JFC` holds, and an estimator scikit-learn's cross-validation can clone and fit.
    """

    kernel = "rbf"

    def __init__(self, C: float = 1.0, gamma: float = 1.0, centres: int = 1000, seed: int = 0):
        self.C = C
        self.gamma = gamma
        self.centres = centres
        self.seed = seed

    def fit(self, z: FloatArray, y: np.ndarray) -> _ReducedSVC:
        return self.refit(_svc(C=self.C, gamma=self.gamma).fit(z, y), z)

    def refit(self, svc: Any, z: FloatArray) -> _ReducedSVC:
        """Refit the fitted ``svc``'s decision on the rows ``z`` it was fitted on."""
        from sklearn.cluster import KMeans
        from sklearn.linear_model import Ridge
        from sklearn.metrics.pairwise import rbf_kernel

        target = svc.decision_function(z)
        k = min(self.centres, len(z))
        centres = KMeans(k, n_init=1, random_state=self.seed).fit(z).cluster_centers_
        kernel = rbf_kernel(z, centres, gamma=self.gamma)
        ridge = Ridge(alpha=_RIDGE_ALPHA).fit(kernel, target)
        err = np.abs(ridge.predict(kernel) - target)
        self.classes_ = svc.classes_
        self.support_vectors_ = centres
        self.dual_coef_ = ridge.coef_.reshape(1, -1)
        self.intercept_ = np.array([ridge.intercept_])
        # How far the refitted decision is from the SVM's on the training rows.
        self.fit_error_ = {
            "fit_error_median": float(np.median(err)),
            "fit_error_p99": float(np.percentile(err, 99)),
        }
        return self

    def decision_function(self, z: FloatArray) -> FloatArray:
        from sklearn.metrics.pairwise import rbf_kernel

        kernel = rbf_kernel(z, self.support_vectors_, gamma=self.gamma)
        return np.asarray(kernel @ self.dual_coef_[0] + self.intercept_[0])

    def predict(self, z: FloatArray) -> np.ndarray:
        return self.decision_function(z) >= 0.0


def _stance_rows(stance: StanceCheck | None, x: FloatArray, y: np.ndarray) -> np.ndarray:
    """Rows whose stance ``stance`` accepts (all without one); a feasible row it refuses
    means the check is not the optimiser's that labelled the rows."""
    if stance is None:
        return np.ones(len(y), dtype=bool)
    ok = stance.valid(x)
    if np.any(y & ~ok):
        raise InvalidInputError(
            "stance check",
            f"{int(np.sum(y & ~ok))} feasible rows refused",
            "no feasible row refused: the check of the optimiser that labelled the rows",
        )
    return ok


@dataclass(frozen=True)
class _Found:
    best: dict[str, float]
    scores: dict[str, float]
    coarse_scores: dict[str, float]
    coarse_rows: int


def _folds(
    y: np.ndarray, scored: np.ndarray, folds: int, seed: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Stratified cross-validation splits whose test folds hold only the ``scored`` rows,
    every other row training in each fold; with every row scored, plain stratified k-fold.

    Rows chosen near the boundary (`learn.boundary`) teach the SVM, but scored they would
    set the threshold's operating point for a distribution of jumps the planner does not
    draw from."""
    from sklearn.model_selection import StratifiedKFold

    idx, rest = np.flatnonzero(scored), np.flatnonzero(~np.asarray(scored))
    kfold = StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed)
    return [
        (np.sort(np.concatenate([idx[tr], rest])), idx[te]) for tr, te in kfold.split(idx, y[idx])
    ]


def _cv_decisions(
    estimator: Any, z: FloatArray, y: np.ndarray, splits: list[tuple[np.ndarray, np.ndarray]]
) -> FloatArray:
    """Each test fold's decisions by the estimator fitted on its training rows (NaN for rows
    in no test fold), the folds fitted in parallel by scikit-learn."""
    from sklearn.model_selection import cross_validate

    fits = cross_validate(estimator, z, y, cv=splits, return_estimator=True, n_jobs=-1)
    dec = np.full(len(y), np.nan)
    for fitted, (_, test) in zip(fits["estimator"], splits, strict=True):
        dec[test] = fitted.decision_function(z[test])
    return dec


def _search(
    z: FloatArray,
    y: np.ndarray,
    cv: Any,
    cap: float,
    c_grid: tuple[float, ...],
    gamma_grid: tuple[float, ...],
    coarse_rows: int,
    seed: int,
    say: Callable[[str], None],
) -> _Found:
    """C and gamma: the coarse grid on a subsample, then the best one's neighbourhood."""
    from sklearn.model_selection import GridSearchCV, train_test_split

    def capped_balanced_accuracy(estimator: Any, zz: FloatArray, y_true: np.ndarray) -> float:
        # Scored where the model will operate: balanced accuracy once the threshold lets at
        # most ``cap`` of the fold's failures through. Plain balanced accuracy at threshold
        # 0 preferred settings that lose half the feasible jumps once raised.
        dec = estimator.decision_function(zz)
        return metrics(dec, y_true, conservative_threshold(dec, y_true, cap)).balanced_accuracy

    def search(rows: np.ndarray, grid: dict[str, list[float]]) -> Any:
        found = GridSearchCV(
            _svc(),
            grid,
            scoring=capped_balanced_accuracy,
            cv=cv,
            n_jobs=-1,
        )
        return found.fit(z[rows], y[rows])

    # Coarse: the wide grid on a stratified subsample (all rows when there are few).
    sub = np.arange(len(y))
    if len(sub) > coarse_rows:
        sub, _ = train_test_split(sub, train_size=coarse_rows, stratify=y, random_state=seed)
    coarse = search(sub, {"C": list(c_grid), "gamma": list(gamma_grid)})
    say(
        f"coarse: best C={coarse.best_params_['C']:g} gamma={coarse.best_params_['gamma']:g} "
        f"on {len(sub)} rows ({coarse.best_score_:.3f}); refining on {len(y)} rows"
    )
    # Fine: the best setting's neighbourhood, on every row.
    fine = search(
        np.arange(len(y)),
        {k: [coarse.best_params_[k] * f for f in REFINE_STEPS[k]] for k in ("C", "gamma")},
    )
    say(
        f"best C={fine.best_params_['C']:g} gamma={fine.best_params_['gamma']:g} "
        f"(CV balanced accuracy at the operating threshold {fine.best_score_:.3f})"
    )
    return _Found(fine.best_params_, _grid_scores(fine), _grid_scores(coarse), len(sub))


def _grid_scores(search: Any) -> dict[str, float]:
    return {
        f"C={p['C']:g},gamma={p['gamma']:g}": float(s)
        for p, s in zip(
            search.cv_results_["params"], search.cv_results_["mean_test_score"], strict=True
        )
    }


def platt_calibration(decision: FloatArray, labels: np.ndarray) -> dict[str, Any]:
    """P(feasible | decision) = 1 / (1 + exp(a d + b)), fitted on cross-validated decisions.

    Platt's sigmoid by logistic regression (scikit-learn, no penalty to speak of) on
    decision values the model did not see in training, so that the probability is honest
    for rows drawn like the training rows (uniform over the space for ``--rows uniform``).
    The Brier score of the calibrated probability is kept beside it: the figure to compare.
    """
    from sklearn.linear_model import LogisticRegression

    d = np.asarray(decision, dtype=float).reshape(-1, 1)
    y = np.asarray(labels, dtype=bool)
    fit = LogisticRegression(C=1e6).fit(d, y)
    a, b = -float(fit.coef_[0, 0]), -float(fit.intercept_[0])
    p = 1.0 / (1.0 + np.exp(a * d[:, 0] + b))
    return {
        "method": "platt",
        "a": a,
        "b": b,
        "fitted_on": "cross-validated decision values of the training rows",
        "brier_cv": float(np.mean((p - y) ** 2)),
    }


def conservative_threshold(
    decision: FloatArray, labels: np.ndarray, max_false_feasible: float
) -> float:
    """The lowest threshold >= 0 at which at most ``max_false_feasible`` of failures pass."""
    if not 0.0 <= max_false_feasible <= 1.0:
        raise InvalidInputError("max_false_feasible", max_false_feasible, "a share in [0, 1]")
    neg = np.sort(np.asarray(decision)[~np.asarray(labels, dtype=bool)])
    if len(neg) == 0:
        return 0.0
    allowed = int(np.floor(max_false_feasible * len(neg)))
    # With threshold t, failures with decision >= t pass: keep at most `allowed` of them.
    t = float(np.nextafter(neg[len(neg) - allowed - 1], np.inf)) if allowed < len(neg) else -np.inf
    return max(0.0, t)


def _versions() -> dict[str, str]:
    import sklearn

    return {"omnijump": __version__, "scikit-learn": sklearn.__version__, "numpy": np.__version__}


# ---------------------------------------------------------------------------- datasets


ROW_SETS = ("all", "uniform")  # which rows of a dataset load_labelled returns


def load_labelled(
    source: str | Path, rows: str = "all"
) -> tuple[FloatArray, np.ndarray, dict[str, Any]]:
    """Parameter rows, labels and a description of a dataset directory or rows file.

    ``rows``: ``all``, or ``uniform`` for the uniform samples alone, without the batches of
    chosen rows (`omnijump.learn.boundary`) that follow them.
    """
    if rows not in ROW_SETS:
        raise InvalidInputError("rows", rows, f"one of {ROW_SETS}")
    table, info = _labelled_table(source)
    if rows == "uniform" and info.get("batches"):
        table = table.filter(_uniform(table, info, source))
    x = np.column_stack([table[n].to_numpy() for n in PARAM_NAMES]).astype(float)
    y = table["label"].to_numpy().astype(bool)
    info["rows"] = len(y)
    info["row_set"] = rows
    return x, y, info


def uniform_mask(source: str | Path) -> np.ndarray:
    """Which of ``load_labelled(source)``'s rows are uniform draws (all, without batches
    of chosen rows)."""
    table, info = _labelled_table(source)
    if not info.get("batches"):
        return np.ones(table.num_rows, dtype=bool)
    return _uniform(table, info, source)


def _uniform(table: Any, info: dict[str, Any], source: str | Path) -> np.ndarray:
    if "index" not in table.column_names or not isinstance(info.get("samples"), int):
        raise DatasetError(f"{source}: no index column or sample count to tell uniform rows")
    return np.asarray(table["index"].to_numpy() < info["samples"])


def _labelled_table(source: str | Path) -> tuple[Any, dict[str, Any]]:
    import pyarrow.parquet as pq

    src = Path(source)
    if src.is_dir():
        table = read_rows(src)
        manifest = read_manifest(src) or {}
        info = {
            "source": str(src),
            "seed": manifest.get("seed"),
            "pipeline_sha256": manifest.get("pipeline_sha256"),
            "samples": manifest.get("samples"),
            "batches": manifest.get("batches", []),
        }
    elif src.is_file():
        try:
            table = pq.read_table(src)
        except Exception as exc:  # pyarrow raises several types for a bad file
            raise DatasetError(f"{src}: not a readable Parquet file ({exc})") from None
        info = {"source": str(src)}
        for key, value in (table.schema.metadata or {}).items():
            try:
                info[key.decode()] = json.loads(value)
            except ValueError:  # not written by export_rows: keep the raw text
                info[key.decode()] = value.decode(errors="replace")
    else:
        raise InvalidInputError("dataset", str(src), "a dataset directory or a .parquet rows file")
    missing = [c for c in (*PARAM_NAMES, "label") if c not in table.column_names]
    if missing:
        raise DatasetError(f"{src}: no column(s) {missing}")
    return table, info
