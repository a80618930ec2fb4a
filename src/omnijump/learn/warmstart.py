"""Learned warm starts (paper Section VI-B): jump parameters -> an initial guess of the solve.

The dataset keeps the optimal decision vector of every optimal sample. A network trained on
them predicts, for new parameters, a whole decision vector, which the optimiser takes in
place of its heuristic guess (``JumpProblem.solve(..., initial_guess_x=...)``).

Model: the decision vectors are standardised per entry and compressed by PCA (scikit-learn)
to ``components`` coefficients, which an MLP regressor (scikit-learn, tanh) predicts from
the standardised parameters. Why this and not a nearest neighbour: the optimum varies
smoothly with the parameters over most of the feasible set, an MLP interpolates between
solved jumps instead of copying one of them, and the model is a few hundred kilobytes where
the solutions it learned from are tens of megabytes. ``omnijump bench to --warm-start
learned`` measures what it buys. Saved as arrays (``omnijump.learn.modelfile``); predicting
is numpy only.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from omnijump.dataset import DatasetError, read_rows, solution_path
from omnijump.errors import InvalidInputError, ModelFileError, check_seed, short_repr
from omnijump.geometry import FloatArray
from omnijump.jump.params import PARAM_NAMES, JumpParams
from omnijump.learn.modelfile import open_model, robot_sha256, save_model_file

KIND = "omnijump_warmstart"
VERSION = 1


@dataclass(frozen=True)
class WarmStartModel:
    in_mean: FloatArray  # (5,)
    in_scale: FloatArray  # (5,)
    weights: tuple[FloatArray, ...]  # MLP layers, each (n_in, n_out)
    biases: tuple[FloatArray, ...]
    pca_components: FloatArray  # (k, nx), in standardised decision-vector units
    pca_mean: FloatArray  # (nx,)
    out_mean: FloatArray  # (nx,)
    out_scale: FloatArray  # (nx,)
    metadata: dict[str, Any]

    def __post_init__(self) -> None:
        """Refuse arrays that do not chain into one network, saying which and their shapes."""
        layers = [np.shape(w) for w in self.weights]
        shapes = (
            f"in_mean {np.shape(self.in_mean)}, in_scale {np.shape(self.in_scale)}, weights "
            f"{layers}, biases {[np.shape(b) for b in self.biases]}, pca_components "
            f"{np.shape(self.pca_components)}, pca_mean {np.shape(self.pca_mean)}, out_mean "
            f"{np.shape(self.out_mean)}, out_scale {np.shape(self.out_scale)}"
        )
        n_in = len(PARAM_NAMES)
        ok = np.shape(self.in_mean) == (n_in,) and np.shape(self.in_scale) == (n_in,)
        ok = ok and len(layers) >= 1 and len(self.biases) == len(layers)
        width = n_in
        for w, b in zip(self.weights, self.biases, strict=False):
            ok = ok and np.ndim(w) == 2 and np.shape(w)[0] == width and np.shape(b) == w.shape[1:]
            width = np.shape(w)[1] if np.ndim(w) == 2 else -1
        pca = np.shape(self.pca_components)
        ok = ok and len(pca) == 2 and pca[0] == width and pca[1] >= 1
        nx = pca[1] if len(pca) == 2 else -1
        ok = ok and all(
            np.shape(a) == (nx,) for a in (self.pca_mean, self.out_mean, self.out_scale)
        )
        if not ok:
            raise InvalidInputError(
                "warm-start arrays",
                shapes,
                f"in_mean and in_scale ({n_in},), weights (n_in, n_out) chained from {n_in} "
                "inputs with biases (n_out,), pca_components (last n_out, nx), pca_mean, "
                "out_mean and out_scale (nx,)",
            )
        for name in ("in_scale", "out_scale"):
            if not np.all(np.asarray(getattr(self, name)) > 0):
                raise InvalidInputError(name, getattr(self, name), "positive scales")

    @property
    def n_decision(self) -> int:
        return int(self.out_mean.shape[0])

    def predict(self, params: FloatArray | JumpParams) -> FloatArray:
        """Decision vectors ``(n, nx)`` for parameter rows ``(n, 5)`` (or one JumpParams)."""
        if isinstance(params, JumpParams):
            params = params.to_array()[None, :]
        x = np.atleast_2d(np.asarray(params, dtype=float))
        if x.shape[1] != len(PARAM_NAMES):
            raise InvalidInputError("params", x.shape, f"(n, {len(PARAM_NAMES)})")
        a = (x - self.in_mean) / self.in_scale
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            a = a @ w + b
            if i < len(self.weights) - 1:
                a = np.tanh(a)
        z = a @ self.pca_components + self.pca_mean
        return np.asarray(z * self.out_scale + self.out_mean)

    def guess(self, params: JumpParams) -> FloatArray:
        return np.asarray(self.predict(params)[0], dtype=float)

    def check_problem(self, problem: Any) -> None:
        """Refuse a problem whose decision vector is not the one this model predicts."""
        cfg = problem.config
        want = (self.n_decision, self.metadata.get("n_takeoff"), self.metadata.get("n_flight"))
        have = (problem.n_decision, cfg.n_takeoff, cfg.n_flight)
        # A model trained before the landing phase predicts the vector up to touchdown; the
        # problem completes the landing from its heuristic (JumpProblem.solve).
        to_touchdown = getattr(problem, "n_decision_to_touchdown", problem.n_decision)
        if want[1:] == have[1:] and want[0] in (problem.n_decision, to_touchdown):
            return
        if want != have:
            raise ModelFileError(
                f"warm-start model predicts decision vectors of {want[0]} entries for "
                f"{want[1]}+{want[2]} knots; this problem has {have[0]} for {have[1]}+{have[2]}; "
                "retrain it (omnijump warmstart train)"
            )

    def save(self, path: str | Path) -> Path:
        arrays: dict[str, Any] = {
            "in_mean": self.in_mean,
            "in_scale": self.in_scale,
            "pca_components": self.pca_components,
            "pca_mean": self.pca_mean,
            "out_mean": self.out_mean,
            "out_scale": self.out_scale,
        }
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            arrays[f"w{i}"], arrays[f"b{i}"] = w, b
        meta = {**self.metadata, "layers": len(self.weights), "activation": "tanh"}
        return save_model_file(path, KIND, VERSION, arrays, meta)

    @classmethod
    def load(
        cls, path: str | Path | None = None, *, check_robot: str | None = "default"
    ) -> WarmStartModel:
        mf = open_model(path, "warmstart", KIND, VERSION, check_robot)
        layers = mf.meta("layers")
        if isinstance(layers, bool) or not isinstance(layers, int) or not 1 <= layers <= 64:
            raise ModelFileError(
                f"{mf.source}: layers {short_repr(layers)}, expected an integer in [1, 64]"
            )
        try:
            return cls(
                in_mean=mf.array("in_mean", 1),
                in_scale=mf.array("in_scale", 1),
                weights=tuple(mf.array(f"w{i}", 2) for i in range(layers)),
                biases=tuple(mf.array(f"b{i}", 1) for i in range(layers)),
                pca_components=mf.array("pca_components", 2),
                pca_mean=mf.array("pca_mean", 1),
                out_mean=mf.array("out_mean", 1),
                out_scale=mf.array("out_scale", 1),
                metadata=mf.metadata,
            )
        except InvalidInputError as exc:
            raise ModelFileError(f"{mf.source}: {exc}") from None


def load_solutions(
    source: str | Path, progress: Callable[[int, int], None] | None = None
) -> tuple[FloatArray, FloatArray]:
    """Parameters ``(n, 5)`` and optimal decision vectors ``(n, nx)`` of a dataset directory."""
    src = Path(source)
    if not src.is_dir():
        raise InvalidInputError("dataset", str(src), "a dataset directory (with solutions/)")
    table = read_rows(src)
    keep = table["has_solution"].to_numpy()
    idx = table["index"].to_numpy()[keep]
    params, xs = [], []
    for n, i in enumerate(idx):
        path = solution_path(src, int(i))
        try:
            with np.load(path, allow_pickle=False) as z:
                xs.append(np.asarray(z["solution_x"], dtype=float))
                params.append(np.asarray(z["params"], dtype=float))
        except (OSError, KeyError, ValueError) as exc:
            raise DatasetError(f"{path}: unreadable solution ({exc})") from None
        if progress is not None:
            progress(n + 1, len(idx))
    if not xs:
        raise DatasetError(f"{src}: no optimal solutions to learn from")
    sizes = {len(x) for x in xs}
    if len(sizes) != 1:
        raise DatasetError(f"{src}: solutions of different sizes {sorted(sizes)}")
    return np.array(params), np.array(xs)


@dataclass(frozen=True)
class WarmStartReport:
    model: WarmStartModel
    train_rows: int
    validation_rows: int
    validation_rmse: float  # standardised units, over all entries
    mean_guess_rmse: float  # the same for the mean solution (what learning must beat)
    train_time_s: float


def train_warmstart(
    params: FloatArray,
    solutions: FloatArray,
    *,
    n_takeoff: int,
    n_flight: int,
    components: int = 40,
    hidden: tuple[int, ...] = (128, 128),
    seed: int = 0,
    validation_fraction: float = 0.1,
    metadata: dict[str, Any] | None = None,
) -> WarmStartReport:
    from sklearn.decomposition import PCA
    from sklearn.model_selection import train_test_split
    from sklearn.neural_network import MLPRegressor

    t0 = time.perf_counter()
    check_seed(seed)
    x = np.asarray(params, dtype=float)
    y = np.asarray(solutions, dtype=float)
    if len(x) < 20 or len(y) != len(x):
        raise InvalidInputError("solutions", len(y), "at least 20 solved jumps, one per row")
    x_tr, x_va, y_tr, y_va = train_test_split(
        x, y, test_size=validation_fraction, random_state=seed
    )
    in_mean, in_scale = x_tr.mean(axis=0), x_tr.std(axis=0) + 1e-12
    out_mean = y_tr.mean(axis=0)
    # Entries fixed by the bounds (initial state, landing targets) have no spread: floor the
    # scale so they standardise to 0 instead of dividing by 0.
    out_scale = np.maximum(y_tr.std(axis=0), 1e-6)
    ys_tr = (y_tr - out_mean) / out_scale
    k = int(min(components, len(x_tr) - 1, y.shape[1]))
    pca = PCA(n_components=k, random_state=seed).fit(ys_tr)
    coef_tr = pca.transform(ys_tr)
    mlp = MLPRegressor(
        hidden_layer_sizes=hidden,
        activation="tanh",
        alpha=1e-4,
        max_iter=3000,
        early_stopping=True,
        n_iter_no_change=50,
        random_state=seed,
    ).fit((x_tr - in_mean) / in_scale, coef_tr)
    model = WarmStartModel(
        in_mean=in_mean,
        in_scale=in_scale,
        weights=tuple(np.asarray(w, dtype=float) for w in mlp.coefs_),
        biases=tuple(np.asarray(b, dtype=float) for b in mlp.intercepts_),
        pca_components=np.asarray(pca.components_, dtype=float),
        pca_mean=np.asarray(pca.mean_, dtype=float),
        out_mean=out_mean,
        out_scale=out_scale,
        metadata={
            "n_takeoff": n_takeoff,
            "n_flight": n_flight,
            "components": k,
            "hidden": list(hidden),
            "train_rows": len(x_tr),
            "robot_mjcf_sha256": robot_sha256(),
            "trained_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            **(metadata or {}),
        },
    )

    def rmse(pred: FloatArray) -> float:
        return float(np.sqrt(np.mean(((pred - y_va) / out_scale) ** 2)))

    return WarmStartReport(
        model=model,
        train_rows=len(x_tr),
        validation_rows=len(x_va),
        validation_rmse=rmse(model.predict(x_va)),
        mean_guess_rmse=rmse(np.broadcast_to(out_mean, y_va.shape)),
        train_time_s=time.perf_counter() - t0,
    )
