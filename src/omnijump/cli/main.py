"""The ``omnijump`` command: entry point, sub-commands and error handling.

User mistakes (a bad argument, a missing file) end with one ``omnijump: error: ...`` line on
stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Sequence

from omnijump import __version__
from omnijump.cli import (
    bench,
    classifier,
    dataset,
    demo,
    execute,
    jump,
    plan,
    robot,
    run,
    terrain,
    view,
    walk,
    warmstart,
)
from omnijump.cli.args import user_message
from omnijump.errors import OmnijumpError

EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a killed writer


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="omnijump",
        description="Quadruped motion planning with omnidirectional jumps (Mini Cheetah, MuJoCo).",
    )
    parser.add_argument("--version", action="version", version=f"omnijump {__version__}")
    commands = parser.add_subparsers(title="commands", metavar="COMMAND", required=True)
    demo.register(commands)
    robot.register(commands)
    jump.register(commands)
    jump.register_select(commands)
    bench.register(commands)
    terrain.register(commands)
    dataset.register(commands)
    classifier.register(commands)
    warmstart.register(commands)
    plan.register(commands)
    walk.register(commands)
    execute.register(commands)
    view.register(commands)
    run.register(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    """Run the CLI; exits 0 on success, 1 when a self-check fails, 2 on a user error."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # ``jump`` takes the five jump parameters as required options, so ``jump select`` is
    # its own parser under another name.
    if argv[:2] == ["jump", "select"]:
        argv = ["jump-select", *argv[2:]]
    args = build_parser().parse_args(argv)
    # A write past ``ulimit -f`` must fail with EFBIG (an error line naming the file), not
    # kill the process: the interpreter ignores SIGXFSZ, an embedding one may not.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        code = int(args.handler(args))
    except OmnijumpError as exc:
        print(f"omnijump: error: {user_message(exc, argv[0])}", file=sys.stderr)
        sys.exit(EXIT_USER_ERROR)
    except KeyboardInterrupt:
        print("omnijump: interrupted", file=sys.stderr)
        sys.exit(EXIT_INTERRUPTED)
    except BrokenPipeError:
        # The reader went away (``omnijump ... | head``): stop quietly, as Unix tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        sys.exit(EXIT_BROKEN_PIPE)
    sys.exit(code)
