"""``omnijump view``: a scene, a plan, a jump or a run in 3-D, in a browser (viser)."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path
from typing import Any

DEFAULT_PORT = 8080  # omnijump.view.server.DEFAULT_PORT, without importing viser at --help


def register(commands: Any) -> None:
    p = commands.add_parser(
        "view",
        help="an interactive 3-D view of a scene, plan, jump or run in a web browser",
        description="Serves a 3-D view on localhost and prints its address: the terrain "
        "(boxes and the segmented surfaces, one colour each), the plan's walks and jumps, "
        "take-off and landing footprints, the robot (its MJCF geometry) along a run or a jump "
        "with a time slider and play/pause, and for executed runs the planned and realised "
        "CoM paths. INPUT: a scene (.yaml), a plan (.json; --scene gives its terrain), a jump "
        "trajectory (.npz from omnijump jump --out), a run file (.npz from omnijump execute "
        "--record) or a run's output folder (omnijump demo --out). Ctrl-C stops it; a port "
        "in use is refused (exit 2).",
    )
    p.add_argument("input", type=Path, help="scene, plan, trajectory, run file or run folder")
    p.add_argument("--scene", type=Path, default=None, help="the scene of a plan (.yaml)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help="localhost port (8080)")
    p.set_defaults(handler=run_view)


def run_view(args: argparse.Namespace) -> int:
    # viser, MuJoCo and the planner load here, not at ``omnijump --help``.
    from omnijump.robot import load_robot
    from omnijump.view import check_port, view

    check_port(args.port)  # a taken port fails before the model loads
    _let_ctrl_c_stop_it()
    try:
        view(load_robot(), args.input, scene_path=args.scene, port=args.port)
    except KeyboardInterrupt:  # Ctrl-C is how a viewer ends: the server is stopped by now
        print("viewer stopped", flush=True)
        # viser's event-loop threads are not daemons, and on a loaded machine one can
        # outlive the server's bounded stop(); the interpreter would then wait for it at
        # exit (seen: > 20 s). The viewer has nothing left to write: leave at once.
        sys.stderr.flush()
        os._exit(0)
    return 0


def _let_ctrl_c_stop_it() -> None:
    """Ctrl-C is how the viewer stops: make sure it arrives as KeyboardInterrupt.

    A process inherits its parent's blocked signals and ignored ones, and Python installs its
    Ctrl-C handler only where SIGINT was not ignored. Started by a parent that blocks or
    ignores SIGINT, the viewer slept through every Ctrl-C (seen in full test runs: the test's
    viewer hung in its serving loop, never alone)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if signal.getsignal(signal.SIGINT) in (signal.SIG_IGN, signal.SIG_DFL):
        signal.signal(signal.SIGINT, signal.default_int_handler)
