"""Segmentation of a height map into flat surfaces (DBSCAN), their polygons, edges, obstacles.

The stages, each a vectorised pass over the grid:

1. **Flat cells.** Slope from ``np.gradient`` of the 3 x 3 median-filtered map (the median
   removes single noisy cells and keeps steps sharp); a cell is flat below ``max_slope``.
   Central differences make the cell on each side of a step steep: stage 3 gets them back.
2. **DBSCAN** (scikit-learn) on blocks of about ``block_m`` (3 x 3 cells at 2 cm): a block
   whose cells are all flat and within ``height_step_m`` of each other is one point
   (x, y, k z) at its centre and median height. The height scale ``k`` makes two blocks side
   by side exactly ``eps`` apart when their heights differ by ``height_step_m``, so a step
   splits clusters and a flat surface is one cluster. Blocks instead of cells: a 6 m x 6 m map
   at 2 cm has 90,000 cells, and DBSCAN on all of them took about 1 s here (its neighbour
   lists dominate); on 10,000 blocks it takes a tenth of that.
3. **Growth.** Every cell of a clustered block takes its cluster; then, breadth first, an
   unlabelled cell joins a 4-neighbour's surface when it is within ``height_step_m`` of that
   neighbour and within ``height_tol_m`` of the surface's height. This labels the cells of
   mixed blocks and the steep band beside each step (those on the step's upper side have
   the upper height), and never crosses a step.
4. **Clean-up.** Each surface keeps its largest 4-connected piece; surfaces smaller than
   ``min_area_m2`` are dropped. A surface higher than every surface beside it by more than
   ``max_jump_height_m`` cannot be jumped onto: it joins the obstacles (so do cells off every
   surface standing that high above all surfaces around them).
5. **Polygons** by contour tracing (`polygons.mask_to_polygon`), simplified by
   ``simplify_m`` (default 1.5 cells); **edges** by probing across each polygon side
   (`edges.surface_edges`).

Surface ids are given by area, largest first (the ground is usually 0).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from sklearn.cluster import DBSCAN

from omnijump.errors import InvalidInputError
from omnijump.terrain.edges import WALL, surface_edges
from omnijump.terrain.heightmap import HeightMap
from omnijump.terrain.polygons import mask_to_polygon
from omnijump.terrain.surfaces import Obstacle, Surface, Terrain

# The jump optimiser's documented height range ends here (omnijump.jump.params.PARAM_RANGES
# ["h_obs_m"]); tests pin the two together. Terrain does not import the optimiser.
MAX_JUMP_HEIGHT_M = 0.30


@dataclass(frozen=True)
class SegmentConfig:
    """Thresholds of the segmentation (module docstring); validated when built."""

    max_slope: float = 0.30
    height_step_m: float = 0.03
    height_tol_m: float = 0.02
    block_m: float = 0.06
    dbscan_eps_blocks: float = 1.5
    dbscan_min_samples: int = 4
    max_grow_steps: int = 20
    min_area_m2: float = 0.02
    min_hole_area_m2: float = 0.01
    simplify_m: float | None = None
    probe_m: float = 0.10
    min_edge_height_m: float = 0.03
    min_edge_length_m: float = 0.06
    max_jump_height_m: float = MAX_JUMP_HEIGHT_M

    def __post_init__(self) -> None:
        for name in (
            "max_slope",
            "height_step_m",
            "height_tol_m",
            "block_m",
            "probe_m",
            "min_edge_height_m",
            "max_jump_height_m",
        ):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
                raise InvalidInputError(f"segment.{name}", v, "a positive number")
        for name in ("min_area_m2", "min_hole_area_m2", "min_edge_length_m"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not (math.isfinite(v) and v >= 0):
                raise InvalidInputError(f"segment.{name}", v, "a number of at least 0")
        if not (math.isfinite(self.dbscan_eps_blocks) and 1.0 < self.dbscan_eps_blocks < 3.0):
            # Neighbours are found within one block; eps must reach them and no further.
            raise InvalidInputError(
                "segment.dbscan_eps_blocks", self.dbscan_eps_blocks, "in (1, 3)"
            )
        if self.dbscan_min_samples < 1 or self.max_grow_steps < 0:
            raise InvalidInputError(
                "segment.dbscan_min_samples", self.dbscan_min_samples, "at least 1"
            )
        if self.simplify_m is not None and not (
            math.isfinite(self.simplify_m) and self.simplify_m >= 0
        ):
            raise InvalidInputError("segment.simplify_m", self.simplify_m, "a number >= 0 or None")


def flat_cells(
    heights_m: NDArray[np.float64], resolution_m: float, max_slope: float
) -> NDArray[np.bool_]:
    smooth = ndimage.median_filter(heights_m, size=3, mode="nearest")
    gy, gx = np.gradient(smooth, resolution_m)
    return np.asarray(np.hypot(gx, gy) <= max_slope)


def _cluster_blocks(
    h: NDArray[np.float64], flat: NDArray[np.bool_], res: float, p: SegmentConfig
) -> tuple[NDArray[np.int32], int]:
    """Cell labels from DBSCAN on uniform flat blocks (-1 where no block cluster)."""
    ny, nx = h.shape
    b = max(1, round(p.block_m / res))
    nby, nbx = ny // b, nx // b
    labels = np.full((ny, nx), -1, dtype=np.int32)
    if nby == 0 or nbx == 0:
        return labels, 0
    hb = h[: nby * b, : nbx * b].reshape(nby, b, nbx, b)
    fb = flat[: nby * b, : nbx * b].reshape(nby, b, nbx, b)
    spread = hb.max(axis=(1, 3)) - hb.min(axis=(1, 3))
    uniform = fb.all(axis=(1, 3)) & (spread <= p.height_step_m)
    bi, bj = np.nonzero(uniform)
    if bi.size == 0:
        return labels, 0
    spacing = b * res
    eps = p.dbscan_eps_blocks * spacing
    k = math.sqrt(eps**2 - spacing**2) / p.height_step_m
    zb = np.median(hb, axis=(1, 3))[bi, bj]
    pts = np.column_stack([bj * spacing, bi * spacing, k * zb])
    block_labels = DBSCAN(eps=eps, min_samples=p.dbscan_min_samples).fit_predict(pts)
    grid = np.full((nby, nbx), -1, dtype=np.int32)
    grid[bi, bj] = block_labels
    labels[: nby * b, : nbx * b] = np.repeat(np.repeat(grid, b, axis=0), b, axis=1)
    return labels, int(block_labels.max()) + 1


def _medians(h: NDArray[np.float64], labels: NDArray[np.int32], n: int) -> NDArray[np.float64]:
    """Median height of each label's cells (NaN for a label without cells)."""
    if n == 0:
        return np.zeros(0)
    return np.asarray(ndimage.median(h, labels=labels + 1, index=np.arange(1, n + 1)), dtype=float)


