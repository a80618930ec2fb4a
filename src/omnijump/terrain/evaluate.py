"""A segmentation scored against the scene it came from: the scene's true surfaces and edges.

Truth from the scene's geometry (world frame): each box's top is its footprint less the
footprints of higher boxes, clipped to the bounds; the ground is the bounds less every
footprint. Two true surfaces sharing a boundary make a true edge, with their height
difference. A box top higher than every true surface beside it by more than the maximum jump
height is expected as an obstacle, not a surface. Used by the tests, ``bench terrain`` and
the figures in docs/TERRAIN.md.
"""

from __future__ import annotations

from dataclasses import dataclass

from shapely import unary_union
from shapely.geometry import LineString, MultiLineString, Polygon
from shapely.geometry.base import BaseGeometry

from omnijump.terrain.scene_file import Scene
from omnijump.terrain.segment import MAX_JUMP_HEIGHT_M
from omnijump.terrain.surfaces import Terrain

TOUCH_M = 0.005  # two true surfaces closer than this share a boundary


@dataclass(frozen=True)
class TrueSurface:
    box: int | None  # index into scene.boxes; None for the ground
    height_m: float
    polygon_world_m: Polygon
    obstacle: bool  # too tall to jump onto from every surface beside it
    level_world_m: Polygon | None = None  # with the touching tops of the same height


@dataclass(frozen=True)
class TrueEdge:
    lower: int  # indices into the list of true surfaces
    upper: int
    height_diff_m: float  # upper minus lower, > 0
    line_world_m: BaseGeometry


@dataclass(frozen=True)
class SurfaceMatch:
    truth: TrueSurface
    surface_id: int | None  # best recovered surface (or obstacle index if truth.obstacle)
    iou: float
    height_error_m: float


@dataclass(frozen=True)
class EdgeMatch:
    truth: TrueEdge
    direction: str  # "up" (lower -> upper) or "down"
    coverage: float  # share of the true edge's length covered by recovered edges
    height_error_m: float  # of the recovered edges, length-weighted; inf when none


def _iou(a: BaseGeometry, b: BaseGeometry) -> float:
    union = a.union(b).area
    return float(a.intersection(b).area / union) if union > 0 else 0.0


def _pieces(geom: BaseGeometry, min_area_m2: float = 0.01) -> list[Polygon]:
    # Shrink and regrow by a micrometre: a taller box exactly as wide as a top leaves
    # zero-width slivers that would join the pieces on either side into one polygon.
    geom = geom.buffer(-1e-6, join_style="mitre").buffer(1e-6, join_style="mitre")
    parts = geom.geoms if hasattr(geom, "geoms") else [geom]
    return [p for p in parts if isinstance(p, Polygon) and p.area >= min_area_m2]


def true_surfaces(scene: Scene, max_jump_height_m: float = MAX_JUMP_HEIGHT_M) -> list[TrueSurface]:
    bounds = scene.bounds_polygon_world_m()
    feet = scene.box_footprints_world_m()
    tops = [scene.ground_height_m + b.top_m for b in scene.boxes]
    out: list[TrueSurface] = []
    for i, (fp, top) in enumerate(zip(feet, tops, strict=True)):
        higher = [feet[k] for k in range(len(feet)) if tops[k] > top + 1e-6]
        poly = fp.intersection(bounds)
        if higher:
            poly = poly.difference(unary_union(higher))
        # A taller box across a top splits it into separate surfaces: one truth per piece.
        out += [TrueSurface(i, top, piece, False) for piece in _pieces(poly)]
    ground = bounds.difference(unary_union(feet)) if feet else bounds
    out[:0] = [TrueSurface(None, scene.ground_height_m, piece, False) for piece in _pieces(ground)]
    # Obstacles: higher than everything around them by more than a jump. Touching tops of
    # one height are one level (two walls meeting at a corner): group them first.
    n = len(out)
    touch = [
        [
            k != m and out[k].polygon_world_m.distance(out[m].polygon_world_m) < TOUCH_M
            for m in range(n)
        ]
        for k in range(n)
    ]
    group = list(range(n))
    for k in range(n):
        for m in range(n):
            if touch[k][m] and abs(out[k].height_m - out[m].height_m) < 1e-3:
                old, new = group[m], group[k]
                group = [new if g == old else g for g in group]
    result = []
    for k, s in enumerate(out):
        members = [m for m in range(n) if group[m] == group[k]]
        around = [
            out[q].height_m
            for m in members
            for q in range(n)
            if touch[m][q] and group[q] != group[k]
        ]
        tall = bool(around) and all(s.height_m - h > max_jump_height_m for h in around)
        level = unary_union([out[m].polygon_world_m for m in members])
        result.append(TrueSurface(s.box, s.height_m, s.polygon_world_m, tall, level))
    return result


