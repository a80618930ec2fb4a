"""``omnijump dataset``: generate the offline jump dataset (paper Section IV-B)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def register(commands: Any) -> None:
    group = commands.add_parser("dataset", help="the offline dataset of labelled jumps")
    sub = group.add_subparsers(title="actions", metavar="ACTION", required=True)
    gen = sub.add_parser(
        "generate",
        help="sample jumps uniformly, optimise, simulate and label them (resumable)",
        description="Rows go to DIR/shards/*.parquet, optimal trajectories to "
        "DIR/solutions/<index>.npz; rerun the same command to resume (docs/DATASET.md).",
    )
    gen.add_argument("--samples", type=int, required=True, help="number of samples N")
    gen.add_argument("--seed", type=int, default=0, help="sample i depends on (seed, i) only")
    gen.add_argument("--out", type=Path, required=True, help="dataset directory DIR")
    _workers(gen)
    gen.add_argument(
        "--region",
        choices=("full", "core"),
        default="full",
        help="parameter space sampled: the whole documented PARAM_RANGES (default, the paper's "
        "dataset) or the small CORE_REGION (quick trials and tests)",
    )
    gen.add_argument("--mjcf", type=Path, default=None, help="robot model (default: shipped)")
    gen.add_argument("--no-progress", action="store_true", help="no progress line")
    gen.add_argument("--json", action="store_true", help="end with one JSON object of results")
    gen.set_defaults(handler=run_generate)
    _register_boundary(sub)
    exp = sub.add_parser(
        "export",
        help="write a dataset's rows (no solutions) to one Parquet file, manifest in its metadata",
    )
    exp.add_argument("dir", type=Path, metavar="DIR", help="dataset directory")
    exp.add_argument("--out", type=Path, required=True, help="rows file (.parquet)")
    exp.set_defaults(handler=run_export)


def _workers(parser: Any) -> None:
    parser.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: all cores)"
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on this dask.distributed scheduler (tcp://host:8786) instead of locally",
    )
    parser.add_argument(
        "--scheduler-timeout",
        type=float,
        default=10.0,
        help="seconds to wait for the scheduler before giving up",
    )


def _register_boundary(sub: Any) -> None:
    bnd = sub.add_parser(
        "boundary",
        help="add rows where a classifier is least certain (active sampling, resumable)",
        description="Each row keeps, of --candidates uniform draws, the one whose decision "
        "value lies nearest the model's threshold; the rows are a batch of DIR's manifest. "
        "Rerun the same command to resume it (docs/DATASET.md).",
    )
    bnd.add_argument("dir", type=Path, metavar="DIR", help="dataset directory to extend")
    bnd.add_argument("--model", type=Path, required=True, help="classifier file (.npz)")
    bnd.add_argument("--samples", type=int, required=True, help="rows to add")
    bnd.add_argument("--candidates", type=int, default=64, help="uniform draws per row")
    _workers(bnd)
    bnd.add_argument("--mjcf", type=Path, default=None, help="robot model (default: shipped)")
    bnd.add_argument("--no-progress", action="store_true", help="no progress line")
    bnd.add_argument("--json", action="store_true", help="end with one JSON object of results")
    bnd.set_defaults(handler=run_boundary)


def _how(args: argparse.Namespace) -> dict[str, Any]:
    """Where and how the rows are computed: the flags `generate` and `boundary` share."""
    from omnijump.errors import InvalidInputError

    if not args.scheduler_timeout > 0:
        raise InvalidInputError("--scheduler-timeout", args.scheduler_timeout, "seconds > 0")
    return {
        "workers": args.workers,
        "scheduler": args.scheduler,
        "scheduler_timeout_s": args.scheduler_timeout,
        "mjcf_path": args.mjcf,
        "progress": not args.no_progress,
    }


def run_boundary(args: argparse.Namespace) -> int:
    import numpy as np

    from omnijump.dataset import extend, format_result
    from omnijump.errors import InvalidInputError
    from omnijump.learn.boundary import choose_boundary

    how = _how(args)
    if not args.model.is_file():
        raise InvalidInputError("--model", str(args.model), "an existing classifier file")
    chosen = choose_boundary(args.dir, args.model, args.samples, args.candidates)
    gap = np.abs(chosen.decision - chosen.about["model_threshold"])
    print(
        f"boundary round {chosen.about['round']}: {len(gap)} rows, each the nearest of "
        f"{args.candidates} draws to the threshold (|decision - threshold| median "
        f"{np.median(gap):.3f}, max {gap.max():.3f})",
        flush=True,
    )
    result = extend(args.dir, chosen.params, chosen.about, **how)
    print(format_result(result))
    if args.json:
        print(json.dumps({**result.to_dict(), "round": chosen.about["round"]}))
    return 0


def run_generate(args: argparse.Namespace) -> int:
    from omnijump.dataset import format_result, generate
    from omnijump.jump import CORE_REGION, PARAM_RANGES

    ranges = CORE_REGION if args.region == "core" else PARAM_RANGES
    result = generate(args.out, args.samples, args.seed, ranges=ranges, **_how(args))
    print(format_result(result))
    if args.json:
        print(json.dumps(result.to_dict()))
    return 0


def run_export(args: argparse.Namespace) -> int:
    from omnijump.dataset import export_rows

    path, rows = export_rows(args.dir, args.out)
    print(f"dataset: {rows} rows of {args.dir} written to {path}")
    return 0
