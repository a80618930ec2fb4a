"""The segmented terrain: flat `Surface`s, the `Edge`s between them, `Obstacle`s, and checks.

Conventions (world frame, metres):
- A surface's polygon is counter-clockwise, its holes clockwise; ``height_m`` is world z.
- An edge is a straight piece of a surface's boundary. ``from_surface`` is the surface it
  bounds, ``to_surface`` the surface on the other side, or None for a wall or obstacle.
  ``height_diff_m`` is the other side's height minus the from-surface's: positive is a step
  up. ``normal`` is the unit vector in the plane pointing out of the from-surface, across the
  edge: the +x axis of the canonical jump frame for a jump from this surface onto the other.
  Each boundary between two surfaces appears twice, once from each side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Point, Polygon

from omnijump.geometry import JumpFrame
from omnijump.terrain.heightmap import HeightMap


@dataclass(frozen=True)
class Surface:
    """A flat region: its polygon, height (median of its cells) and spread of heights."""

    id: int
    height_m: float
    polygon_world_m: Polygon
    cells: int
    height_spread_m: float  # largest |cell height - height_m| over its cells

    @property
    def area_m2(self) -> float:
        return float(self.polygon_world_m.area)

    def contains(self, x_m: float, y_m: float) -> bool:
        return bool(self.polygon_world_m.covers(Point(x_m, y_m)))

    def to_dict(self) -> dict[str, Any]:
        poly = self.polygon_world_m
        return {
            "id": self.id,
            "height_m": round(self.height_m, 5),
            "area_m2": round(self.area_m2, 5),
            "polygon": _ring(poly.exterior.coords),
            "holes": [_ring(r.coords) for r in poly.interiors],
            "cells": self.cells,
            "height_spread_m": round(self.height_spread_m, 5),
        }


@dataclass(frozen=True)
class Edge:
    """A straight boundary piece of ``from_surface`` facing ``to_surface`` (None: a wall)."""

    from_surface: int
    to_surface: int | None
    height_diff_m: float
    start_world_m: tuple[float, float]
    end_world_m: tuple[float, float]
    normal_world: tuple[float, float]
    jumpable: bool

    @property
    def length_m(self) -> float:
        return math.dist(self.start_world_m, self.end_world_m)

    @property
    def midpoint_world_m(self) -> tuple[float, float]:
        (x0, y0), (x1, y1) = self.start_world_m, self.end_world_m
        return (0.5 * (x0 + x1), 0.5 * (y0 + y1))

    def to_dict(self) -> dict[str, Any]:
        return {
            "from_surface": self.from_surface,
            "to_surface": self.to_surface,
            "height_diff_m": round(self.height_diff_m, 5),
            "endpoints": [_xy(self.start_world_m), _xy(self.end_world_m)],
            "normal": [round(v, 6) for v in self.normal_world],
            "length_m": round(self.length_m, 5),
            "jumpable": self.jumpable,
        }


@dataclass(frozen=True)
class Obstacle:
    """Terrain too tall to jump onto from any surface beside it (walls, tall boxes)."""

    polygon_world_m: Polygon
    top_height_m: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "top_height_m": round(self.top_height_m, 5),
            "area_m2": round(float(self.polygon_world_m.area), 5),
            "polygon": _ring(self.polygon_world_m.exterior.coords),
        }


def _xy(p: tuple[float, float]) -> list[float]:
    return [round(float(p[0]), 5), round(float(p[1]), 5)]


def _ring(coords: Any) -> list[list[float]]:
    pts = list(coords)
    return [_xy(p) for p in pts[:-1]]  # shapely closes rings; the list of vertices does not


@dataclass(frozen=True)
class TerrainCheck:
    """What a segmentation promises, recomputed from its own values."""

    max_cell_height_deviation_m: float  # over every surface's cells
    max_overlap_width_m: float  # overlap of two surface polygons over the smaller's perimeter
    max_edge_offset_m: float  # of an edge's endpoints from its surface's boundary
    max_normal_error: float  # | |normal| - 1 | and the normal's dot with the edge direction
    bad_references: int  # edges naming a surface that does not exist

    def ok(self, height_tol_m: float, resolution_m: float) -> bool:
        return (
            self.max_cell_height_deviation_m <= height_tol_m + 1e-9
            and self.max_overlap_width_m <= 1.5 * resolution_m
            and self.max_edge_offset_m <= 2 * resolution_m
            and self.max_normal_error <= 1e-6
            and self.bad_references == 0
        )


@dataclass(frozen=True)
class Terrain:
    """A height map segmented into surfaces, edges and obstacles (see `segment`)."""

    heightmap: HeightMap
    surfaces: tuple[Surface, ...]
    edges: tuple[Edge, ...]
    obstacles: tuple[Obstacle, ...]
    labels: NDArray[np.int32]  # per cell: surface id, -1 none, -2 obstacle
    height_tol_m: float  # how far a surface's cells may lie from its height
    timings_s: dict[str, float] = field(default_factory=dict)
    # The map's height noise: a measured height difference is compared with a limit (the
    # highest jump) to within this (`omnijump.terrain.segment.height_noise`); 0 on a
    # rasterised scene, whose heights are exact.
    height_noise_m: float = 0.0

    def surface(self, surface_id: int) -> Surface:
        return self.surfaces[surface_id]

    def surface_at(self, x_m: float, y_m: float) -> Surface | None:
        """The surface under (x, y), by the cell there (None off surfaces)."""
        i, j, inside = self.heightmap.cell_index(x_m, y_m)
        if not bool(inside):
            return None
        sid = int(self.labels[int(i), int(j)])
        return self.surfaces[sid] if sid >= 0 else None

    def jump_frame(self, edge: Edge, at: float = 0.5) -> JumpFrame:
        """The jump frame of a crossing of ``edge`` at fraction ``at`` (0 its start, 1 its
        end), across its normal; a wall's landing height is the take-off height plus the
        edge's height difference."""
        takeoff_m = self.surface(edge.from_surface).height_m
        if edge.to_surface is None:
            landing_m = takeoff_m + edge.height_diff_m
        else:
            landing_m = self.surface(edge.to_surface).height_m
        return JumpFrame.on_edge(
            edge.start_world_m,
            edge.end_world_m,
            at,
            takeoff_m,
            landing_m,
            normal_world=edge.normal_world,
        )

    def edges_from(self, surface_id: int) -> list[Edge]:
        return [e for e in self.edges if e.from_surface == surface_id]

    def check_ok(self) -> bool:
        return self.check().ok(self.height_tol_m, self.heightmap.resolution_m)

    def check(self) -> TerrainCheck:
        h = self.heightmap.heights_m
        dev = 0.0
        for s in self.surfaces:
            cells = h[self.labels == s.id]
            if cells.size:
                dev = max(dev, float(np.max(np.abs(cells - s.height_m))))
        overlap = 0.0
        for a in range(len(self.surfaces)):
            pa = self.surfaces[a].polygon_world_m
            for b in range(a + 1, len(self.surfaces)):
                pb = self.surfaces[b].polygon_world_m
                if pa.bounds[0] <= pb.bounds[2] and pb.bounds[0] <= pa.bounds[2]:
                    # Simplified outlines of two neighbours cross by up to the tolerance:
                    # the overlap spread along the smaller outline is a width to bound.
                    rim = min(pa.exterior.length, pb.exterior.length)
                    overlap = max(overlap, float(pa.intersection(pb).area) / max(rim, 1e-12))
        offset = normal_err = 0.0
        bad = 0
        ids = {s.id for s in self.surfaces}
        for e in self.edges:
            if e.from_surface not in ids or (e.to_surface is not None and e.to_surface not in ids):
                bad += 1
                continue
            boundary = self.surfaces[e.from_surface].polygon_world_m.boundary
            for p in (e.start_world_m, e.end_world_m):
                offset = max(offset, float(boundary.distance(Point(p))))
            d = np.subtract(e.end_world_m, e.start_world_m)
            d = d / max(float(np.linalg.norm(d)), 1e-12)
            n = np.asarray(e.normal_world)
            normal_err = max(normal_err, abs(float(np.linalg.norm(n)) - 1.0), abs(float(d @ n)))
        return TerrainCheck(dev, overlap, offset, normal_err, bad)

    def to_dict(self) -> dict[str, Any]:
        hm = self.heightmap
        return {
            "surfaces": [s.to_dict() for s in self.surfaces],
            "edges": [e.to_dict() for e in self.edges],
            "obstacles": [o.to_dict() for o in self.obstacles],
            "map": {
                "resolution_m": hm.resolution_m,
                "origin_m": list(hm.origin_m),
                "shape": list(hm.shape),
                "observed_fraction": round(hm.observed_fraction, 5),
            },
            "timings_s": {k: round(v, 5) for k, v in self.timings_s.items()},
        }
