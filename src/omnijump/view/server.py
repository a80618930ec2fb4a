"""The viewer's web server on localhost: started on a free port or refused, served until
interrupted, stopped cleanly."""

from __future__ import annotations

import contextlib
import errno
import io
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import viser

from omnijump.errors import InvalidInputError
from omnijump.robot import Robot
from omnijump.view.content import ViewContent, load_view_input
from omnijump.view.scene import ViewerScene, build_view

HOST = "127.0.0.1"
DEFAULT_PORT = 8080


class PortInUseError(InvalidInputError):
    """The port asked for is taken by another program."""

    def __init__(self, port: int) -> None:
        super().__init__("port", port, f"a free port ({port} on {HOST} is in use; choose another)")


def check_port(port: int) -> int:
    """``port`` if it is a TCP port number this viewer can listen on now; viser itself would
    move on to the next free port without saying so, so a taken one is refused here."""
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise InvalidInputError("port", port, "a TCP port number in 1..65535")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        # As the server binds: a port left in TIME_WAIT by a viewer just stopped is free.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((HOST, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise PortInUseError(port) from None
            raise InvalidInputError(
                "port", port, f"a port this user may open ({exc.strerror})"
            ) from None
    return port


@dataclass
class Viewer:
    """A running viewer: its server, the drawn scene and its address."""

    server: viser.ViserServer
    scene: ViewerScene

    @property
    def url(self) -> str:
        return f"http://localhost:{self.server.get_port()}"

    def close(self) -> None:
        self.scene.stop()
        self.server.stop()


def start_viewer(robot: Robot, content: ViewContent, port: int = DEFAULT_PORT) -> Viewer:
    """Serve ``content`` on ``localhost:port`` (a `PortInUseError` when it is taken)."""
    check_port(port)
    # viser prints its own banner; the caller prints the address.
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host=HOST, port=port, label="omnijump", verbose=False)
    if server.get_port() != port:  # taken between the check and the bind
        server.stop()
        raise PortInUseError(port)
    try:
        scene = build_view(server, robot, content)
    except BaseException:
        server.stop()
        raise
    scene.start_player()
    return Viewer(server, scene)


def view(
    robot: Robot,
    path: str | Path,
    *,
    scene_path: str | Path | None = None,
    port: int = DEFAULT_PORT,
    announce: Callable[[str], None] = print,
    until: Callable[[], bool] | None = None,
) -> None:
    """Load ``path``, serve it, ``announce`` the address and serve until interrupted
    (Ctrl-C) or until ``until()`` is true; the server is stopped on the way out."""
    check_port(port)  # before the seconds of loading, so a taken port fails at once
    content = load_view_input(robot, path, scene_path)
    viewer = start_viewer(robot, content, port)
    try:
        announce(f"omnijump viewer: {content.title}")
        announce(f"open {viewer.url} in a browser (Ctrl-C stops it)")
        while until is None or not until():
            time.sleep(0.2)
    finally:
        viewer.close()