def _grow(
    labels: NDArray[np.int32],
    h: NDArray[np.float64],
    surface_h: NDArray[np.float64],
    p: SegmentConfig,
    known: NDArray[np.bool_] | None = None,
) -> NDArray[np.int32]:
    """Breadth-first growth of the surfaces into unlabelled cells (module docstring, stage 3);
    cells outside ``known`` are never grown into."""
    _ny, _nx = labels.shape
    for _ in range(p.max_grow_steps):
        free = labels < 0 if known is None else (labels < 0) & known
        if not free.any():
            break
        changed = False
        for axis, shift in ((0, 1), (0, -1), (1, 1), (1, -1)):
            nb_lab = np.roll(labels, shift, axis=axis)
            nb_h = np.roll(h, shift, axis=axis)
            # np.roll wraps around; the wrapped row or column is no neighbour.
            edge = [slice(None), slice(None)]
            edge[axis] = slice(0, 1) if shift == 1 else slice(-1, None)
            nb_lab[tuple(edge)] = -1
            cand = free & (nb_lab >= 0)
            if not cand.any():
                continue
            ci, cj = np.nonzero(cand)
            lab = nb_lab[ci, cj]
            ok = (np.abs(h[ci, cj] - nb_h[ci, cj]) <= p.height_step_m) & (
                np.abs(h[ci, cj] - surface_h[lab]) <= p.height_tol_m
            )
            if ok.any():
                labels[ci[ok], cj[ok]] = lab[ok]
                free[ci[ok], cj[ok]] = False
                changed = True
        if not changed:
            break
    return labels


