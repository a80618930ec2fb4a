"""The standing robot drawn from above: its footprint rectangle and its heading."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Polygon as MplPolygon

from omnijump.terrain.scene_file import ROBOT_FOOTPRINT_HALF_M


def draw_pose(
    ax: Axes,
    pose: tuple[float, float, float],
    colour: str,
    grow_m: float = 0.0,
    label: str | None = None,
) -> None:
    """The footprint (``ROBOT_FOOTPRINT_HALF_M`` grown by ``grow_m``) at a CoM pose (x, y,
    yaw) and an arrow along the heading."""
    hx, hy = ROBOT_FOOTPRINT_HALF_M
    hx += grow_m
    hy += grow_m
    c, s = math.cos(pose[2]), math.sin(pose[2])
    corners = np.array([(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)])
    xy = np.column_stack(
        [
            pose[0] + c * corners[:, 0] - s * corners[:, 1],
            pose[1] + s * corners[:, 0] + c * corners[:, 1],
        ]
    )
    ax.add_patch(MplPolygon(xy, closed=True, fill=False, ec=colour, lw=2, label=label))
    ax.annotate(
        "",
        xy=(pose[0] + 0.15 * c, pose[1] + 0.15 * s),
        xytext=(pose[0], pose[1]),
        arrowprops={"arrowstyle": "->", "color": colour, "lw": 2},
    )
