"""Edges: what lies across each straight piece of a surface's boundary.

Each segment of a (simplified) surface polygon is sampled every cell; from each sample the
map is probed outwards along the segment's normal up to ``probe_m``. The first cell of
another surface names the neighbour; a cell of an obstacle, or a height above the surface by
more than ``min_edge_height_m`` with no surface found, is a wall. Runs of samples with one
neighbour become edges; runs shorter than ``min_edge_length_m`` are dropped, and consecutive
edges with the same neighbour and normals within 20 deg are merged (a boundary that the
simplification left with a kink is still one edge).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Polygon

from omnijump.terrain.heightmap import HeightMap
from omnijump.terrain.surfaces import Edge

WALL = -2  # label of obstacle cells, and the neighbour key of a wall
NOTHING = -1
OFF_MAP = -3
MERGE_COS = math.cos(math.radians(20.0))

# A piece of boundary: neighbour key, height difference, start and end (world, m).
Piece = tuple[int, float, NDArray[np.float64], NDArray[np.float64]]


def _probe_keys(
    hm: HeightMap,
    labels: NDArray[np.int32],
    surface_id: int,
    height_m: float,
    samples: NDArray[np.float64],
    normal: NDArray[np.float64],
    probe_m: float,
    min_edge_height_m: float,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Neighbour key and its height for each sample point (see the module docstring)."""
    res = hm.resolution_m
    steps = np.arange(0.5 * res, probe_m + 1e-9, 0.5 * res)
    q = samples[:, None, :] + steps[None, :, None] * normal[None, None, :]
    i, j, inside = hm.cell_index(q[..., 0], q[..., 1])
    lab = np.where(inside, labels[i, j], OFF_MAP)
    hgt = np.where(inside, hm.heights_m[i, j], -np.inf)
    other = (lab >= 0) & (lab != surface_id) | (lab == WALL)
    first = np.argmax(other, axis=1)
    found = other[np.arange(len(samples)), first]
    key = np.where(found, lab[np.arange(len(samples)), first], NOTHING).astype(np.int64)
    # No surface or obstacle within reach: a wall if the probe climbs, else nothing.
    top = hgt.max(axis=1)
    climbs = ~found & (top > height_m + min_edge_height_m)
    key = np.where(climbs, WALL, key)
    wall_height = np.where(found & (key == WALL), hgt[np.arange(len(samples)), first], top)
    off = ~found & ~climbs & ~inside.all(axis=1)
    key = np.where(off, OFF_MAP, key)
    return key, wall_height


def surface_edges(
    hm: HeightMap,
    labels: NDArray[np.int32],
    surface_id: int,
    polygon: Polygon,
    heights_m: NDArray[np.float64],
    *,
    probe_m: float,
    min_edge_height_m: float,
    min_edge_length_m: float,
    max_jump_height_m: float,
) -> list[Edge]:
    """The edges of one surface, ring by ring, in boundary order."""
    res = hm.resolution_m
    h0 = float(heights_m[surface_id])
    edges: list[Edge] = []
    for ring in [polygon.exterior, *polygon.interiors]:
        ring_edges: list[Piece] = []
        coords = np.asarray(ring.coords)
        for p0, p1 in itertools.pairwise(coords):
            length = float(np.linalg.norm(p1 - p0))
            if length < 1e-9:
                continue
            d = (p1 - p0) / length
            normal = np.array([d[1], -d[0]])  # right of travel: outward for CCW outer, CW holes
            ns = max(1, math.ceil(length / res))
            t = (np.arange(ns) + 0.5) / ns
            samples = p0[None, :] + t[:, None] * (p1 - p0)[None, :]
            keys, wall_h = _probe_keys(
                hm, labels, surface_id, h0, samples, normal, probe_m, min_edge_height_m
            )
            # Runs of one key along the segment.
            change = np.flatnonzero(np.diff(keys)) + 1
            bounds = np.r_[0, change, ns]
            for a, b in itertools.pairwise(bounds):
                key = int(keys[a])
                if key in (NOTHING, OFF_MAP):
                    continue
                other_h = float(np.median(wall_h[a:b])) if key == WALL else float(heights_m[key])
                start = p0 + (a / ns) * (p1 - p0)
                end = p0 + (b / ns) * (p1 - p0)
                ring_edges.append((key, other_h - h0, start, end))
        for key, dh, start, end in _merge(ring_edges, res):
            if np.linalg.norm(end - start) < min_edge_length_m or abs(dh) < min_edge_height_m:
                continue
            d = (end - start) / np.linalg.norm(end - start)
            to = None if key == WALL else key
            edges.append(
                Edge(
                    from_surface=surface_id,
                    to_surface=to,
                    height_diff_m=dh,
                    start_world_m=(float(start[0]), float(start[1])),
                    end_world_m=(float(end[0]), float(end[1])),
                    normal_world=(float(d[1]), float(-d[0])),
                    jumpable=to is not None and abs(dh) <= max_jump_height_m,
                )
            )
    return edges


def _merge(pieces: list[Piece], res: float) -> list[Piece]:
    """Join consecutive pieces with one neighbour, touching ends and similar directions."""

    def joinable(a: Piece, b: Piece) -> bool:
        if a[0] != b[0] or np.linalg.norm(a[3] - b[2]) > 1.5 * res:
            return False
        da, db = a[3] - a[2], b[3] - b[2]
        na, nb = np.linalg.norm(da), np.linalg.norm(db)
        return bool(na > 0 and nb > 0 and (da @ db) / (na * nb) >= MERGE_COS)

    def join(a: Piece, b: Piece) -> Piece:
        la, lb = float(np.linalg.norm(a[3] - a[2])), float(np.linalg.norm(b[3] - b[2]))
        dh = (a[1] * la + b[1] * lb) / max(la + lb, 1e-12)  # length-weighted
        return (a[0], float(dh), a[2], b[3])

    out: list[Piece] = []
    for piece in pieces:
        if out and joinable(out[-1], piece):
            out[-1] = join(out[-1], piece)
        else:
            out.append(piece)
    if len(out) > 1 and joinable(out[-1], out[0]):  # the ring closes on itself
        out[0] = join(out[-1], out[0])
        out.pop()
    return out
