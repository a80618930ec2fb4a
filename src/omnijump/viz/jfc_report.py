"""The classifier's report: metrics on the training rows and fresh test rows (by default the
shipped seeds 1, 2 and 3, pooled, as `omnijump bench jfc` measures it), the slices of its
feasible set (paper Fig. 5) and its ROC, as ``report.md`` with pictures and JSON."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from omnijump.files import atomic_write_text, check_output_path
from omnijump.jump.params import JumpParams
from omnijump.learn.jfc import JFC, evaluate, load_labelled
from omnijump.learn.modelfile import shipped_path
from omnijump.learn.report import (
    TestData,
    load_test_sets,
    mirror_gap,
    query_time_us,
    train_seed_of,
)
from omnijump.viz.jfc_plot import plot_roc, plot_slices


def write_report(
    out: str | Path,
    *,
    model_path: str | Path | None = None,
    train_data: str | Path | None = None,
    test_data: TestData = None,
    centre: tuple[float, ...] = (0.2, 0.3, 0.0, 0.3, 0.0),
) -> dict[str, Any]:
    folder = check_output_path(out, "out", folder=True)
    model = JFC.load(model_path)
    centre_params = JumpParams(*centre)
    x_tr, y_tr, _ = load_labelled(train_data or shipped_path("train_rows"))
    sets = load_test_sets(test_data, train_seed_of(model))
    x_te = np.concatenate([a for a, _, _ in sets])
    y_te = np.concatenate([b for _, b, _ in sets])
    test = evaluate(model, x_te, y_te)
    train = evaluate(model, x_tr, y_tr)
    slices = plot_slices(model, centre_params, folder / "slices.png", points=(x_tr, y_tr))
    roc = plot_roc(
        {"test": (model.decision(x_te), y_te), "training rows": (model.decision(x_tr), y_tr)},
        folder / "roc.png",
    )
    summary: dict[str, Any] = {
        "model": str(model_path or "shipped"),
        "support_vectors": model.n_support,
        "threshold": model.threshold,
        "feature_mode": model.feature_mode,
        "test_sources": [str(i.get("source")) for _, _, i in sets],
        "test_seeds": [i.get("seed") for _, _, i in sets],
        "test": test.to_dict(),
        "training_rows": train.to_dict(),
        "training_metrics": model.metadata.get("metrics"),
        "mirror_gap_max": mirror_gap(model, x_te),
        "query_us_per_point": query_time_us(model),
        "slices": str(slices),
        "roc": str(roc),
    }
    atomic_write_text(folder / "metrics.json", json.dumps(summary, indent=2) + "\n")
    t = summary["test"]
    md = [
        "# Jump feasibility classifier report",
        "",
        f"Model: `{summary['model']}`, {model.n_support} support vectors, features "
        f"`{model.feature_mode}`, threshold {model.threshold:.3f}.",
        "",
        "| set | rows | balanced accuracy | false-feasible | false-infeasible | ROC AUC |",
        "|---|---|---|---|---|---|",
    ]
    seeds = ", ".join(str(v) for v in summary["test_seeds"] if v is not None)
    fresh = f"fresh rows (seeds {seeds})" if seeds else "fresh rows"
    for name, m in ((fresh, test.to_dict()), ("training rows", train.to_dict())):
        md.append(
            f"| {name} | {m['samples']} | {100 * m['balanced_accuracy']:.1f} % | "
            f"{100 * m['false_feasible_rate']:.1f} % | {100 * m['false_infeasible_rate']:.1f} % "
            f"| {m['roc_auc']:.3f} |"
        )
    md += [
        "",
        f"Mirror symmetry: largest |decision(x) - decision(mirror x)| over the test set "
        f"{summary['mirror_gap_max']:.2e}. Query: {summary['query_us_per_point']:.2f} us per "
        "point in batches of 10,000.",
        "",
        f"Of the test jumps called feasible, {100 * t['feasible_but_failed_share']:.1f} % failed.",
        "",
        "![slices](slices.png)",
        "",
        "![roc](roc.png)",
        "",
    ]
    report = folder / "report.md"
    atomic_write_text(report, "\n".join(md))
    summary["report"] = str(report)
    return summary