def _largest_pieces(labels: NDArray[np.int32], n: int) -> NDArray[np.int32]:
    """Keep each label's largest 4-connected piece; the rest becomes unlabelled."""
    objects = ndimage.find_objects(labels + 1, max_label=n + 1)  # entry L: label L
    for lab in range(n):
        sl = objects[lab] if lab < len(objects) else None
        if sl is None:
            continue
        mask = labels[sl] == lab
        pieces, count = ndimage.label(mask)
        if count > 1:
            sizes = np.bincount(pieces.ravel())
            sizes[0] = 0
            keep = int(np.argmax(sizes))
            sub = labels[sl]
            sub[mask & (pieces != keep)] = -1
    return labels


def _neighbours(labels: NDArray[np.int32], lab: int, reach: int) -> set[int]:
    """Labels (>= 0) within ``reach`` cells of label ``lab``'s cells."""
    mask = labels == lab
    rows, cols = np.nonzero(mask)
    i0, i1 = max(rows.min() - reach, 0), rows.max() + reach + 1
    j0, j1 = max(cols.min() - reach, 0), cols.max() + reach + 1
    sub_mask = mask[i0:i1, j0:j1]
    ring = ndimage.binary_dilation(sub_mask, iterations=reach) & ~sub_mask
    found = np.unique(labels[i0:i1, j0:j1][ring])
    return {int(v) for v in found if v >= 0 and v != lab}


def segment(
    heightmap: HeightMap,
    params: SegmentConfig | None = None,
    known: NDArray[np.bool_] | None = None,
) -> Terrain:
    """Segment a height map into flat surfaces, edges and obstacles (module docstring).

    ``known`` (a map fused from scans, `omnijump.terrain.fusion`): the cells whose height
    was seen; every other cell joins no surface (nothing stands or lands there), and its
    height only bounds what a jump flies over.
    """
    p = params if params is not None else SegmentConfig()
    if known is not None and np.asarray(known).shape != heightmap.shape:
        raise InvalidInputError("known", np.asarray(known).shape, f"shape {heightmap.shape}")
    t = {"start": time.perf_counter()}
    h = np.asarray(heightmap.heights_m)
    res = heightmap.resolution_m
    origin = heightmap.origin_m

    flat = flat_cells(h, res, p.max_slope)
    if known is not None:
        flat &= np.asarray(known, dtype=bool)
    t["flat"] = time.perf_counter()
    labels, n = _cluster_blocks(h, flat, res, p)
    t["dbscan"] = time.perf_counter()
    surface_h = _medians(h, labels, n)
    labels = _grow(labels, h, surface_h, p, known)
    labels = _largest_pieces(labels, n)
    t["grow"] = time.perf_counter()

    # Small surfaces go; the rest get ids by area, largest first.
    cells = np.bincount(labels[labels >= 0], minlength=n)
    min_cells = p.min_area_m2 / res**2
    kept = [lab for lab in range(n) if cells[lab] > 0 and cells[lab] >= min_cells]
    surface_h = _medians(h, labels, n)
    noise = height_noise(h, labels)
    max_jump = p.max_jump_height_m + noise
    reach = max(1, math.ceil(p.probe_m / res))
    too_tall = set()
    for lab in kept:
        around = [nb for nb in _neighbours(labels, lab, reach) if nb in kept]
        if around and all(surface_h[lab] - surface_h[nb] > max_jump for nb in around):
            too_tall.add(lab)
    surfaces_old = sorted((lab for lab in kept if lab not in too_tall), key=lambda lab: -cells[lab])
    remap = np.full(n + 1, -1, dtype=np.int32)  # index lab + 1 so that -1 maps to -1
    for new, old in enumerate(surfaces_old):
        remap[old + 1] = new
    final = remap[labels + 1]
    heights_new = surface_h[surfaces_old] if surfaces_old else np.zeros(0)

    obstacles, final = _obstacles(final, h, heights_new, reach, res, origin, p, noise)
    t["classify"] = time.perf_counter()

    simplify = 1.5 * res if p.simplify_m is None else p.simplify_m
    max_hole = max(1, round(p.min_hole_area_m2 / res**2))
    surfaces = []
    for sid in range(len(surfaces_old)):
        mask = final == sid
        poly = mask_to_polygon(mask, origin, res, simplify, max_hole)
        dev = float(np.max(np.abs(h[mask] - heights_new[sid])))
        surfaces.append(Surface(sid, float(heights_new[sid]), poly, int(mask.sum()), dev))
    t["polygons"] = time.perf_counter()
    edges = []
    for s in surfaces:
        edges += surface_edges(
            heightmap,
            final,
            s.id,
            s.polygon_world_m,
            heights_new,
            probe_m=p.probe_m,
            min_edge_height_m=p.min_edge_height_m,
            min_edge_length_m=p.min_edge_length_m,
            max_jump_height_m=max_jump,
        )
    t["edges"] = time.perf_counter()
    final.setflags(write=False)
    names = list(t)
    timings = {b: t[b] - t[a] for a, b in itertools.pairwise(names)}
    timings["total"] = t["edges"] - t["start"]
    # A cell joined its surface within height_tol_m of it, or came with a block within
    # height_step_m of its neighbours; heights are recomputed after growth.
    tol = p.height_tol_m + p.height_step_m
    return Terrain(
        heightmap, tuple(surfaces), tuple(edges), tuple(obstacles), final, tol, timings, noise
    )