def true_edges(truths: list[TrueSurface], min_height_m: float = 0.03) -> list[TrueEdge]:
    out = []
    for a, sa in enumerate(truths):
        for b, sb in enumerate(truths):
            if sb.height_m - sa.height_m < min_height_m or sa.obstacle or sb.obstacle:
                continue
            line = sa.polygon_world_m.boundary.intersection(sb.polygon_world_m.buffer(TOUCH_M))
            if isinstance(line, LineString | MultiLineString) and line.length > 0.05:
                out.append(TrueEdge(a, b, sb.height_m - sa.height_m, line))
    return out


def match_surfaces(terrain: Terrain, scene: Scene) -> list[SurfaceMatch]:
    """For each true surface, the recovered surface overlapping it best; for a true obstacle,
    the recovered obstacle overlapping its level best (walls meeting at a corner are one)."""
    out = []
    for t in true_surfaces(scene):
        candidates: list[tuple[int, Polygon, float]] = (
            [(k, o.polygon_world_m, o.top_height_m) for k, o in enumerate(terrain.obstacles)]
            if t.obstacle
            else [(s.id, s.polygon_world_m, s.height_m) for s in terrain.surfaces]
        )
        truth = t.level_world_m if t.obstacle and t.level_world_m is not None else t.polygon_world_m
        best = max(
            ((k, _iou(truth, poly), h) for k, poly, h in candidates),
            key=lambda c: c[1],
            default=None,
        )
        if best is None or best[1] == 0:
            out.append(SurfaceMatch(t, None, 0.0, float("inf")))
        else:
            out.append(SurfaceMatch(t, best[0], best[1], abs(best[2] - t.height_m)))
    return out


def match_edges(terrain: Terrain, scene: Scene, tol_m: float = 0.05) -> list[EdgeMatch]:
    """Each true edge, both directions: how much of it the recovered edges between the
    matching surfaces cover (within ``tol_m``), and their height difference's error."""
    truths = true_surfaces(scene)
    matches = match_surfaces(terrain, scene)
    sid = [m.surface_id if not m.truth.obstacle else None for m in matches]
    out = []
    for te in true_edges(truths):
        for direction, frm, to, sign in (
            ("up", te.lower, te.upper, 1.0),
            ("down", te.upper, te.lower, -1.0),
        ):
            found = [
                e
                for e in terrain.edges
                if sid[frm] is not None and e.from_surface == sid[frm] and e.to_surface == sid[to]
            ]
            if not found:
                out.append(EdgeMatch(te, direction, 0.0, float("inf")))
                continue
            covered = unary_union(
                [LineString([e.start_world_m, e.end_world_m]).buffer(tol_m) for e in found]
            )
            coverage = float(te.line_world_m.intersection(covered).length / te.line_world_m.length)
            total = sum(e.length_m for e in found)
            err = (
                sum(abs(e.height_diff_m - sign * te.height_diff_m) * e.length_m for e in found)
                / total
            )
            out.append(EdgeMatch(te, direction, coverage, err))
    return out
