"""A plan made on one segmentation read on another: by its geometry, not its ids.

Two segmentations of one place (a map fused from scans, a later one with more seen, the
scene's ground truth) number their surfaces and cut their edges differently, so a plan's
surface ids and edge end points mean nothing on the other. `transfer_plan` keeps what the
robot would do (every walk's waypoints, every take-off pose and landing distance) and names
it on the other terrain: each walk's surface is the one under its first waypoint (else the
most common under its waypoints), each jump's edge is the other terrain's edge between the
surfaces under its take-off and landing whose line passes within ``edge_tolerance_m`` of
the plan's crossing and whose normal is within ``normal_tolerance_rad`` of the plan's; its
frame is slid along that edge to the take-off (the jumps are perpendicular to their edge,
as the executor does at the take-off), the parameters recomputed in it and the heights taken
from the surfaces. The walk after a jump then starts at the landing this gives. What the
other terrain cannot name (a waypoint off every surface, no such edge) is the reason
returned instead of a plan; `Plan.verify` on the result checks the rest.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import replace

import numpy as np

from omnijump.geometry import JumpFrame, PoseTuple, wrap_angle_rad
from omnijump.plan.plan import JumpSegment, Plan, Segment, WalkSegment
from omnijump.terrain.surfaces import Edge, Terrain

EDGE_TOLERANCE_M = 0.06  # three cells of the default map: an edge a scan put elsewhere
NORMAL_TOLERANCE_RAD = 0.2


def label_at(terrain: Terrain, x_m: float, y_m: float) -> int:
    """The surface under (x, y): its id, or < 0 (none, an obstacle, off the map)."""
    i, j, inside = terrain.heightmap.cell_index(x_m, y_m)
    return int(terrain.labels[int(i), int(j)]) if bool(inside) else -3


def transfer_plan(
    plan: Plan,
    terrain: Terrain,
    *,
    edge_tolerance_m: float = EDGE_TOLERANCE_M,
    normal_tolerance_rad: float = NORMAL_TOLERANCE_RAD,
) -> Plan | str:
    """``plan`` named on ``terrain`` (module docstring), or why it cannot be."""
    out: list[Segment] = []
    landing = None
    for i, seg in enumerate(plan.segments):
        if isinstance(seg, WalkSegment):
            waypoints = seg.waypoints
            if landing is not None:
                waypoints = (landing, *waypoints[1:])
            sid = _walk_surface(terrain, waypoints)
            if sid is None:
                return f"segment {i}: the walk lies on no surface"
            h = terrain.surfaces[sid].height_m
            out.append(WalkSegment(sid, h, waypoints))
            landing = None
        else:
            jump = _transfer_jump(terrain, seg, edge_tolerance_m, normal_tolerance_rad)
            if isinstance(jump, str):
                return f"segment {i}: {jump}"
            out.append(jump)
            landing = jump.landing
    return replace(plan, segments=tuple(out))


def _walk_surface(terrain: Terrain, waypoints: tuple[PoseTuple, ...]) -> int | None:
    first = label_at(terrain, waypoints[0][0], waypoints[0][1])
    if first >= 0:
        return first
    under = [label_at(terrain, w[0], w[1]) for w in waypoints]
    counts = Counter(v for v in under if v >= 0)
    return counts.most_common(1)[0][0] if counts else None


def _transfer_jump(
    terrain: Terrain, seg: JumpSegment, tol_m: float, tol_rad: float
) -> JumpSegment | str:
    takeoff, landing = seg.takeoff, seg.landing
    a = label_at(terrain, takeoff[0], takeoff[1])
    b = label_at(terrain, landing[0], landing[1])
    if a < 0 or b < 0:
        return "the take-off or the landing is on no surface"
    if a == b:
        return "the take-off and the landing are on one surface"
    origin = np.asarray(seg.frame.origin_world_m)
    best: tuple[float, JumpFrame, Edge] | None = None
    for e in terrain.edges:
        if e.from_surface != a or e.to_surface != b:
            continue
        turn = abs(
            wrap_angle_rad(math.atan2(e.normal_world[1], e.normal_world[0]) - seg.frame.yaw_rad)
        )
        if turn > tol_rad:
            continue
        frame = JumpFrame.on_edge(
            e.start_world_m, e.end_world_m, 0.0,
            terrain.surfaces[a].height_m, terrain.surfaces[b].height_m,
        ).through(takeoff[0], takeoff[1])  # fmt: skip
        start, end = np.asarray(e.start_world_m), np.asarray(e.end_world_m)
        d = end - start
        t = float((np.asarray(frame.origin_world_m) - start) @ d / float(d @ d))
        off = float(np.linalg.norm(np.asarray(frame.origin_world_m) - origin))
        if -1e-6 <= t <= 1 + 1e-6 and off <= tol_m and (best is None or off < best[0]):
            best = (off, frame, e)
    if best is None:
        return f"no edge from surface {a} to {b} within {tol_m:g} m of the crossing"
    _, frame, edge = best
    x_i, _, psi_i = frame.from_world_pose(*takeoff)
    x_f, _, psi_f = frame.from_world_pose(*landing)
    params = replace(
        seg.params, h_obs_m=frame.h_obs_m, d_i_m=-x_i, psi_i_rad=psi_i, d_f_m=x_f, psi_f_rad=psi_f
    )
    return JumpSegment(a, b, (edge.start_world_m, edge.end_world_m), frame, params, seg.gamma_sigma)