def height_noise(h: NDArray[np.float64], labels: NDArray[np.int32]) -> float:
    """The map's height noise: 1.4826 times the median absolute deviation (for Gaussian
    noise, about its standard deviation) of each surface cell from the median of its 3 x 3
    neighbourhood, over the cells whose neighbourhood lies on their own surface (local, so a
    ramp's slope is no noise), times sqrt(2) (a difference of two heights). A height
    difference is compared with the highest jump to within it. On a rasterised scene it is 0
    (every cell is exact); on a scanned map about a millimetre (the camera's range noise,
    reduced by each cell's median): a 0.25 m step, measured 0.3 mm higher, is then not "too
    high" for a 0.25 m limit, while a 0.26 m one still is."""
    inner = (ndimage.minimum_filter(labels, size=3) == ndimage.maximum_filter(labels, size=3)) & (
        labels >= 0
    )
    if not inner.any():
        return 0.0
    dev = np.abs(h - ndimage.median_filter(h, size=3))[inner]
    return float(math.sqrt(2.0) * 1.4826 * np.median(dev))


def _obstacles(
    labels: NDArray[np.int32],
    h: NDArray[np.float64],
    surface_h: NDArray[np.float64],
    reach: int,
    res: float,
    origin: tuple[float, float],
    p: SegmentConfig,
    noise_m: float = 0.0,
) -> tuple[list[Obstacle], NDArray[np.int32]]:
    """Cells off every surface that stand more than a jump (to within the map's height noise,
    ``noise_m``) above all surfaces around them."""
    off = labels < 0
    comps, n = ndimage.label(off, structure=np.ones((3, 3), dtype=bool))
    obstacles: list[Obstacle] = []
    if n == 0:
        return obstacles, labels
    for k, sl in enumerate(ndimage.find_objects(comps), start=1):
        if sl is None:
            continue
        # Grow the window by ``reach`` to see the surfaces around the component.
        win = tuple(
            slice(max(s.start - reach, 0), min(s.stop + reach, dim))
            for s, dim in zip(sl, labels.shape, strict=True)
        )
        comp = comps[win] == k
        ring = ndimage.binary_dilation(comp, iterations=reach) & ~comp
        around = np.unique(labels[win][ring])
        around = around[around >= 0]
        base = float(surface_h[around].max()) if around.size else -np.inf
        tall = comp & (h[win] > base + p.max_jump_height_m + noise_m)
        if not tall.any() or not around.size:
            continue
        sub = labels[win]
        sub[tall] = WALL
        pieces, m = ndimage.label(tall)
        for q in range(1, m + 1):
            piece = pieces == q
            if piece.sum() * res**2 < p.min_area_m2:
                continue
            full = np.zeros(labels.shape, dtype=bool)
            full[win] = piece
            poly = mask_to_polygon(full, origin, res, 1.5 * res)
            if not poly.is_empty:
                obstacles.append(Obstacle(poly, float(np.max(h[win][piece]))))
    return obstacles, labels
