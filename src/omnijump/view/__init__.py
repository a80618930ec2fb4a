"""The interactive 3-D viewer (``omnijump view``): scenes, plans, jumps and executed runs in
a web browser, served on localhost with viser.

load_view_input(robot, path) -> ViewContent -> build_view(server, robot, content) ->
ViewerScene; `view` does it all and serves until Ctrl-C; `start_viewer` returns the running
`Viewer` (tests, notebooks).
"""

from omnijump.view.content import Motion, ViewContent, load_view_input
from omnijump.view.scene import ViewerScene, build_view
from omnijump.view.server import PortInUseError, Viewer, check_port, start_viewer, view

__all__ = [
    "Motion",
    "PortInUseError",
    "ViewContent",
    "Viewer",
    "ViewerScene",
    "build_view",
    "check_port",
    "load_view_input",
    "start_viewer",
    "view",
]
