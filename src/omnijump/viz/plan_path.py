"""A plan's path in 3-D, as line segments: the walks on their surfaces, each jump as an arc
from take-off to landing, the take-off and landing footprints (the standing robot's outline
and heading). The videos (`run_video`) and the viewer (`omnijump.view`) draw the same lines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omnijump.geometry import FloatArray, PoseTuple
from omnijump.plan.plan import JumpSegment, Plan, WalkSegment
from omnijump.terrain.scene_file import ROBOT_FOOTPRINT_HALF_M

LIFT_M = 0.008  # lines above the surface they lie on, so the surface does not hide them
ARC_RISE_M = 0.15  # a drawn arc over the edge, not the optimised flight


@dataclass(frozen=True)
class PathLines:
    """One part of a plan's drawing: ``kind`` (walk, jump, takeoff, landing), the index of
    its segment in the plan, and its line segments (k, 2, 3) in the world."""

    kind: str
    segment: int
    segments_world_m: FloatArray


def polyline_segments(points: FloatArray) -> FloatArray:
    """Consecutive points (n, 3) as line segments (n - 1, 2, 3)."""
    points = np.asarray(points, dtype=float)
    return np.stack([points[:-1], points[1:]], axis=1)


def footprint_outline(pose: PoseTuple, z_m: float) -> FloatArray:
    """Line segments (5, 2, 3): the standing robot's outline at ``pose`` and its heading."""
    hx, hy = ROBOT_FOOTPRINT_HALF_M
    c, s = math.cos(pose[2]), math.sin(pose[2])
    local = np.array([(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)])
    xy = np.column_stack(
        [pose[0] + c * local[:, 0] - s * local[:, 1], pose[1] + s * local[:, 0] + c * local[:, 1]]
    )
    ring = np.column_stack([xy, np.full(4, z_m)])
    segs = [np.stack([ring[k], ring[(k + 1) % 4]]) for k in range(4)]
    tip = np.array([pose[0] + 1.6 * hx * c, pose[1] + 1.6 * hx * s, z_m])
    segs.append(np.stack([np.array([pose[0], pose[1], z_m]), tip]))
    return np.stack(segs)


def jump_arc(seg: JumpSegment, n: int = 24) -> FloatArray:
    """Points (n, 3): a parabola from the take-off pose to the landing pose, over both
    surfaces by ``ARC_RISE_M``."""
    (x0, y0, _), (x1, y1, _) = seg.takeoff, seg.landing
    z0, z1 = seg.frame.takeoff_height_m, seg.frame.landing_height_m
    u = np.linspace(0.0, 1.0, n)
    top = max(z0, z1) + ARC_RISE_M
    control = 2 * top - 0.5 * (z0 + z1)  # the quadratic Bezier through ``top`` at u = 1/2
    z = (1 - u) ** 2 * z0 + 2 * u * (1 - u) * control + u**2 * z1
    return np.column_stack([x0 + u * (x1 - x0), y0 + u * (y1 - y0), z + LIFT_M])


def plan_lines(plan: Plan) -> list[PathLines]:
    """Every walk, jump and footprint of ``plan`` as line segments in the world."""
    out: list[PathLines] = []
    for k, seg in enumerate(plan.segments):
        if isinstance(seg, WalkSegment) and len(seg.waypoints) >= 2:
            xy = np.array([w[:2] for w in seg.waypoints], dtype=float)
            pts = np.column_stack([xy, np.full(len(xy), seg.height_m + LIFT_M)])
            out.append(PathLines("walk", k, polyline_segments(pts)))
        elif isinstance(seg, JumpSegment):
            out.append(PathLines("jump", k, polyline_segments(jump_arc(seg))))
            z0, z1 = seg.frame.takeoff_height_m, seg.frame.landing_height_m
            out.append(PathLines("takeoff", k, footprint_outline(seg.takeoff, z0 + LIFT_M)))
            out.append(PathLines("landing", k, footprint_outline(seg.landing, z1 + LIFT_M)))
    return out
