"""Pictures of the jump feasibility classifier: 2-D slices of J_P (paper Fig. 5) and its ROC."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np

from omnijump.files import atomic_write, check_output_path
from omnijump.geometry import FloatArray
from omnijump.jump.params import PARAM_NAMES, JumpParams
from omnijump.learn.jfc import JFC

# The four slices drawn: pairs of parameters, the other three held at the slice's centre.
SLICES = (
    ("d_i_m", "psi_i_rad"),
    ("d_f_m", "psi_f_rad"),
    ("psi_i_rad", "psi_f_rad"),
    ("h_obs_m", "d_i_m"),
)
_LABELS = {
    "h_obs_m": "h_obs (m)",
    "d_i_m": "d_i (m)",
    "psi_i_rad": "psi_i (rad)",
    "d_f_m": "d_f (m)",
    "psi_f_rad": "psi_f (rad)",
}


def _check_png(path: str | Path) -> Path:
    return check_output_path(path, "out", suffixes=(".png",))


def plot_slices(
    model: JFC,
    centre: JumpParams,
    out_path: str | Path,
    points: tuple[FloatArray, np.ndarray] | None = None,
    band: float = 0.15,
    resolution: int = 121,
) -> Path:
    """Four slices of the feasible set through ``centre``, with nearby labelled samples.

    A sample is drawn on a slice when its three other parameters are within ``band`` of the
    centre's, each as a share of its range (the slices are thin cuts of a 5-D set).
    """
    out = _check_png(out_path)
    ranges = model.param_ranges
    c = centre.to_array()
    fig, axes = plt.subplots(2, 2, figsize=(11, 9), constrained_layout=True)
    for ax, (px, py) in zip(axes.ravel(), SLICES, strict=True):
        ix, iy = PARAM_NAMES.index(px), PARAM_NAMES.index(py)
        gx = np.linspace(*ranges[px], resolution)
        gy = np.linspace(*ranges[py], resolution)
        X, Y = np.meshgrid(gx, gy)
        grid = np.tile(c, (X.size, 1))
        grid[:, ix], grid[:, iy] = X.ravel(), Y.ravel()
        dec = (model.decision(grid) - model.threshold).reshape(X.shape)
        ax.contourf(X, Y, dec, levels=[0, np.inf], colors=["#f4a261"], alpha=0.55)
        ax.contour(X, Y, dec, levels=[0], colors=["#c1502e"], linewidths=1.5)
        if points is not None:
            x, y = points
            span = np.array([ranges[n][1] - ranges[n][0] for n in PARAM_NAMES])
            others = [i for i in range(len(PARAM_NAMES)) if i not in (ix, iy)]
            near = np.all(np.abs(x[:, others] - c[others]) <= band * span[others], axis=1)
            ok, bad = near & y, near & ~y
            ax.scatter(x[ok, ix], x[ok, iy], s=14, c="#2a9d8f", label=f"landed ({ok.sum()})")
            ax.scatter(
                x[bad, ix], x[bad, iy], s=14, c="#6c757d", marker="x", label=f"failed ({bad.sum()})"
            )
            ax.legend(loc="upper right", fontsize=8)
        ax.plot(c[ix], c[iy], marker="*", ms=14, c="k")
        held = ", ".join(f"{n}={c[i]:.2f}" for i, n in enumerate(PARAM_NAMES) if i not in (ix, iy))
        ax.set_title(f"J_P slice ({held})", fontsize=10)
        ax.set_xlabel(_LABELS[px])
        ax.set_ylabel(_LABELS[py])
    fig.suptitle("Jump feasibility classifier: feasible set J_P (orange) and nearby samples")
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    return out


def plot_roc(curves: dict[str, tuple[FloatArray, np.ndarray]], out_path: str | Path) -> Path:
    """ROC curves of decision values against labels, one per named evaluation set."""
    from sklearn.metrics import roc_auc_score, roc_curve

    out = _check_png(out_path)
    fig, ax = plt.subplots(figsize=(5.5, 5), constrained_layout=True)
    for name, (dec, y) in curves.items():
        if 0 < int(np.sum(y)) < len(y):
            fpr, tpr, _ = roc_curve(y, dec)
            ax.plot(fpr, tpr, label=f"{name} (AUC {roc_auc_score(y, dec):.3f}, n={len(y)})")
    ax.plot([0, 1], [0, 1], "k:", lw=0.8)
    ax.set_xlabel("false-feasible rate (failed jumps called feasible)")
    ax.set_ylabel("true-feasible rate")
    ax.set_title("JFC ROC")
    ax.legend(loc="lower right", fontsize=8)
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    return out
