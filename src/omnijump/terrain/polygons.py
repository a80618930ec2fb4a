"""Cell masks to polygons: contour tracing (contourpy, matplotlib's contouring engine).

The contour of a 0/1 mask at level 0.5 runs half-way between the centres of cells inside and
outside, so along a row or column of cells it lies on the cells' shared edge: the polygon
has the mask's area (less a chamfer at each convex corner, made small by tracing each cell
as 2 x 2 sub-cells). Tracing contours costs
one pass over the mask's bounding box, where a union of one square per cell would cost a
geometric union of thousands of squares.
"""

from __future__ import annotations

import contourpy
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from shapely import make_valid
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.polygon import orient

UPSAMPLE = 2


def largest_polygon(geom: object) -> Polygon:
    """The largest polygon of a geometry (a polygon itself, or the biggest part of a collection)."""
    if isinstance(geom, Polygon):
        return geom
    parts = [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon | MultiPolygon)]
    polys = [p for g in parts for p in (g.geoms if isinstance(g, MultiPolygon) else [g])]
    return max(polys, key=lambda p: p.area) if polys else Polygon()


def fill_small_holes(mask: NDArray[np.bool_], max_hole_cells: int) -> NDArray[np.bool_]:
    """Close holes of at most ``max_hole_cells`` cells (single noisy cells inside a surface).

    A hole is a 4-connected piece of the complement that does not reach the mask's border;
    labelling the complement once is much faster than ``binary_fill_holes`` (iterated
    dilation) on a large mask.
    """
    lab, n = ndimage.label(~mask)
    if n == 0:
        return mask
    sizes = np.bincount(lab.ravel(), minlength=n + 1)
    border = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    small = sizes <= max_hole_cells
    small[0] = False
    small[border] = False
    return np.asarray(mask | small[lab])


def mask_to_polygon(
    mask: NDArray[np.bool_],
    origin_m: tuple[float, float],
    resolution_m: float,
    simplify_m: float = 0.0,
    max_hole_cells: int = 0,
) -> Polygon:
    """The polygon (world frame, with holes) of a connected cell mask; CCW exterior.

    Holes of at most ``max_hole_cells`` cells are closed first.
    """
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return Polygon()
    cols = np.flatnonzero(mask[rows[0] : rows[-1] + 1].any(axis=0))
    i0, i1 = rows[0], rows[-1] + 1
    j0, j1 = cols[0], cols[-1] + 1
    sub_mask = mask[i0:i1, j0:j1]
    if max_hole_cells > 0:
        sub_mask = fill_small_holes(sub_mask, max_hole_cells)
    # Each cell as 2 x 2 sub-cells: the contour cuts every convex corner by a quarter cell
    # instead of half a cell, and simplification then finds the corners to within that.
    up = UPSAMPLE
    crop = np.zeros(((i1 - i0 + 2) * up, (j1 - j0 + 2) * up))  # an empty rim closes every contour
    crop[up:-up, up:-up] = np.repeat(np.repeat(sub_mask, up, axis=0), up, axis=1)
    lines = contourpy.contour_generator(z=crop, line_type=contourpy.LineType.Separate).lines(0.5)
    rings = []
    for line in lines:
        pts = np.asarray(line)
        if len(pts) < 4:
            continue
        # Index space -> world: sub-cell column c is centred at cell j0 - 1 + (c + 0.5) / up.
        x = origin_m[0] + (j0 - 1 + (pts[:, 0] + 0.5) / up) * resolution_m
        y = origin_m[1] + (i0 - 1 + (pts[:, 1] + 0.5) / up) * resolution_m
        ring = Polygon(np.column_stack([x, y]))
        if ring.area > 0:
            rings.append(ring)
    if not rings:
        return Polygon()
    rings.sort(key=lambda p: p.area, reverse=True)
    outer = rings[0]
    holes = [r.exterior.coords for r in rings[1:] if outer.contains(r.representative_point())]
    poly = Polygon(outer.exterior.coords, holes)
    if not poly.is_valid:
        poly = largest_polygon(make_valid(poly))
    if simplify_m > 0:
        poly = largest_polygon(poly.simplify(simplify_m, preserve_topology=True))
    return orient(poly, sign=1.0)
