"""``omnijump demo``: the main job, end to end (`omnijump.demo.run_demo`), into a folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any


def register(commands: Any) -> None:
    parser = commands.add_parser("demo", help="run the main job and write a report folder")
    parser.add_argument(
        "--out", type=Path, default=Path("omnijump_demo"), help="folder for the demo's results"
    )
    parser.set_defaults(handler=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    """Run the omnijump demo and write its results to a folder."""
    # The demo loads everything (MuJoCo, CasADi, OMPL): not at ``omnijump --help``.
    from omnijump.demo import run_demo as demo

    result = demo(args.out, log=print)
    print(f"stand pose rendered: {result.stand_image.resolve()}")
    print(f"report: {result.report_path.resolve()}")
    for failure in result.failures:
        print(failure, file=sys.stderr)
    return 0 if result.ok else 1
