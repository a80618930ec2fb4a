"""Compiled inner loops (numba) of the coarse planner: its motion check, the surfaces' boxes
and room, and the walks' poses.

OMPL asks the motion validator thousands of times per plan whether a straight segment is a
walk; the numpy form of the question (samples every 2 cm, the surface under each, the
room around each: `coarse.TerrainIndex.surface_at` and `valid`) spent its time building
arrays of a few dozen elements. `segment_samples` answers it for one segment in one loop
with the same arithmetic (`np.linspace`'s samples, `HeightMap.cell_index`'s cells, the
clearance windows' bilinear look-ups), so its answers are the numpy form's to the bit.
"""

from __future__ import annotations

import threading
from typing import Any

import numba
import numpy as np

from omnijump.robust import kernels as robust_kernels
from omnijump.robust.kernels import bilinear_one

_jit: Any = numba.njit(cache=True, nogil=True)


@_jit
def _sample(x, y, ox, oy, res, labels, room, radius, maps, meta, x0c, y0c):  # type: ignore[no-untyped-def]
    """The surface under (x, y) (-1 none, -2 obstacle, -3 off the map) and whether the disc
    of ``radius`` about it lies on that surface (`segment_samples`' arguments)."""
    ny, nx = labels.shape
    j = np.floor((x - ox) / res)
    i = np.floor((y - oy) / res)
    if not (i >= 0 and i < ny and j >= 0 and j < nx):
        return -3, False
    ii, jj = int(i), int(j)
    s = labels[ii, jj]
    verdict = room[ii, jj]
    if verdict == 1:
        return s, True
    if verdict == 2:
        start, h, w, row0, col0 = meta[s, 0], meta[s, 1], meta[s, 2], meta[s, 3], meta[s, 4]
        values = maps[start : start + h * w].reshape((h, w))
        tx = (x - x0c) / res - col0
        ty = (y - y0c) / res - row0
        return s, bilinear_one(values, tx, ty) >= radius
    return s, False


@_jit
def segment_samples(  # type: ignore[no-untyped-def]
    p0x, p0y, p1x, p1y, n, ox, oy, res, labels, room, radius, maps, meta, x0c, y0c
):
    """For ``n`` samples from p0 to p1 (as ``np.linspace(0, 1, n)`` places them): the
    surface under each (-1 none, -2 obstacle, -3 off the map) and whether the disc of
    ``radius`` about it lies on that surface (`TerrainIndex.valid`).

    ``room`` is `TerrainIndex.room` for ``radius``; ``maps`` holds every surface's
    clearance window, flat, and ``meta`` (surfaces, 5) where each starts, its rows and
    columns, and its first row and column on the map; (x0c, y0c) is the centre of the
    map's cell (0, 0)."""
    sid = np.empty(n, dtype=np.intp)
    ok = np.zeros(n, dtype=np.bool_)
    dx, dy = p1x - p0x, p1y - p0y
    step = 1.0 / (n - 1)
    for k in range(n):
        t = 1.0 if k == n - 1 else k * step
        sid[k], ok[k] = _sample(
            p0x + t * dx, p0y + t * dy, ox, oy, res, labels, room, radius, maps, meta, x0c, y0c
        )
    return sid, ok


@_jit
def point_valid(x, y, ox, oy, res, labels, room, radius, maps, meta, x0c, y0c):  # type: ignore[no-untyped-def]
    """`TerrainIndex.valid` at one point (`segment_samples`' check of one sample)."""
    return _sample(x, y, ox, oy, res, labels, room, radius, maps, meta, x0c, y0c)[1]


@_jit
def walk_steps(w, counts, turns):  # type: ignore[no-untyped-def]
    """`plan.interpolate_walk`'s poses: the first waypoint, then for each leg i of
    ``counts[i]`` steps the fractions k / n (k times the reciprocal, the last exactly 1) of
    the way from waypoint i to i + 1, the yaw turning by ``turns[i]``."""
    out = np.empty((1 + counts.sum(), 3))
    out[0] = w[0]
    r = 1
    for i in range(len(counts)):
        n = counts[i]
        inv = 1.0 / n
        dx, dy = w[i + 1, 0] - w[i, 0], w[i + 1, 1] - w[i, 1]
        for k in range(1, n + 1):
            t = 1.0 if k == n else k * inv
            out[r, 0] = w[i, 0] + t * dx
            out[r, 1] = w[i, 1] + t * dy
            out[r, 2] = w[i, 2] + t * turns[i]
            r += 1
    return out


@_jit
def label_boxes(labels, n):  # type: ignore[no-untyped-def]
    """Per label 0 to ``n`` - 1 of a 2-D grid, the bounding box of its cells: first row,
    row past the last, first column, column past the last (first row -1: no cells), what
    `scipy.ndimage.find_objects` gives of the labels plus one, in one pass."""
    out = np.full((n, 4), -1, dtype=np.intp)
    ny, nx = labels.shape
    for i in range(ny):
        for j in range(nx):
            s = labels[i, j]
            if 0 <= s < n:
                if out[s, 0] < 0:
                    out[s, 0], out[s, 1], out[s, 2], out[s, 3] = i, i + 1, j, j + 1
                else:
                    out[s, 1] = i + 1
                    out[s, 2] = min(out[s, 2], j)
                    out[s, 3] = max(out[s, 3], j + 1)
    return out


@_jit
def room_of_surface(labels, row0, col0, sid, values, room_lo, room_hi, out):  # type: ignore[no-untyped-def]
    """`TerrainIndex.room` for one surface: on its window (``values``, from row ``row0`` and
    column ``col0`` of the map), each of its cells 1 where its clearance is >= ``room_hi``,
    0 where it is < ``room_lo``, else 2; other cells as they were."""
    h, w = values.shape
    for i in range(h):
        for j in range(w):
            if labels[row0 + i, col0 + j] == sid:
                c = values[i, j]
                out[row0 + i, col0 + j] = 1 if c >= room_hi else (0 if c < room_lo else 2)


def warm_up() -> None:
    """Compile (or load from the disk cache) the kernel for the types the planner passes."""
    one = np.zeros((1, 1), dtype=np.intp)
    meta = np.zeros((1, 5), dtype=np.intp)
    room = np.zeros((1, 1), dtype=np.int8)
    maps = np.zeros(1)
    segment_samples(0.0, 0.0, 0.0, 0.0, 2, 0.0, 0.0, 1.0, one, room, 0.1, maps, meta, 0.5, 0.5)
    point_valid(0.0, 0.0, 0.0, 0.0, 1.0, one, room, 0.1, maps, meta, 0.5, 0.5)
    walk_steps(np.zeros((2, 3)), np.ones(1, dtype=np.intp), np.zeros(1))
    label_boxes(one, 1)
    room_of_surface(one, 0, 0, 0, np.zeros((1, 1)), 0.0, 0.1, room)


def compile_beside() -> threading.Thread:
    """Start compiling the planner's numba kernels (this module's and
    `omnijump.robust.kernels`, or loading them from numba's cache) on a thread of their own,
    for a caller about to build the jump optimisation. On a fresh machine the kernels are
    about 45-50 s of one core, and the optimisation's first build spends its minute or two
    mostly waiting for the C compiler's processes, which leaves a core free part of the
    time. Join the thread before timing what follows. Where it fails, each kernel compiles
    at its first use instead."""

    def compile_all() -> None:
        try:
            robust_kernels.warm_up()
            warm_up()
        except Exception:  # each compiles again at its first use, which reports the error
            pass

    thread = threading.Thread(target=compile_all, name="omnijump-kernels", daemon=True)
    thread.start()
    return thread
