"""``omnijump classifier``: train, query and picture the jump feasibility classifier."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from omnijump.cli.args import float_list
from omnijump.errors import InvalidInputError, check_seed
from omnijump.files import check_output_path
from omnijump.learn.jfc import DEFAULT_CENTRES, DEFAULT_MAX_FALSE_FEASIBLE

PARAM_FLAGS = (
    ("--h-obs", "h_obs_m", "step height h_obs (m)"),
    ("--d-i", "d_i_m", "initial CoM distance to the edge d_i (m)"),
    ("--psi-i", "psi_i_rad", "initial yaw to the edge psi_i (rad)"),
    ("--d-f", "d_f_m", "final CoM distance past the edge d_f (m)"),
    ("--psi-f", "psi_f_rad", "final yaw psi_f (rad)"),
)


def register(commands: Any) -> None:
    group = commands.add_parser("classifier", help="the jump feasibility classifier (JFC)")
    sub = group.add_subparsers(title="actions", metavar="ACTION", required=True)

    train = sub.add_parser(
        "train",
        help="fit the JFC (RBF SVM, cross-validated) on a labelled dataset",
        description="DATA is a dataset directory (omnijump dataset generate) or a rows file "
        "(omnijump dataset export). A stratified share is held out and reported.",
    )
    train.add_argument("data", type=Path, metavar="DATA", help="dataset directory or .parquet")
    train.add_argument("--out", type=Path, required=True, help="model file to write (.npz)")
    train.add_argument("--features", choices=("mirror", "raw"), default="mirror")
    train.add_argument(
        "--rows",
        choices=("all", "uniform"),
        default="all",
        help="all rows, or the uniform samples alone (no boundary batches)",
    )
    train.add_argument("--seed", type=int, default=0, help="seed of the splits")
    train.add_argument("--holdout", type=float, default=0.2, help="share held out for testing")
    train.add_argument(
        "--max-false-feasible",
        type=float,
        default=DEFAULT_MAX_FALSE_FEASIBLE,
        help="share of failed jumps the threshold may let through, on cross-validation "
        f"(default {DEFAULT_MAX_FALSE_FEASIBLE:g})",
    )
    train.add_argument(
        "--centres",
        type=int,
        default=DEFAULT_CENTRES,
        help="an SVM with more support vectors has its decision refitted on this many "
        f"centres, for a faster query (default {DEFAULT_CENTRES}; 0: keep the SVM)",
    )
    train.add_argument(
        "--stance",
        choices=("exact", "learned"),
        default="exact",
        help="exact: the take-off stance checked as the optimiser does, the SVM fitted to the "
        "rest; learned: the SVM judges every jump (the paper's)",
    )
    train.add_argument(
        "--coarse-rows",
        type=int,
        default=3000,
        help="rows of the coarse grid search (a stratified subsample); the best setting's "
        "3 x 3 neighbourhood is then searched on every training row",
    )
    train.add_argument("--c-grid", default=None, help="SVM C values tried (comma-separated)")
    train.add_argument("--gamma-grid", default=None, help="RBF gamma values tried")
    train.add_argument("--json", action="store_true", help="end with one JSON object of results")
    train.set_defaults(handler=run_train)

    pred = sub.add_parser("predict", help="is this jump feasible? (one parameter set)")
    for flag, _name, text in PARAM_FLAGS:
        pred.add_argument(flag, type=float, required=True, help=text)
    pred.add_argument("--model", type=Path, default=None, help="model file (default: shipped)")
    pred.add_argument("--json", action="store_true", help="end with one JSON object")
    pred.set_defaults(handler=run_predict)

    rep = sub.add_parser(
        "report", help="slices of the feasible set (paper Fig. 5), ROC and metrics, in a folder"
    )
    rep.add_argument("--out", type=Path, required=True, help="folder to write")
    rep.add_argument("--model", type=Path, default=None, help="model file (default: shipped)")
    rep.add_argument("--train-data", type=Path, default=None, help="default: shipped rows")
    rep.add_argument(
        "--test-data",
        type=Path,
        nargs="+",
        default=None,
        help="one dataset or more, pooled (default: the shipped fresh rows of seeds 1, 2 and 3)",
    )
    rep.add_argument(
        "--centre",
        default="0.2,0.3,0,0.3,0",
        help="slice centre h_obs,d_i,psi_i,d_f,psi_f (default 0.2,0.3,0,0.3,0)",
    )
    rep.add_argument("--json", action="store_true", help="end with one JSON object")
    rep.set_defaults(handler=run_report)

    fld = sub.add_parser(
        "field",
        help="the classifier's boundary as a signed distance field, for the robust selection",
    )
    fld.add_argument("--out", type=Path, required=True, help="field file to write (.npz)")
    fld.add_argument("--model", type=Path, default=None, help="model file (default: shipped)")
    # Defaults are the robust selection's (NoiseScale()): a field in other sigmas is refused
    # by JumpSelector, so a rounded default here made the regenerated field unusable.
    fld.add_argument(
        "--sigma-d-m", type=float, default=None, help="one sigma of distance noise (m; 0.03)"
    )
    fld.add_argument(
        "--sigma-yaw-rad", type=float, default=None, help="one sigma of yaw noise (rad; 5 deg)"
    )
    fld.add_argument("--json", action="store_true", help="end with one JSON object")
    fld.set_defaults(handler=run_field)


def run_train(args: argparse.Namespace) -> int:
    from omnijump.learn.jfc import (
        DEFAULT_C_GRID,
        DEFAULT_GAMMA_GRID,
        load_labelled,
        train_jfc,
        uniform_mask,
    )
    from omnijump.learn.stance import StanceCheck

    check_output_path(args.out, "--out", suffixes=(".npz",), any_case=False, inputs=(args.data,))
    for flag, value in (
        ("--holdout", args.holdout),
        ("--max-false-feasible", args.max_false_feasible),
    ):
        if not 0.0 <= value < 1.0:
            raise InvalidInputError(flag, value, "a share in [0, 1)")
    c_grid = DEFAULT_C_GRID if args.c_grid is None else float_list("--c-grid", args.c_grid)
    g_grid = (
        DEFAULT_GAMMA_GRID
        if args.gamma_grid is None
        else float_list("--gamma-grid", args.gamma_grid)
    )
    if min(c_grid) <= 0 or min(g_grid) <= 0:
        raise InvalidInputError("--c-grid/--gamma-grid", (c_grid, g_grid), "positive numbers")
    if args.centres < 0:
        raise InvalidInputError("--centres", args.centres, "a count >= 0 (0: keep the SVM)")
    check_seed(args.seed)  # before the data is read
    x, y, info = load_labelled(args.data, args.rows)
    report = train_jfc(
        x,
        y,
        seed=args.seed,
        feature_mode=args.features,
        c_grid=c_grid,
        gamma_grid=g_grid,
        holdout_fraction=args.holdout,
        max_false_feasible=args.max_false_feasible,
        coarse_rows=args.coarse_rows,
        stance=StanceCheck.for_robot() if args.stance == "exact" else None,
        # With boundary batches among the rows, the threshold is set on the uniform draws.
        threshold_rows=uniform_mask(args.data) if args.rows == "all" else None,
        centres=args.centres or None,
        metadata={"dataset": {k: v for k, v in info.items() if k != "source"}},
        progress=lambda msg: print(f"  {msg}", flush=True),
    )
    path = report.model.save(args.out)
    summary = {
        "model": str(path),
        "rows": len(y),
        "feasible_rows": int(y.sum()),
        "support_vectors": report.model.n_support,
        "reduced_set": report.model.metadata["reduced_set"],
        "C": report.model.metadata["C"],
        "gamma": report.model.gamma,
        "threshold": report.model.threshold,
        "train_time_s": report.train_time_s,
        "cv": report.cv_metrics.to_dict(),
        "holdout": None if report.holdout_metrics is None else report.holdout_metrics.to_dict(),
        "calibration": report.model.metadata["calibration"],
        "row_set": args.rows,
        "stance": args.stance,
    }
    hold = report.holdout_metrics
    print(
        f"classifier: {path} from {len(y)} rows ({int(y.sum())} feasible), "
        f"{report.model.n_support} support vectors, C={summary['C']:g}, "
        f"gamma={report.model.gamma:g}, threshold {report.model.threshold:.3f}, "
        f"{report.train_time_s:.1f} s"
    )
    for name, m in (("cv", report.cv_metrics), ("holdout", hold)):
        if m is not None:
            print(
                f"  {name:<8} balanced accuracy {100 * m.balanced_accuracy:.1f} %, "
                f"false-feasible {100 * m.false_feasible_rate:.1f} %, false-infeasible "
                f"{100 * m.false_infeasible_rate:.1f} %, ROC AUC {m.roc_auc:.3f} (n={m.samples})"
            )
    cal = summary["calibration"]
    print(
        f"  calibrated P(feasible): Platt a={cal['a']:.3f} b={cal['b']:.3f}, "
        f"Brier {cal['brier_cv']:.4f} on cross-validation"
    )
    if args.json:
        print(json.dumps(summary))
    return 0


def run_predict(args: argparse.Namespace) -> int:
    import numpy as np

    from omnijump.jump.params import JumpParams
    from omnijump.learn.jfc import JFC

    params = JumpParams(**{name: getattr(args, name_attr(flag)) for flag, name, _ in PARAM_FLAGS})
    model = JFC.load(args.model)
    x = params.to_array()[None, :]
    decision = float(model.decision(x)[0])
    feasible = bool(model.feasible(x)[0])
    in_range = params.in_range(model.param_ranges)
    # Models trained before calibration have no probability; their answer stands without.
    calibrated = "calibration" in model.metadata
    probability = float(model.probability(x)[0]) if calibrated else None
    print(
        f"jump {params.to_dict()}: {'feasible' if feasible else 'infeasible'} "
        f"(decision {decision:.3f}, threshold {model.threshold:.3f}"
        + ("" if probability is None else f", P(feasible) {probability:.2f}")
        + f"{'' if in_range else ', outside the trained parameter ranges'})"
    )
    if args.json:
        out = {
            "params": params.to_dict(),
            "in_range": bool(in_range),
            "threshold": model.threshold,
            "feasible": feasible,
            "decision": decision if np.isfinite(decision) else None,
            "probability": probability,
        }
        print(json.dumps(out))
    return 0


def name_attr(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


def run_report(args: argparse.Namespace) -> int:
    from omnijump.viz.jfc_report import write_report

    centre = float_list("--centre", args.centre, 5)
    summary = write_report(
        args.out,
        model_path=args.model,
        train_data=args.train_data,
        test_data=args.test_data,
        centre=centre,
    )
    print(f"classifier report: {summary['report']}")
    if args.json:
        print(json.dumps(summary))
    return 0


def run_field(args: argparse.Namespace) -> int:
    import sys
    import time

    from omnijump.learn.jfc import JFC
    from omnijump.robust import NoiseScale, build_field

    check_output_path(args.out, "--out", suffixes=(".npz",), any_case=False, inputs=(args.model,))
    default = NoiseScale()
    noise = NoiseScale(
        default.sigma_d_m if args.sigma_d_m is None else args.sigma_d_m,
        default.sigma_yaw_rad if args.sigma_yaw_rad is None else args.sigma_yaw_rad,
    )
    model = JFC.load(args.model)
    t0 = time.perf_counter()

    def progress(done: int, total: int) -> None:
        rate = done / max(time.perf_counter() - t0, 1e-9)
        print(
            f"\r  {done}/{total} height slices, {rate:.2f}/s, ETA {(total - done) / rate:.0f} s",
            end="",
            file=sys.stderr,
            flush=True,
        )

    field = build_field(model, noise, progress=progress)
    print(file=sys.stderr)
    path = field.save(args.out)
    shape = " x ".join(str(a.n) for a in field.axes)
    print(
        f"distance field {shape} ({noise.to_dict()}) "
        f"in {field.metadata['build_time_s']:.1f} s: {path}"
    )
    if args.json:
        print(json.dumps({"out": str(path), "shape": [a.n for a in field.axes], **field.metadata}))
    return 0
