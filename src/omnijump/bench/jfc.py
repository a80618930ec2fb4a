"""``omnijump bench jfc``: the classifier's accuracy on fresh samples and its query cost.

The test set is one or more datasets drawn with other seeds than the training set (by
default the shipped seed-1, seed-2 and seed-3 rows, 3,000 samples), so its samples are new to the
classifier. The figures are over the pooled rows, with 95 % intervals, and per set: on 1,000
samples one failed jump called feasible moves the balanced accuracy by 0.1-0.2 points, and
two sets of the same size have differed by 2 points in false-feasible rate.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from omnijump.bench.common import machine_info
from omnijump.bench.margin import wilson_interval
from omnijump.errors import check_count
from omnijump.learn.jfc import (
    JFC,
    Metrics,
    conservative_threshold,
    evaluate,
    metrics,
)
from omnijump.learn.report import (
    TestData,
    load_test_sets,
    mirror_gap,
    query_time_us,
    train_seed_of,
)


def bench_jfc(
    model_path: str | Path | None = None, test_data: TestData = None, batch: int = 10_000
) -> dict[str, Any]:
    """The classifier of ``model_path`` (default: shipped) on the rows of ``test_data`` (one
    dataset or several, pooled; default: the shipped test rows of seeds 1, 2 and 3)."""
    # Ten million points a query are 1.5 GB of features: past that a batch measures swap.
    check_count("batch", batch, 1, 10_000_000)
    model = JFC.load(model_path)
    train_seed = train_seed_of(model)
    sets = load_test_sets(test_data, train_seed)
    x = np.concatenate([s[0] for s in sets])
    y = np.concatenate([s[1] for s in sets])
    info = sets[0][2]
    m = evaluate(model, x, y)
    # The same SVM at its own boundary (threshold 0), before the conservative shift: what
    # the shift costs in feasible jumps and buys in failures let through.
    dec = model.decision(x)
    at_zero = metrics(dec, y, 0.0)
    # What the ranking allows: the best balanced accuracy of any threshold that keeps the
    # fresh set's false-feasible rate within the target (a threshold read off the test set,
    # so not a figure of the model: it says how much is the threshold's and how much the
    # SVM's).
    oracle = metrics(dec, y, conservative_threshold(dec, y, FALSE_FEASIBLE_TARGET))
    up = x[:, 0] >= 0.0
    by_direction = {
        name: metrics(dec[sel], y[sel], model.threshold).to_dict()
        for name, sel in (("up", up), ("down", ~up))
        if sel.sum() > 0 and 0 < y[sel].sum() < sel.sum()
    }
    return {
        **m.to_dict(),
        **_intervals(m),
        "test_samples": m.samples,
        "test_source": str(info.get("source")) if len(sets) == 1 else None,
        "test_seed": info.get("seed") if len(sets) == 1 else None,
        "test_sources": [str(s[2].get("source")) for s in sets],
        "test_seeds": [s[2].get("seed") for s in sets],
        "by_test_set": [
            {
                "source": str(i.get("source")),
                "seed": i.get("seed"),
                **evaluate(model, a, b).to_dict(),
            }
            for a, b, i in sets
        ],
        "train_seed": train_seed,
        "support_vectors": model.n_support,
        "query_us_per_point": query_time_us(model, batch=batch),
        "query_batch": batch,
        "mirror_gap_max": mirror_gap(model, x),
        "threshold": model.threshold,
        "at_threshold_0": at_zero.to_dict(),
        "best_threshold_at_target": {
            "false_feasible_target": FALSE_FEASIBLE_TARGET,
            **oracle.to_dict(),
        },
        "by_direction": by_direction,
        "calibration": _calibration(model, x, y),
        "machine": machine_info(),
    }


def _intervals(m: Metrics) -> dict[str, list[float]]:
    """95 % intervals: Wilson's for the false-feasible rate; for the balanced accuracy the
    normal approximation of the mean of the two independent rates (true-feasible over the
    feasible jumps, true-infeasible over the failed ones)."""
    pos, neg = m.true_feasible + m.false_infeasible, m.false_feasible + m.true_infeasible
    tpr, tnr = m.true_feasible / max(1, pos), m.true_infeasible / max(1, neg)
    se = 0.5 * math.sqrt(tpr * (1 - tpr) / max(1, pos) + tnr * (1 - tnr) / max(1, neg))
    ba = m.balanced_accuracy
    return {
        "balanced_accuracy_interval_95": [max(0.0, ba - 1.96 * se), min(1.0, ba + 1.96 * se)],
        "false_feasible_rate_interval_95": list(wilson_interval(m.false_feasible, neg)),
    }


FALSE_FEASIBLE_TARGET = 0.03  # issue 24's target on fresh samples
RELIABILITY_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)


def _calibration(model: JFC, x: Any, y: Any) -> dict[str, Any] | None:
    """Brier score and reliability of the calibrated P(feasible) on the fresh samples."""
    if "calibration" not in model.metadata:
        return None  # a model trained before calibration
    p = model.probability(x)
    bins = []
    for lo, hi in itertools.pairwise(RELIABILITY_BINS):
        inside = (p >= lo) & ((p < hi) if hi < 1.0 else (p <= hi))
        n = int(inside.sum())
        bins.append(
            {
                "p_range": [lo, hi],
                "samples": n,
                "mean_p": float(p[inside].mean()) if n else None,
                "feasible_share": float(y[inside].mean()) if n else None,
            }
        )
    return {
        "brier": float(np.mean((p - y) ** 2)),
        "brier_base_rate": float(np.mean((y.mean() - y) ** 2)),
        "bins": bins,
    }


def format_jfc(r: dict[str, Any]) -> str:
    m = r["machine"]
    return "\n".join(
        [
            f"jump feasibility classifier on {r['test_samples']} fresh samples "
            f"(seed{'s' if len(r['test_seeds']) > 1 else ''} "
            f"{', '.join(str(s) for s in r['test_seeds'])}; trained on seed {r['train_seed']}), "
            f"{r['positives']} of them feasible",
            f"  balanced accuracy {100 * r['balanced_accuracy']:.2f} % "
            f"[{_pct(r['balanced_accuracy_interval_95'])}] (target >= 95 %), "
            f"false-feasible {100 * r['false_feasible_rate']:.2f} % "
            f"[{_pct(r['false_feasible_rate_interval_95'])}] (target <= 3 %), "
            f"false-infeasible {100 * r['false_infeasible_rate']:.2f} %, "
            f"ROC AUC {r['roc_auc']:.3f}",
            f"  of the jumps called feasible {100 * r['feasible_but_failed_share']:.1f} % failed "
            f"(threshold {r['threshold']:.3f}); at the SVM's own boundary 0: balanced accuracy "
            f"{100 * r['at_threshold_0']['balanced_accuracy']:.2f} %, false-feasible "
            f"{100 * r['at_threshold_0']['false_feasible_rate']:.2f} %",
            f"  query {r['query_us_per_point']:.2f} us per point in batches of {r['query_batch']} "
            f"(target <= 5 us), {r['support_vectors']} support vectors; mirror gap "
            f"{r['mirror_gap_max']:.1e}",
            f"  best threshold read off this set for false-feasible <= "
            f"{100 * r['best_threshold_at_target']['false_feasible_target']:.0f} %: balanced "
            f"accuracy {100 * r['best_threshold_at_target']['balanced_accuracy']:.2f} % "
            "(what the ranking allows)",
            *(
                f"  seed {t['seed']} alone ({t['samples']} samples): balanced accuracy "
                f"{100 * t['balanced_accuracy']:.2f} %, false-feasible "
                f"{100 * t['false_feasible_rate']:.2f} %"
                for t in (r["by_test_set"] if len(r["by_test_set"]) > 1 else [])
            ),
            *(
                f"  jumps {k}: balanced accuracy {100 * v['balanced_accuracy']:.2f} %, "
                f"false-feasible {100 * v['false_feasible_rate']:.2f} % (n={v['samples']})"
                for k, v in r["by_direction"].items()
            ),
            *(
                []
                if r["calibration"] is None
                else [
                    f"  calibrated P(feasible): Brier {r['calibration']['brier']:.4f} (base rate "
                    f"{r['calibration']['brier_base_rate']:.4f}); by bin, mean P / feasible "
                    "share: "
                    + ", ".join(
                        f"{b['mean_p']:.2f}/{b['feasible_share']:.2f} (n={b['samples']})"
                        for b in r["calibration"]["bins"]
                        if b["samples"]
                    )
                ]
            ),
            f"  machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['date_utc']}",
        ]
    )


def _pct(interval: list[float]) -> str:
    return f"{100 * interval[0]:.1f}, {100 * interval[1]:.1f}"
