"""``omnijump warmstart``: train the learned warm starts of the jump optimisation."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from omnijump.cli.args import float_list
from omnijump.errors import InvalidInputError, check_seed
from omnijump.files import check_output_path


def register(commands: Any) -> None:
    ws = commands.add_parser("warmstart", help="learned warm starts of the jump optimisation")
    wsub = ws.add_subparsers(title="actions", metavar="ACTION", required=True)
    wtrain = wsub.add_parser(
        "train", help="fit the warm-start regressor on a dataset's optimal solutions"
    )
    wtrain.add_argument("data", type=Path, metavar="DIR", help="dataset directory")
    wtrain.add_argument("--out", type=Path, required=True, help="model file to write (.npz)")
    wtrain.add_argument("--components", type=int, default=40, help="PCA components")
    wtrain.add_argument("--hidden", default="128,128", help="MLP hidden layer sizes")
    wtrain.add_argument("--seed", type=int, default=0)
    wtrain.add_argument("--json", action="store_true", help="end with one JSON object")
    wtrain.set_defaults(handler=run_warm_train)


def run_warm_train(args: argparse.Namespace) -> int:
    # CasADi, scikit-learn and pyarrow: loaded for training, not at ``omnijump --help``.
    from omnijump.dataset import dataset_config, read_manifest
    from omnijump.jump import JumpProblem
    from omnijump.learn.warmstart import load_solutions, train_warmstart
    from omnijump.progress import Progress

    check_output_path(args.out, "--out", suffixes=(".npz",), any_case=False, inputs=(args.data,))
    sizes = float_list("--hidden", args.hidden)
    # Bounded: a layer of 10^12 units, or NaN of them, is no network to train.
    if not (1 <= len(sizes) <= 8 and all(1 <= v <= 4096 and v == int(v) for v in sizes)):
        raise InvalidInputError("--hidden", args.hidden, "1 to 8 layer sizes, integers in 1..4096")
    hidden = tuple(int(v) for v in sizes)
    if not 1 <= args.components <= 1000:
        raise InvalidInputError("--components", args.components, "an integer in 1..1000")
    check_seed(args.seed)  # before the solutions are read
    bar = Progress(1, "solutions")

    def step(done: int, total: int) -> None:
        bar.total = total
        if done % 200 == 0 or done == total:
            bar.step(done)

    params, xs = load_solutions(args.data, step)
    bar.close()
    cfg = dataset_config()
    problem_nx = JumpProblem(config=cfg).n_decision
    if xs.shape[1] != problem_nx:
        raise InvalidInputError(
            "DIR", str(args.data), f"solutions of {problem_nx} entries (this optimiser's)"
        )
    manifest = read_manifest(args.data) or {}
    report = train_warmstart(
        params,
        xs,
        n_takeoff=cfg.n_takeoff,
        n_flight=cfg.n_flight,
        components=args.components,
        hidden=hidden,
        seed=args.seed,
        metadata={"dataset": {"seed": manifest.get("seed"), "solutions": len(xs)}},
    )
    path = report.model.save(args.out)
    summary = {
        "model": str(path),
        "solutions": len(xs),
        "validation_rmse": report.validation_rmse,
        "mean_guess_rmse": report.mean_guess_rmse,
        "train_time_s": report.train_time_s,
    }
    print(
        f"warm start: {path} from {len(xs)} solutions; validation RMSE "
        f"{report.validation_rmse:.3f} (mean solution: {report.mean_guess_rmse:.3f}, "
        f"standardised units), {report.train_time_s:.1f} s"
    )
    if args.json:
        print(json.dumps(summary))
    return 0
