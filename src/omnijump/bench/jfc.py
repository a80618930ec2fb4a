"""``omnijump bench jfc``: the classifier's accuracy on fresh samples and its query cost.

The test set is a dataset drawn with another seed than the training set (by default the
shipped seed-1 rows), so its samples are new to the classifier.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omnijump.bench.common import machine_info
from omnijump.errors import check_count
from omnijump.learn.jfc import JFC, evaluate, load_labelled, metrics
from omnijump.learn.modelfile import shipped_path
from omnijump.learn.report import mirror_gap, query_time_us


def bench_jfc(
    model_path: str | Path | None = None, test_data: str | Path | None = None, batch: int = 10_000
) -> dict[str, Any]:
    # Ten million points a query are 1.5 GB of features: past that a batch measures swap.
    check_count("batch", batch, 1, 10_000_000)
    model = JFC.load(model_path)
    x, y, info = load_labelled(test_data or shipped_path("test_rows"))
    m = evaluate(model, x, y)
    # The same SVM at its own boundary (threshold 0), before the conservative shift: what
    # the shift costs in feasible jumps and buys in failures let through.
    at_zero = metrics(model.decision(x), y, 0.0)
    train_seed = (model.metadata.get("dataset") or {}).get("seed")
    return {
        **m.to_dict(),
        "test_samples": m.samples,
        "test_source": str(info.get("source")),
        "test_seed": info.get("seed"),
        "train_seed": train_seed,
        "support_vectors": model.n_support,
        "query_us_per_point": query_time_us(model, batch=batch),
        "query_batch": batch,
        "mirror_gap_max": mirror_gap(model, x),
        "threshold": model.threshold,
        "at_threshold_0": at_zero.to_dict(),
        "machine": machine_info(),
    }


def format_jfc(r: dict[str, Any]) -> str:
    m = r["machine"]
    return "\n".join(
        [
            f"jump feasibility classifier on {r['test_samples']} fresh samples "
            f"(seed {r['test_seed']}; trained on seed {r['train_seed']}), "
            f"{r['positives']} of them feasible",
            f"  balanced accuracy {100 * r['balanced_accuracy']:.2f} % (target >= 95 %), "
            f"false-feasible {100 * r['false_feasible_rate']:.2f} % (target <= 3 %), "
            f"false-infeasible {100 * r['false_infeasible_rate']:.2f} %, "
            f"ROC AUC {r['roc_auc']:.3f}",
            f"  of the jumps called feasible {100 * r['feasible_but_failed_share']:.1f} % failed "
            f"(threshold {r['threshold']:.3f}); at the SVM's own boundary 0: balanced accuracy "
            f"{100 * r['at_threshold_0']['balanced_accuracy']:.2f} %, false-feasible "
            f"{100 * r['at_threshold_0']['false_feasible_rate']:.2f} %",
            f"  query {r['query_us_per_point']:.2f} us per point in batches of {r['query_batch']} "
            f"(target <= 5 us), {r['support_vectors']} support vectors; mirror gap "
            f"{r['mirror_gap_max']:.1e}",
            f"  machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['date_utc']}",
        ]
    )
