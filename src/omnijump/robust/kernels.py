"""Compiled inner loops (numba) of the terrain set and the PIA search.

The branch and bound of `omnijump.robust.pia` and the footprint clearances of
`omnijump.robust.terrain_set` ask many small questions of small grids: the numpy forms of
these loops spent most of their time building temporaries of a few hundred elements. Here
each question is one loop over points, compiled once per machine (``cache=True``: later
processes load the machine code from ``__pycache__``).

Every kernel does the arithmetic of the numpy form it replaces, in the same order where
the order is defined (interpolation weights, the axis-by-axis interpolation inside a
cell, clipping), so the results agree with it to the last bit or, where numpy's sum of
products orders its additions its own way, to a few units in the last place; the tests
compare each kernel with its numpy reference on random inputs.

The kernels that take most of a plan's time (the footprint clearances, the flight
clearance's walk, the exact distance transform, F at many points and the bounds over
boxes) have a threaded form beside the serial one: the same loop over independent outputs
as a ``prange``, so both give the same values to the bit. `parallel` picks the threaded
form for calls big enough to pay for starting the threads; the worker processes of
`omnijump.jobs` run on one thread each.

The feasible set is passed as `PackedSet`, five plain arrays (a tuple of arrays would cost
reference counts at every access in the inner loops): the classifier's two blended int8
slices (4-D, flat), the terrain grids (each over two or three of the free parameters,
float64) one after the other, and the numbers: the box of parameter ranges, the sigmas, the
slices' weights and layout (lows, steps, last index, last cell, strides) and each terrain
grid's (`FP_*` and `IP_*` say where each lies).
"""

from __future__ import annotations

from typing import Any, NamedTuple, cast

import numba
import numpy as np
from numpy.typing import NDArray

from omnijump.geometry import FloatArray

IntArray = NDArray[np.intp]


Layout = tuple[FloatArray, FloatArray, FloatArray, IntArray, IntArray]
BoxBounds = tuple[FloatArray, FloatArray, NDArray[np.bool_]]  # bound, centre, useful axes


class PackedSet(NamedTuple):
    """A `FeasibleActionSet` as plain arrays (see the module docstring)."""

    p0: NDArray[np.int8]  # flat slices of the classifier's field
    p1: NDArray[np.int8]
    terrain: FloatArray  # the three terrain grids, flat, one after the other
    fp: FloatArray  # the numbers (FP_*)
    ip: IntArray  # the integers (IP_*)


# Where each number lies in ``fp``: box lows, highs and sigmas (4 each), the slices'
# weights (w0, w1, quantum), their grid's lows, steps and last indices (4 each), then per
# terrain grid (FP_TERRAIN + FP_T g): lows, steps and last indices (3 each, the unused
# third left 0) and its scale.
FP_BOX_LO, FP_BOX_HI, FP_SIGMA, FP_WEIGHTS = 0, 4, 8, 12
FP_P_LO, FP_P_STEP, FP_P_TOP, FP_TERRAIN = 16, 20, 24, 28
FP_T = 10
MAX_TERRAIN_GRIDS = 6
MAX_TERRAIN_DIMS = 3
FP_SIZE = FP_TERRAIN + MAX_TERRAIN_GRIDS * FP_T
# In ``ip``: whether there is a classifier part, how many terrain grids, the slices' last
# cells and strides (4 each), then per terrain grid (IP_TERRAIN + IP_T g): its number of
# axes, their dims (3), its offset (1: twice as fine as the classifier's grid), last cells
# and strides (3 each) and where its values start in ``terrain``.
IP_HAS_P, IP_N_T, IP_P_CELL, IP_P_STRIDE, IP_TERRAIN = 0, 1, 4, 8, 12
IP_T = 12
IP_SIZE = IP_TERRAIN + MAX_TERRAIN_GRIDS * IP_T


def pack_set(
    box: tuple[FloatArray, FloatArray, FloatArray],
    physical: tuple[NDArray[np.int8], NDArray[np.int8], tuple[float, float, float], Layout] | None,
    terrain: list[tuple[FloatArray, tuple[int, ...], int, Layout, float]],
) -> PackedSet:
    """Pack the parts: ``box`` (lows, highs, sigmas); ``physical`` (the two slices, their
    weights and quantum, their layout) or None; ``terrain`` (values, dims, offset, layout,
    scale) for each terrain grid (two or three axes, at most `MAX_TERRAIN_GRIDS` grids). A
    layout is (lows, steps, last indices, last cells, strides in elements)."""
    if len(terrain) > MAX_TERRAIN_GRIDS:
        raise ValueError(f"at most {MAX_TERRAIN_GRIDS} terrain grids, got {len(terrain)}")
    fp = np.zeros(FP_SIZE)
    ip = np.zeros(IP_SIZE, dtype=np.intp)
    for k, a in ((FP_BOX_LO, box[0]), (FP_BOX_HI, box[1]), (FP_SIGMA, box[2])):
        fp[k : k + 4] = a
    p0 = p1 = np.zeros(1, dtype=np.int8)
    if physical is not None:
        p0, p1, weights, (lo, step, top, cell, strides) = physical
        ip[IP_HAS_P] = 1
        fp[FP_WEIGHTS : FP_WEIGHTS + 3] = weights
        fp[FP_P_LO : FP_P_LO + 4] = lo
        fp[FP_P_STEP : FP_P_STEP + 4] = step
        fp[FP_P_TOP : FP_P_TOP + 4] = top
        ip[IP_P_CELL : IP_P_CELL + 4] = cell
        ip[IP_P_STRIDE : IP_P_STRIDE + 4] = strides
    ip[IP_N_T] = len(terrain)
    start = 0
    for g, (values, dims, offset, (lo, step, top, cell, strides), scale) in enumerate(terrain):
        n = len(dims)
        if not 2 <= n <= MAX_TERRAIN_DIMS or values.ndim != n:
            raise ValueError(f"a terrain grid over 2 or 3 parameters, got dims {dims}")
        f, i = FP_TERRAIN + FP_T * g, IP_TERRAIN + IP_T * g
        fp[f : f + n], fp[f + 3 : f + 3 + n], fp[f + 6 : f + 6 + n] = lo, step, top
        fp[f + 9] = scale
        ip[i] = n
        ip[i + 1 : i + 1 + n], ip[i + 4] = dims, offset
        ip[i + 5 : i + 5 + n], ip[i + 8 : i + 8 + n] = cell, strides
        ip[i + 11] = start
        start += values.size
    flat = (
        np.concatenate([np.ascontiguousarray(v, dtype=np.float64).reshape(-1) for v, *_ in terrain])
        if terrain
        else np.zeros(1)
    )
    return PackedSet(
        np.ascontiguousarray(p0).reshape(-1), np.ascontiguousarray(p1).reshape(-1), flat, fp, ip
    )


# Compiled on first use and cached on disk; typed Any (numba types its dispatchers loosely).
_jit: Any = numba.njit(cache=True, nogil=True)
# The same, its ``prange`` loops spread over numba's threads (`PARALLEL_MIN_WORK`).
_pjit: Any = numba.njit(cache=True, nogil=True, parallel=True)

# Below about this many inner steps (footprint samples, boxes, grid cells) a kernel runs
# on one thread: starting numba's threads costs about 10 us a call, more than such a call
# takes on its own. Every parallel loop is over independent outputs, so both forms give
# the same values to the bit.
PARALLEL_MIN_WORK = 4096
FOOTPRINT_RUN_MIN = 32  # poses per run of the threaded footprint minimum


def threads() -> int:
    """How many threads a kernel may use (numba's setting: ``NUMBA_NUM_THREADS``, else the
    cores; one in the library's worker processes, `omnijump.jobs`)."""
    return int(numba.get_num_threads())


def parallel(work: int) -> bool:
    """Whether a call of ``work`` inner steps is worth spreading over the threads."""
    return work >= PARALLEL_MIN_WORK and threads() > 1


@_jit
def _clip(v, lo, hi):  # type: ignore[no-untyped-def]
    # np.clip's order: the lower bound first, then the upper.
    return min(max(v, lo), hi)


@_jit
def bilinear_one(values, tx, ty):  # type: ignore[no-untyped-def]
    ny, nx = values.shape
    tx = _clip(tx, 0.0, nx - 1.0)
    ty = _clip(ty, 0.0, ny - 1.0)
    j = min(int(tx), nx - 2)
    i = min(int(ty), ny - 2)
    fx = tx - j
    fy = ty - i
    return (1 - fy) * ((1 - fx) * values[i, j] + fx * values[i, j + 1]) + fy * (
        (1 - fx) * values[i + 1, j] + fx * values[i + 1, j + 1]
    )


@_jit
def lipschitz(values, res):  # type: ignore[no-untyped-def]
    """A bound on how fast the bilinear interpolant of ``values`` (cells ``res`` apart)
    changes per metre: within a cell its slope along x is a blend of neighbouring
    differences along x, and likewise along y."""
    ny, nx = values.shape
    gx = 0.0
    gy = 0.0
    for i in range(ny):
        for j in range(nx):
            if j + 1 < nx:
                gx = max(gx, abs(values[i, j + 1] - values[i, j]))
            if i + 1 < ny:
                gy = max(gy, abs(values[i + 1, j] - values[i, j]))
    return np.sqrt(gx * gx + gy * gy) / res


@_jit
def _footprint_run(values, px, py, c, s, su, sv, grid, lip, k0, k1, out):  # type: ignore[no-untyped-def]
    """`footprint_min` for poses ``k0`` to ``k1`` - 1, in order. From one pose to the next
    a sample at radius r moves at most |dp| + r |dR| (dp the move of the centre, |dR| the
    chord between the two (cos, sin)), so its value changes by at most ``lip`` times that:
    a sample whose value so bounded cannot come below the least found so far at this pose
    is not interpolated. The least is exact, the same to the bit as interpolating every
    sample: each one that could be below it was interpolated, by the same arithmetic."""
    x0, y0, res, col0, row0 = grid[0], grid[1], grid[2], grid[3], grid[4]
    n = len(su)
    reach = np.empty(n)
    for q in range(n):
        reach[q] = lip * np.sqrt(su[q] * su[q] + sv[q] * sv[q])
    lower = np.full(n, -np.inf)  # per sample, a bound below its value at this pose
    arg = 0  # the least one at the pose before: usually near the least at this one
    for k in range(k0, k1):
        if k > k0:
            move = lip * np.hypot(px[k] - px[k - 1], py[k] - py[k - 1])
            chord = np.hypot(c[k] - c[k - 1], s[k] - s[k - 1])
            for q in range(n):
                lower[q] -= move + reach[q] * chord + 1e-9  # and room for rounding
        best = np.inf
        for t in range(n + 1):
            q = arg if t == 0 else t - 1
            if (t > 0 and q == arg) or lower[q] >= best:
                continue
            x = px[k] + c[k] * su[q] - s[k] * sv[q]
            y = py[k] + s[k] * su[q] + c[k] * sv[q]
            v = bilinear_one(values, (x - x0) / res - col0, (y - y0) / res - row0)
            lower[q] = v
            if v < best:
                best = v
                arg = q
        out[k] = best


@_jit
def _footprint_min_serial(values, px, py, c, s, su, sv, grid, lip):  # type: ignore[no-untyped-def]
    out = np.empty(len(px))
    _footprint_run(values, px, py, c, s, su, sv, grid, lip, 0, len(px), out)
    return out


@_pjit
def _footprint_min_parallel(values, px, py, c, s, su, sv, grid, lip, parts):  # type: ignore[no-untyped-def]
    n = len(px)
    out = np.empty(n)
    for t in numba.prange(parts):  # runs of poses, each from scratch
        _footprint_run(
            values, px, py, c, s, su, sv, grid, lip, t * n // parts, (t + 1) * n // parts, out
        )
    return out


@_jit
def _regions_one(values, px, py, c, s, rows, at, su, sv, starts, grid, lip, j, out):  # type: ignore[no-untyped-def]
    """`regions_min` for region ``j``: its poses in order, gathered."""
    a, b = at[j], at[j + 1]
    if b == a:
        return
    r = rows[a:b]
    qa, qb = starts[j], starts[j + 1]
    _footprint_run(
        values, px[r], py[r], c[a:b], s[a:b], su[qa:qb], sv[qa:qb], grid, lip, 0, b - a,
        out[a:b],
    )  # fmt: skip


@_jit
def _regions_min_serial(values, px, py, c, s, rows, at, su, sv, starts, grid, lip):  # type: ignore[no-untyped-def]
    out = np.empty(len(rows))
    for j in range(len(starts) - 1):
        _regions_one(values, px, py, c, s, rows, at, su, sv, starts, grid, lip, j, out)
    return out


@_pjit
def _regions_min_parallel(values, px, py, c, s, rows, at, su, sv, starts, grid, lip):  # type: ignore[no-untyped-def]
    out = np.empty(len(rows))
    for j in numba.prange(len(starts) - 1):  # regions: independent runs
        _regions_one(values, px, py, c, s, rows, at, su, sv, starts, grid, lip, j, out)
    return out


def _window_grid(
    x0: float, y0: float, res: float, col0: float, row0: float, lip: float
) -> FloatArray:
    """The footprint kernels' window of a map grid as one array (origin, resolution, first
    column and row), after checking their bound ``lip`` on the interpolant's slope."""
    if not (lip >= 0.0 and np.isfinite(lip)):
        raise ValueError(f"lip must be a finite bound >= 0, got {lip}")
    return np.array([x0, y0, res, col0, row0], dtype=np.float64)


def regions_min(
    values: FloatArray, px: FloatArray, py: FloatArray, c: FloatArray, s: FloatArray,
    rows: IntArray, at: IntArray, su: FloatArray, sv: FloatArray, starts: IntArray,
    x0: float, y0: float, res: float, col0: float, row0: float, lip: float,
) -> FloatArray:  # fmt: skip
    """`footprint_min` of several regions, each at poses of its own, in one call: region j's
    samples are ``su[starts[j]:starts[j + 1]]`` (and ``sv``), its poses ``rows[at[j]:at[j +
    1]]`` of (px, py) with the (cos, sin) of their yaws at the same places of (c, s); the
    result holds each pose's least at its place in ``rows``. The same values as one
    `footprint_min` call per region."""
    grid = _window_grid(x0, y0, res, col0, row0, lip)
    args = (values, px, py, c, s, rows, at, su, sv, starts, grid, lip)
    work = int(np.max(np.diff(starts), initial=0)) * len(rows)
    if parallel(work) and len(starts) > 2:
        out: FloatArray = _regions_min_parallel(*args)
    else:
        out = _regions_min_serial(*args)
    return out


@_jit
def _footprint_clear(values, px, py, c, s, su, sv, grid, lip, cover):  # type: ignore[no-untyped-def]
    """`footprint_clear`'s loop: `_footprint_run`'s bounds, against ``cover`` instead of the
    least so far, and out at the first sample below it."""
    x0, y0, res, col0, row0 = grid[0], grid[1], grid[2], grid[3], grid[4]
    n = len(su)
    reach = np.empty(n)
    for q in range(n):
        reach[q] = lip * np.sqrt(su[q] * su[q] + sv[q] * sv[q])
    lower = np.full(n, -np.inf)
    for k in range(len(px)):
        if k > 0:
            move = lip * np.hypot(px[k] - px[k - 1], py[k] - py[k - 1])
            chord = np.hypot(c[k] - c[k - 1], s[k] - s[k - 1])
            for q in range(n):
                lower[q] -= move + reach[q] * chord + 1e-9
        for q in range(n):
            if lower[q] >= cover:  # its value is at least that: clear by cover
                continue
            x = px[k] + c[k] * su[q] - s[k] * sv[q]
            y = py[k] + s[k] * su[q] + c[k] * sv[q]
            v = bilinear_one(values, (x - x0) / res - col0, (y - y0) / res - row0)
            if not (v - cover >= 0.0):
                return False
            lower[q] = v
    return True


def footprint_clear(
    values: FloatArray, px: FloatArray, py: FloatArray, c: FloatArray, s: FloatArray,
    su: FloatArray, sv: FloatArray, x0: float, y0: float, res: float, col0: float,
    row0: float, lip: float, cover: float,
) -> bool:  # fmt: skip
    """Whether `footprint_min` less ``cover`` is >= 0 at every pose (the same answer to the
    bit, the values by the same arithmetic): a sample whose bound keeps it at least
    ``cover`` is not interpolated, and the first one below stops the loop."""
    grid = _window_grid(x0, y0, res, col0, row0, lip)
    return bool(_footprint_clear(values, px, py, c, s, su, sv, grid, lip, float(cover)))


def footprint_min(
    values: FloatArray, px: FloatArray, py: FloatArray, c: FloatArray, s: FloatArray,
    su: FloatArray, sv: FloatArray, x0: float, y0: float, res: float, col0: float,
    row0: float, lip: float,
) -> FloatArray:  # fmt: skip
    """Per pose, the least bilinear value of ``values`` over the footprint samples (su, sv)
    turned by (c, s) = (cos, sin) of its yaw and moved to (px, py); ``values`` is a window
    from column ``col0`` and row ``row0`` of a grid whose cell (0, 0) is centred on (x0, y0),
    and ``lip`` bounds how fast its interpolant changes per metre (`lipschitz`). Poses in
    an order where each is near the one before (a walk, a grid along its yaws) cost far less
    than scattered ones (`_footprint_run`)."""
    grid = _window_grid(x0, y0, res, col0, row0, lip)
    # Each run of poses starts with every sample to interpolate: runs of at least
    # `FOOTPRINT_RUN_MIN` poses, or one.
    parts = min(len(px) // FOOTPRINT_RUN_MIN, 4 * threads())
    if parallel(len(px) * len(su)) and parts > 1:
        out: FloatArray = _footprint_min_parallel(values, px, py, c, s, su, sv, grid, lip, parts)
    else:
        out = _footprint_min_serial(values, px, py, c, s, su, sv, grid, lip)
    return out


@_jit
def _frac(x, lo, step, top, top_cell):  # type: ignore[no-untyped-def]
    """Cell index and fraction of a coordinate on a grid axis (`Grid.corners`)."""
    t = _clip((x - lo) / step, 0.0, top)
    i = min(int(t), top_cell)
    return i, t - i


@_jit
def _interp4(p0, p1, fp, ip, x, k):  # type: ignore[no-untyped-def]
    """The blended classifier slices at point ``x[k]`` (`PhysicalSlice.__call__`): the
    weights are np.prod's products (axis 0 first), the corners added in their order."""
    i0, f0 = _frac(x[k, 0], fp[FP_P_LO], fp[FP_P_STEP], fp[FP_P_TOP], ip[IP_P_CELL])
    i1, f1 = _frac(x[k, 1], fp[FP_P_LO + 1], fp[FP_P_STEP + 1], fp[FP_P_TOP + 1], ip[IP_P_CELL + 1])
    i2, f2 = _frac(x[k, 2], fp[FP_P_LO + 2], fp[FP_P_STEP + 2], fp[FP_P_TOP + 2], ip[IP_P_CELL + 2])
    i3, f3 = _frac(x[k, 3], fp[FP_P_LO + 3], fp[FP_P_STEP + 3], fp[FP_P_TOP + 3], ip[IP_P_CELL + 3])
    s0, s1, s2, s3 = ip[IP_P_STRIDE], ip[IP_P_STRIDE + 1], ip[IP_P_STRIDE + 2], ip[IP_P_STRIDE + 3]
    base = i0 * s0 + i1 * s1 + i2 * s2 + i3 * s3
    w0, w1, quantum = fp[FP_WEIGHTS], fp[FP_WEIGHTS + 1], fp[FP_WEIGHTS + 2]
    g0, g1, g2, g3 = 1.0 - f0, 1.0 - f1, 1.0 - f2, 1.0 - f3
    # Products of the first two axes' factors, corner order (bit 0 fastest).
    a0, a1, a2, a3 = g0 * g1, f0 * g1, g0 * f1, f0 * f1
    o0, o1, o2, o3 = 0, s0, s1, s0 + s1
    acc = 0.0
    blend = w1 > 0
    for hi in range(4):  # bits 2 and 3
        b2, b3 = hi & 1, hi >> 1
        e2 = f2 if b2 else g2
        e3 = f3 if b3 else g3
        off = base + b2 * s2 + b3 * s3
        for lo in range(4):
            a = a0 if lo == 0 else (a1 if lo == 1 else (a2 if lo == 2 else a3))
            o = o0 if lo == 0 else (o1 if lo == 1 else (o2 if lo == 2 else o3))
            w = (a * e2) * e3
            v = float(p0[off + o])
            if blend:
                v = w0 * v + w1 * float(p1[off + o])
            acc += w * v
    return acc * quantum


@_jit
def _interp_t(tv, fp, ip, g, u0, u1, u2):  # type: ignore[no-untyped-def]
    """Terrain grid ``g`` at one point, given by its coordinates along the grid's own axes
    (``u2`` unused for a grid of two; `Grid.__call__`): the corners in order, bit e for
    axis e, each weighted by the product of its axes' factors, axis 0 first."""
    f, i = FP_TERRAIN + FP_T * g, IP_TERRAIN + IP_T * g
    n = ip[i]
    i0, f0 = _frac(u0, fp[f], fp[f + 3], fp[f + 6], ip[i + 5])
    i1, f1 = _frac(u1, fp[f + 1], fp[f + 4], fp[f + 7], ip[i + 6])
    s0, s1 = ip[i + 8], ip[i + 9]
    base = ip[i + 11] + i0 * s0 + i1 * s1
    i2, f2, s2 = 0, 0.0, 0
    if n == 3:
        i2, f2 = _frac(u2, fp[f + 2], fp[f + 5], fp[f + 8], ip[i + 7])
        s2 = ip[i + 10]
        base += i2 * s2
    acc = 0.0
    for c in range(1 << n):
        w = f0 if c & 1 else 1.0 - f0
        w = w * (f1 if c & 2 else 1.0 - f1)
        off = base + (c & 1) * s0 + ((c >> 1) & 1) * s1
        if n == 3:
            w = w * (f2 if c & 4 else 1.0 - f2)
            off += ((c >> 2) & 1) * s2
        acc += w * tv[off]
    return acc * fp[f + 9]


@_jit
def _interp_t_at(tv, fp, ip, g, x, k):  # type: ignore[no-untyped-def]
    """Terrain grid ``g`` at the 4-D point ``x[k]``."""
    i = IP_TERRAIN + IP_T * g
    u2 = x[k, ip[i + 3]] if ip[i] == 3 else 0.0
    return _interp_t(tv, fp, ip, g, x[k, ip[i + 1]], x[k, ip[i + 2]], u2)


@_jit
def _box_distance(fp, x, k):  # type: ignore[no-untyped-def]
    out = np.inf
    for d in range(4):
        lo, hi = fp[FP_BOX_LO + d], fp[FP_BOX_HI + d]
        out = min(out, min(x[k, d] - lo, hi - x[k, d]) / fp[FP_SIGMA + d])
    return out


@_jit
def _value_one(p0, p1, tv, fp, ip, x, k):  # type: ignore[no-untyped-def]
    v = _box_distance(fp, x, k)
    if ip[IP_HAS_P]:
        v = min(v, _interp4(p0, p1, fp, ip, x, k))
    for g in range(ip[IP_N_T]):
        v = min(v, _interp_t_at(tv, fp, ip, g, x, k))
    return v


@_jit
def _value_above(p0, p1, tv, fp, ip, x, k, floor):  # type: ignore[no-untyped-def]
    """F at ``x[k]`` where it exceeds ``floor``; where it does not, some value <= floor (the
    parts are taken cheapest first and the rest skipped once their min is at the floor)."""
    v = _box_distance(fp, x, k)
    for g in range(ip[IP_N_T]):
        if v <= floor:
            return v
        v = min(v, _interp_t_at(tv, fp, ip, g, x, k))
    if ip[IP_HAS_P] and v > floor:
        v = min(v, _interp4(p0, p1, fp, ip, x, k))
    return v


@_jit
def _set_value_serial(p0, p1, tv, fp, ip, x):  # type: ignore[no-untyped-def]
    out = np.empty(len(x))
    for k in range(len(x)):
        out[k] = _value_one(p0, p1, tv, fp, ip, x, k)
    return out


@_pjit
def _set_value_parallel(p0, p1, tv, fp, ip, x):  # type: ignore[no-untyped-def]
    out = np.empty(len(x))
    for k in numba.prange(len(x)):
        out[k] = _value_one(p0, p1, tv, fp, ip, x, k)
    return out


def set_value(
    p0: NDArray[np.int8], p1: NDArray[np.int8], tv: FloatArray, fp: FloatArray, ip: IntArray,
    x: FloatArray,
) -> FloatArray:  # fmt: skip
    """F at points ``x`` (n, 4): `FeasibleActionSet.value`."""
    # A point costs its 16 classifier corners and a few terrain corners.
    f = _set_value_parallel if parallel(16 * len(x)) else _set_value_serial
    out: FloatArray = f(p0, p1, tv, fp, ip, x)
    return out


@_jit
def polish(p0, p1, tv, fp, ip, starts, values, dlo, dhi, tol, directions):  # type: ignore[no-untyped-def]
    """`pia._polish`: pattern search from several points at once (steps halving from half a
    sigma down to the tolerance; of each point's moves the first best, if it gains)."""
    x = starts.copy()
    f = values.copy()
    n, m = x.shape[0], directions.shape[0]
    cand = np.empty((m, 4))
    best_f = np.empty(n)
    new_x = np.empty((n, 4))
    step = 0.5
    while step >= tol:
        for _ in range(2):
            any_better = False
            for i in range(n):
                j_best = 0
                f_best = -np.inf
                for j in range(m):
                    for d in range(4):
                        cand[j, d] = _clip(
                            x[i, d] + step * directions[j, d] * fp[FP_SIGMA + d], dlo[d], dhi[d]
                        )
                    # Only a move better than the best so far matters: F exactly where it
                    # is above that, else any value at or below it (the same choice).
                    if j == 0:
                        fj = _value_one(p0, p1, tv, fp, ip, cand, j)
                    else:
                        fj = _value_above(p0, p1, tv, fp, ip, cand, j, f_best)
                    if j == 0 or fj > f_best:
                        j_best, f_best = j, fj
                best_f[i] = f_best
                new_x[i] = cand[j_best]
                if f_best > f[i]:
                    any_better = True
            if not any_better:
                break
            for i in range(n):
                if best_f[i] > f[i]:
                    x[i] = new_x[i]
                    f[i] = best_f[i]
        step *= 0.5
    return x, f


@_jit
def _axis_fractions(lo_ax, step, top_cell, a, b):  # type: ignore[no-untyped-def]
    """Cell index of the box's middle along one axis, and the box's fractions in it (low
    end, middle, high end)."""
    mid = 0.5 * (a + b)
    cell = int(_clip(np.floor((mid - lo_ax) / step), 0.0, float(top_cell)))
    origin = lo_ax + cell * step
    return cell, (a - origin) / step, (mid - origin) / step, (b - origin) / step


@_jit
def _lerp(v0, v1, f):  # type: ignore[no-untyped-def]
    return v0 + f * (v1 - v0)


@_jit
def _corner_max4(vals, fr, buf_a, buf_b):  # type: ignore[no-untyped-def]
    """Max over the box's 16 corners and the value at its centre of the multilinear
    function with corner values ``vals`` (16, bit j: upper end of axis j) and per axis the
    box's fractions (low end, middle, high end) in ``fr`` (4, 3): axis by axis, axis 0
    first, as `grid.cell_box_max_and_centre` interpolates (each step `_lerp`); ``buf_a``,
    ``buf_b``: scratch of 8 and 4."""
    best = -np.inf
    for i0 in (0, 2):
        for c in range(8):  # along axis 0: bits 1 to 3 left
            buf_a[c] = _lerp(vals[2 * c], vals[2 * c + 1], fr[0, i0])
        for i1 in (0, 2):
            for c in range(4):
                buf_b[c] = _lerp(buf_a[2 * c], buf_a[2 * c + 1], fr[1, i1])
            for i2 in (0, 2):
                w0 = _lerp(buf_b[0], buf_b[1], fr[2, i2])
                w1 = _lerp(buf_b[2], buf_b[3], fr[2, i2])
                best = max(best, _lerp(w0, w1, fr[3, 0]), _lerp(w0, w1, fr[3, 2]))
    # The centre: the middle fraction along every axis.
    for c in range(8):
        buf_a[c] = _lerp(vals[2 * c], vals[2 * c + 1], fr[0, 1])
    for c in range(4):
        buf_b[c] = _lerp(buf_a[2 * c], buf_a[2 * c + 1], fr[1, 1])
    w0 = _lerp(buf_b[0], buf_b[1], fr[2, 1])
    w1 = _lerp(buf_b[2], buf_b[3], fr[2, 1])
    return best, _lerp(w0, w1, fr[3, 1])


@_jit
def _cell_fractions(lo_ax, step, top_cell, a, b, fr, d_out):  # type: ignore[no-untyped-def]
    """`_axis_fractions`, the fractions written to row ``d_out`` of ``fr``."""
    cell, f_lo, f_mid, f_hi = _axis_fractions(lo_ax, step, top_cell, a, b)
    fr[d_out, 0] = f_lo
    fr[d_out, 1] = f_mid
    fr[d_out, 2] = f_hi
    return cell


@_jit
def _box_term(fp, lo, hi, r, mid):  # type: ignore[no-untyped-def]
    """Max over box ``r`` of the box term (a min of per-axis functions, each peaking at
    its range's middle) and its value at the centre (written to ``mid``'s row 0)."""
    bmax = np.inf
    for d in range(4):
        blo, bhi = fp[FP_BOX_LO + d], fp[FP_BOX_HI + d]
        m = 0.5 * (blo + bhi)
        if lo[r, d] <= m and m <= hi[r, d]:
            per = 0.5 * (bhi - blo)
        else:
            per = max(min(lo[r, d] - blo, bhi - lo[r, d]), min(hi[r, d] - blo, bhi - hi[r, d]))
        bmax = min(bmax, per / fp[FP_SIGMA + d])
        mid[0, d] = 0.5 * (lo[r, d] + hi[r, d])
    return bmax, _box_distance(fp, mid, 0)


@_jit
def _physical_cell_bound(p0, p1, fp, ip, lo, hi, r, fr, vals, buf_a, buf_b):  # type: ignore[no-untyped-def]
    """Max of the blended slices over box ``r`` (within one cell) and their centre value."""
    base = 0
    for d in range(4):
        cell = _cell_fractions(
            fp[FP_P_LO + d], fp[FP_P_STEP + d], ip[IP_P_CELL + d], lo[r, d], hi[r, d], fr, d
        )
        base += cell * ip[IP_P_STRIDE + d]
    w0q = fp[FP_WEIGHTS] * fp[FP_WEIGHTS + 2]
    w1q = fp[FP_WEIGHTS + 1] * fp[FP_WEIGHTS + 2]
    for corner in range(16):
        off = base
        for d in range(4):
            if (corner >> d) & 1:
                off += ip[IP_P_STRIDE + d]
        v = 0.0
        if fp[FP_WEIGHTS] > 0:
            v += w0q * float(p0[off])
        if fp[FP_WEIGHTS + 1] > 0:
            v += w1q * float(p1[off])
        vals[corner] = v
    return _corner_max4(vals, fr, buf_a, buf_b)


@_jit
def _box_bound_rows(p0, p1, tv, fp, ip, lo, hi, quarter, r0, r1, bound, centre, useful):  # type: ignore[no-untyped-def]
    """`box_bound` for boxes ``r0`` to ``r1`` - 1, with scratch of its own."""
    vals = np.empty(16)
    fr = np.empty((4, 3))
    buf_a = np.empty(8)
    buf_b = np.empty(4)
    mid = np.empty((1, 4))
    for r in range(r0, r1):
        b, c = _box_term(fp, lo, hi, r, mid)
        if b - c > quarter:
            for d in range(4):
                useful[r, d] = True
        if ip[IP_HAS_P]:
            p_max, p_mid = _physical_cell_bound(p0, p1, fp, ip, lo, hi, r, fr, vals, buf_a, buf_b)
            b = min(b, p_max)
            c = min(c, p_mid)
            if p_max - p_mid > quarter:
                for d in range(4):
                    useful[r, d] = True
        for g in range(ip[IP_N_T]):
            i = IP_TERRAIN + IP_T * g
            if ip[i + 4] == 0:
                t_max, t_mid = _terrain_cell_bound(tv, fp, ip, g, lo, hi, r)
            else:
                t_max = _terrain_fine_bound(tv, fp, ip, g, lo, hi, r)
                t_mid = _interp_t_at(tv, fp, ip, g, mid, 0)
            b = min(b, t_max)
            c = min(c, t_mid)
            if t_max - t_mid > quarter:
                for e in range(ip[i]):
                    useful[r, ip[i + 1 + e]] = True
        bound[r] = b
        centre[r] = c


@_jit
def _box_bound_serial(p0, p1, tv, fp, ip, lo, hi, tolerance):  # type: ignore[no-untyped-def]
    n = lo.shape[0]
    bound, centre = np.empty(n), np.empty(n)
    useful = np.zeros((n, 4), dtype=np.bool_)
    _box_bound_rows(p0, p1, tv, fp, ip, lo, hi, 0.25 * tolerance, 0, n, bound, centre, useful)
    return bound, centre, useful


@_pjit
def _box_bound_parallel(p0, p1, tv, fp, ip, lo, hi, tolerance, parts):  # type: ignore[no-untyped-def]
    n = lo.shape[0]
    bound, centre = np.empty(n), np.empty(n)
    useful = np.zeros((n, 4), dtype=np.bool_)
    for t in numba.prange(parts):
        r0, r1 = (t * n) // parts, ((t + 1) * n) // parts
        _box_bound_rows(p0, p1, tv, fp, ip, lo, hi, 0.25 * tolerance, r0, r1, bound, centre, useful)
    return bound, centre, useful


def box_bound(
    p0: NDArray[np.int8], p1: NDArray[np.int8], tv: FloatArray, fp: FloatArray, ip: IntArray,
    lo: FloatArray, hi: FloatArray, tolerance: float,
) -> BoxBounds:  # fmt: skip
    """`FeasibleActionSet.box_bound` for boxes (n, 4) each within one classifier cell:
    the upper bound of F over each box, F's parts' least value at its centre, and per box
    the axes worth splitting."""
    # A box costs its 16 classifier corners and its terrain grids' corners.
    args = (p0, p1, tv, fp, ip, lo, hi, tolerance)
    if parallel(32 * lo.shape[0]):  # a few parts a thread: boxes differ in cost
        return cast(BoxBounds, _box_bound_parallel(*args, 4 * threads()))
    return cast(BoxBounds, _box_bound_serial(*args))


class PackedPyramid(NamedTuple):
    """A max pyramid (`grid.max_pyramid`) as plain arrays: every level's values one after
    the other, in C order, where each starts and its shape (padded with ones to four)."""

    values: NDArray[Any]
    starts: IntArray
    shapes: IntArray


def pack_pyramid(levels: list[NDArray[Any]]) -> PackedPyramid:
    """`PackedPyramid` of a pyramid's levels (at most four axes)."""
    shapes = np.ones((len(levels), 4), dtype=np.intp)
    for k, lv in enumerate(levels):
        shapes[k, : lv.ndim] = lv.shape
    sizes = [lv.size for lv in levels]
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.intp)
    values = np.concatenate([np.ascontiguousarray(lv).reshape(-1) for lv in levels])
    return PackedPyramid(values, starts, shapes)


@_jit
def children(blocks, level, cell_lo, cell_hi):  # type: ignore[no-untyped-def]
    """`pia._children`: the 16 sub-blocks at ``level`` of each block (n, 4), in order (the
    last axis's offset fastest), those overlapping the domain's cells."""
    n = blocks.shape[0]
    out = np.empty((16 * n, 4), dtype=np.intp)
    lo = np.empty(4, dtype=np.intp)
    hi = np.empty(4, dtype=np.intp)
    for d in range(4):
        lo[d] = cell_lo[d] >> level
        hi[d] = cell_hi[d] >> level
    m = 0
    for i in range(n):
        for c in range(16):
            ok = True
            for d in range(4):
                v = 2 * blocks[i, d] + ((c >> (3 - d)) & 1)
                if v < lo[d] or v > hi[d]:
                    ok = False
                    break
            if ok:
                for d in range(4):
                    out[m, d] = 2 * blocks[i, d] + ((c >> (3 - d)) & 1)
                m += 1
    return out[:m].copy()


@_jit
def halve_longest(lo, hi, sigmas, allowed):  # type: ignore[no-untyped-def]
    """Each box split in two across its longest side (in sigmas) among the ``allowed`` axes
    (the PIA search's axes worth splitting), across its longest overall where those have
    no extent; the lower halves, then the upper ones."""
    n = lo.shape[0]
    out_lo = np.empty((2 * n, 4))
    out_hi = np.empty((2 * n, 4))
    for i in range(n):
        k = 0
        best = -np.inf
        for d in range(4):  # the first largest, as np.argmax
            w = (hi[i, d] - lo[i, d]) / sigmas[d] if allowed[i, d] else -1.0
            if w > best:
                best, k = w, d
        if best <= 0:
            best = -np.inf
            for d in range(4):
                w = (hi[i, d] - lo[i, d]) / sigmas[d]
                if w > best:
                    best, k = w, d
        mid = 0.5 * (lo[i, k] + hi[i, k])
        for d in range(4):
            out_lo[i, d], out_hi[i, d] = lo[i, d], hi[i, d]
            out_lo[n + i, d], out_hi[n + i, d] = lo[i, d], hi[i, d]
        out_hi[i, k] = mid
        out_lo[n + i, k] = mid
    return out_lo, out_hi


@_jit
def prune_and_halve(lo, hi, bound, allowed, threshold, sigmas):  # type: ignore[no-untyped-def]
    """One step of the PIA search within cells: the boxes whose bound exceeds
    ``threshold``, in order, each halved as `halve_longest` halves it, and the largest
    bound among the others (NaN if one is NaN, as ``np.max``; -inf if none was pruned)."""
    n = lo.shape[0]
    kept = 0
    pruned = -np.inf
    idx = np.empty(n, dtype=np.intp)
    for i in range(n):
        b = bound[i]
        if b > threshold:
            idx[kept] = i
            kept += 1
        elif b != b or pruned != pruned:
            pruned = np.nan
        elif b > pruned:
            pruned = b
    out_lo, out_hi = halve_longest(lo[idx[:kept]], hi[idx[:kept]], sigmas, allowed[idx[:kept]])
    return out_lo, out_hi, pruned


@_jit
def _max_of(a, b):  # type: ignore[no-untyped-def]
    return a if a >= b else b


@_jit
def _terrain_pyramid(v, ndim):  # type: ignore[no-untyped-def]
    """`terrain_pyramid`'s loops; ``v`` 3-D (a 2-D grid with a last axis of one)."""
    n0, n1, n2 = v.shape
    c = np.array([n0 - 1, n1 - 1, n2 - 1 if ndim == 3 else n2], dtype=np.intp)
    levels, total = 1, c[0] * c[1] * c[2]
    sh = c.copy()
    while max(sh[0], max(sh[1], sh[2])) > 1:
        for a in range(3):
            sh[a] = (sh[a] + 1) // 2
        levels += 1
        total += sh[0] * sh[1] * sh[2]
    values = np.empty(total)
    starts = np.zeros(levels, dtype=np.intp)
    shapes = np.ones((levels, 4), dtype=np.intp)
    shapes[0, :3] = c
    # Level 0: each cell's largest corner, the corners along one axis at a time.
    t = v
    if ndim == 3:
        t = np.empty((n0, n1, c[2]))
        for i in range(n0):
            for j in range(n1):
                for k in range(c[2]):
                    t[i, j, k] = _max_of(v[i, j, k], v[i, j, k + 1])
    u = np.empty((n0, c[1], c[2]))
    for i in range(n0):
        for j in range(c[1]):
            for k in range(c[2]):
                u[i, j, k] = _max_of(t[i, j, k], t[i, j + 1, k])
    for i in range(c[0]):
        for j in range(c[1]):
            for k in range(c[2]):
                values[(i * c[1] + j) * c[2] + k] = _max_of(u[i, j, k], u[i + 1, j, k])
    # Level L + 1: the maxima over blocks of two along each axis of level L (an odd axis's
    # last block holds one), one axis at a time.
    for lv in range(1, levels):
        p = shapes[lv - 1]
        q = shapes[lv]
        for a in range(3):
            q[a] = (p[a] + 1) // 2
        starts[lv] = starts[lv - 1] + p[0] * p[1] * p[2]
        src = values[starts[lv - 1] : starts[lv]].reshape((p[0], p[1], p[2]))
        t = np.empty((p[0], p[1], q[2]))
        for i in range(p[0]):
            for j in range(p[1]):
                for k in range(q[2]):
                    e = min(2 * k + 1, p[2] - 1)
                    t[i, j, k] = _max_of(src[i, j, 2 * k], src[i, j, e])
        u = np.empty((p[0], q[1], q[2]))
        for i in range(p[0]):
            for j in range(q[1]):
                b = min(2 * j + 1, p[1] - 1)
                for k in range(q[2]):
                    u[i, j, k] = _max_of(t[i, 2 * j, k], t[i, b, k])
        dst = values[starts[lv] : starts[lv] + q[0] * q[1] * q[2]].reshape((q[0], q[1], q[2]))
        for i in range(q[0]):
            a = min(2 * i + 1, p[0] - 1)
            for j in range(q[1]):
                for k in range(q[2]):
                    dst[i, j, k] = _max_of(u[2 * i, j, k], u[a, j, k])
    return values, starts, shapes


def terrain_pyramid(values: FloatArray) -> PackedPyramid:
    """The max pyramid of a 2-D or 3-D terrain grid's cells, packed
    (`pack_pyramid(grid.max_pyramid(grid.cell_max(values), -inf))`, the same maxima), in
    one compiled pass instead of a few dozen small numpy reductions and copies."""
    v = np.ascontiguousarray(values, dtype=np.float64)
    if v.ndim not in (2, 3) or min(v.shape) < 2:
        raise ValueError(f"a 2-D or 3-D grid of at least 2 points an axis, got {v.shape}")
    out, starts, shapes = _terrain_pyramid(v if v.ndim == 3 else v[:, :, None], v.ndim)
    return PackedPyramid(out, starts, shapes)


@_jit
def _pyramid_at(starts, shapes, level, i0, i1, i2, i3):  # type: ignore[no-untyped-def]
    """Flat index of block (i0, i1, i2, i3) of a packed pyramid's ``level``, each index
    held to the level's last block (past its top, a pyramid's last level holds the
    maximum of everything)."""
    lv = min(level, len(starts) - 1)
    sh = shapes[lv]
    j0, j1 = min(i0, sh[0] - 1), min(i1, sh[1] - 1)
    j2, j3 = min(i2, sh[2] - 1), min(i3, sh[3] - 1)
    return starts[lv] + ((j0 * sh[1] + j1) * sh[2] + j2) * sh[3] + j3


@_jit
def block_bounds(  # type: ignore[no-untyped-def]
    level, blocks, axes, box, p_weights, p0, p1, p_starts, p_shapes, t_values, t_starts,
    t_shapes, t_grids,
):  # fmt: skip
    """`pia.FeasibleActionSet.block_bound` and `block_extent` at once: per block (n, 4) of
    2^level classifier-grid cells, its extent and the least of the parts' maxima over it
    (the box term's, exact; the classifier's and the terrain grids' from their pyramids).
    ``axes`` (3, 4): the grid's lows, steps, highs; ``box`` (3, 4): the box's lows, highs
    and the sigmas; ``p_weights``: (w0, w1, quantum, has the classifier part); the terrain
    grids' pyramids one after the other (``t_grids`` per grid: its first level's row in
    ``t_starts``, its number of levels, its level offset, its number of axes and their
    dims). The arithmetic is the numpy forms'."""
    n = blocks.shape[0]
    size = 1 << level
    lo = np.empty((n, 4))
    hi = np.empty((n, 4))
    bound = np.empty(n)
    w0, w1, quantum, has_p = p_weights[0], p_weights[1], p_weights[2], p_weights[3] > 0
    for r in range(n):
        b = np.inf
        for d in range(4):
            a = axes[0, d] + float(blocks[r, d] * size) * axes[1, d]
            e = min(axes[0, d] + float((blocks[r, d] + 1) * size) * axes[1, d], axes[2, d])
            lo[r, d] = a
            hi[r, d] = e
            blo, bhi = box[0, d], box[1, d]
            mid = 0.5 * (blo + bhi)
            if a <= mid and mid <= e:
                per = 0.5 * (bhi - blo)
            else:
                per = max(min(a - blo, bhi - a), min(e - blo, bhi - e))
            b = min(b, per / box[2, d])
        if has_p:
            k = _pyramid_at(
                p_starts, p_shapes, level, blocks[r, 0], blocks[r, 1], blocks[r, 2], blocks[r, 3]
            )
            v = w0 * float(p0[k])
            if w1 > 0:
                v = v + w1 * float(p1[k])
            b = min(b, v * quantum)
        for g in range(t_grids.shape[0]):
            first, n_lv, offset, nd = t_grids[g, 0], t_grids[g, 1], t_grids[g, 2], t_grids[g, 3]
            i0 = blocks[r, t_grids[g, 4]]
            i1 = blocks[r, t_grids[g, 5]]
            i2 = blocks[r, t_grids[g, 6]] if nd == 3 else 0
            k = _pyramid_at(
                t_starts[first : first + n_lv], t_shapes[first : first + n_lv], level + offset,
                i0, i1, i2, 0,
            )  # fmt: skip
            b = min(b, t_values[k])
        bound[r] = b
    return bound, lo, hi


@_jit
def _terrain_cell_bound(tv, fp, ip, g, lo, hi, r):  # type: ignore[no-untyped-def]
    """Max over box ``r`` (within one cell) of terrain grid ``g`` and its centre value, by
    `_corner_max4`'s arithmetic (axis 0 first, the box's ends for the max, the middles for
    the centre) for a grid of two or three axes."""
    f, i = FP_TERRAIN + FP_T * g, IP_TERRAIN + IP_T * g
    n = ip[i]
    d0, d1 = ip[i + 1], ip[i + 2]
    c0, a0, m0, b0 = _axis_fractions(fp[f], fp[f + 3], ip[i + 5], lo[r, d0], hi[r, d0])
    c1, a1, m1, b1 = _axis_fractions(fp[f + 1], fp[f + 4], ip[i + 6], lo[r, d1], hi[r, d1])
    s0, s1 = ip[i + 8], ip[i + 9]
    base = ip[i + 11] + c0 * s0 + c1 * s1
    sc = 1.0 * fp[f + 9]
    if n == 2:
        v00, v10 = sc * tv[base], sc * tv[base + s0]
        v01, v11 = sc * tv[base + s1], sc * tv[base + s0 + s1]
        best = -np.inf
        for x in (a0, b0):
            t0, t1 = _lerp(v00, v10, x), _lerp(v01, v11, x)
            best = max(best, _lerp(t0, t1, a1), _lerp(t0, t1, b1))
        return best, _lerp(_lerp(v00, v10, m0), _lerp(v01, v11, m0), m1)
    d2 = ip[i + 3]
    c2, a2, m2, b2 = _axis_fractions(fp[f + 2], fp[f + 5], ip[i + 7], lo[r, d2], hi[r, d2])
    s2 = ip[i + 10]
    base += c2 * s2
    v000, v100 = sc * tv[base], sc * tv[base + s0]
    v010, v110 = sc * tv[base + s1], sc * tv[base + s0 + s1]
    v001, v101 = sc * tv[base + s2], sc * tv[base + s0 + s2]
    v011, v111 = sc * tv[base + s1 + s2], sc * tv[base + s0 + s1 + s2]
    best = -np.inf
    for x in (a0, b0):
        t00, t10 = _lerp(v000, v100, x), _lerp(v010, v110, x)
        t01, t11 = _lerp(v001, v101, x), _lerp(v011, v111, x)
        for y in (a1, b1):
            u0, u1 = _lerp(t00, t10, y), _lerp(t01, t11, y)
            best = max(best, _lerp(u0, u1, a2), _lerp(u0, u1, b2))
    t00, t10 = _lerp(v000, v100, m0), _lerp(v010, v110, m0)
    t01, t11 = _lerp(v001, v101, m0), _lerp(v011, v111, m0)
    return best, _lerp(_lerp(t00, t10, m1), _lerp(t01, t11, m1), m2)


@_jit
def _terrain_fine_bound(tv, fp, ip, g, lo, hi, r):  # type: ignore[no-untyped-def]
    """`Grid.max_over_boxes` of terrain grid ``g`` over box ``r`` (at most two of its cells
    along each axis): the interpolant at {low end, grid line inside, high end} per axis."""
    i = IP_TERRAIN + IP_T * g
    n = ip[i]
    a0, m0, b0 = _with_line(fp, ip, g, 0, lo, hi, r)
    a1, m1, b1 = _with_line(fp, ip, g, 1, lo, hi, r)
    a2, m2, b2 = a0, a0, a0
    if n == 3:
        a2, m2, b2 = _with_line(fp, ip, g, 2, lo, hi, r)
    best = -np.inf
    for u in (a0, m0, b0):
        for v in (a1, m1, b1):
            if n == 3:
                for w in (a2, m2, b2):
                    best = max(best, _interp_t(tv, fp, ip, g, u, v, w))
            else:
                best = max(best, _interp_t(tv, fp, ip, g, u, v, 0.0))
    return best


@_jit
def _with_line(fp, ip, g, e, lo, hi, r):  # type: ignore[no-untyped-def]
    """Along axis ``e`` of terrain grid ``g``: the box's low end, the grid line inside it
    (the low end when there is none) and its high end."""
    f, i = FP_TERRAIN + FP_T * g, IP_TERRAIN + IP_T * g
    d = ip[i + 1 + e]
    a, b = lo[r, d], hi[r, d]
    above = np.floor((a - fp[f + e]) / fp[f + 3 + e] + 1e-9) + 1.0
    line = fp[f + e] + above * fp[f + 3 + e]
    return a, (line if (line < b and line > a) else a), b


@_jit
def _column_distances(feature, invert, far, j0, j1, col):  # type: ignore[no-untyped-def]
    """For columns ``j0`` to ``j1`` - 1: the distance (cells) along the column from each
    cell to the nearest one where ``feature`` differs from ``invert``, ``far`` where the
    column has none (two scans, row by row: cache-friendly)."""
    ny = feature.shape[0]
    for j in range(j0, j1):
        col[0, j] = 0 if feature[0, j] != invert else far
    for i in range(1, ny):
        for j in range(j0, j1):
            col[i, j] = 0 if feature[i, j] != invert else min(col[i - 1, j] + 1, far)
    for i in range(ny - 2, -1, -1):
        for j in range(j0, j1):
            col[i, j] = min(col[i, j], col[i + 1, j] + 1)


@_jit
def _row_squared(g, s, t, out):  # type: ignore[no-untyped-def]
    """Meijster's second phase on one row, in integers: ``out[x]`` = min over u of
    (x - u)^2 + g[u]^2, the columns' distances ``g`` (a column without a feature holds a
    distance larger than any in the grid, so a row over such columns only comes out
    larger than any true distance). ``s``, ``t``: scratch."""
    n = len(g)
    q = 0
    s[0] = 0
    t[0] = 0
    for u in range(1, n):
        gu = g[u] * g[u]
        while q >= 0:
            a = t[q] - s[q]
            b = t[q] - u
            if a * a + g[s[q]] * g[s[q]] <= b * b + gu:
                break
            q -= 1
        if q < 0:
            q = 0
            s[0] = u
        else:
            i = s[q]
            w = 1 + (u * u - i * i + gu - g[i] * g[i]) // (2 * (u - i))
            if w < n:
                q += 1
                s[q] = u
                t[q] = w
    for x in range(n - 1, -1, -1):
        d = x - s[q]
        out[x] = d * d + g[s[q]] * g[s[q]]
        if x == t[q]:
            q -= 1


@_jit
def _row_squared_float(g, far, scratch, out):  # type: ignore[no-untyped-def]
    """`_row_squared` of one row of column distances (``far``: none in the column) into
    ``out`` as floats, inf where the grid has no feature; ``scratch``: (3, len(g))."""
    _row_squared(g, scratch[0], scratch[1], scratch[2])
    none = far * far
    for j in range(len(g)):
        out[j] = np.inf if scratch[2, j] >= none else float(scratch[2, j])


@_jit
def _squared_edt_rows(col, far, i0, i1, out):  # type: ignore[no-untyped-def]
    """`_row_squared_float` of rows ``i0`` to ``i1`` - 1 of the column distances."""
    scratch = np.empty((3, col.shape[1]), dtype=np.int64)
    for i in range(i0, i1):
        _row_squared_float(col[i], far, scratch, out[i])


@_jit
def squared_edt(feature):  # type: ignore[no-untyped-def]
    """Squared Euclidean distance (in cells) from every cell of a 2-D grid to the nearest
    ``feature`` cell (0 on them; inf everywhere when there is none): the exact transform
    (Meijster's two phases: the distance along each column by two scans, then the lower
    envelope of parabolas along each row, in integers), the same integers whose roots
    `scipy.ndimage.distance_transform_edt` returns."""
    ny, nx = feature.shape
    far = ny + nx + 1  # more than any distance in the grid: no feature in the column
    col = np.empty((ny, nx), dtype=np.int64)
    _column_distances(feature, False, far, 0, nx, col)
    g = np.empty((ny, nx))
    _squared_edt_rows(col, far, 0, ny, g)
    return g


@_jit
def _crossings_along(v, n, inner, step, l0, l1, out):  # type: ignore[no-untyped-def]
    """For lines ``l0`` to ``l1`` - 1 along one axis of a C-ordered grid (lines of ``n``
    points ``inner`` apart in the flat ``v``, line l starting at (l // inner) n inner + l %
    inner): the squared distance, along the axis in units of ``step``, from each point to
    the nearest zero crossing on its line, inf where the line has none. A crossing lies
    between points i and i + 1 whose signs (>= 0) differ, at i + v_i / (v_i - v_(i+1))
    (linear interpolation); the difference is formed as ``q * step - p * step``, as a k-d
    tree over the scaled points forms it."""
    for line in range(l0, l1):
        base = (line // inner) * n * inner + line % inner
        last = -np.inf  # the nearest crossing at or before q
        for q in range(n):
            if q > 0:
                a = v[base + (q - 1) * inner]
                b = v[base + q * inner]
                if (a >= 0.0) != (b >= 0.0):
                    last = (q - 1) + a / (a - b)
            if last == -np.inf:
                out[base + q * inner] = np.inf
            else:
                d = q * step - last * step
                out[base + q * inner] = d * d
        after = np.inf  # the nearest at or after q
        for q in range(n - 2, -1, -1):
            a = v[base + q * inner]
            b = v[base + (q + 1) * inner]
            if (a >= 0.0) != (b >= 0.0):
                after = q + a / (a - b)
            if after != np.inf:
                d = after * step - q * step
                out[base + q * inner] = min(out[base + q * inner], d * d)


@_jit
def _scaled_envelope(f, n, step, v, z, out):  # type: ignore[no-untyped-def]
    """1-D squared distance transform (Felzenszwalb and Huttenlocher) of points ``step``
    apart: ``out[p]`` = min over q of (p step - q step)^2 + f[q], over the q where f is
    finite (inf where none is); ``v``, ``z``: scratch."""
    k = -1
    for q in range(n):
        if f[q] == np.inf:
            continue
        xq = q * step
        fq = f[q] + xq * xq
        while k >= 0:
            xr = v[k] * step
            s = (fq - (f[v[k]] + xr * xr)) / (2.0 * (xq - xr))
            if s <= z[k]:
                k -= 1
            else:
                break
        k += 1
        v[k] = q
        if k == 0:
            z[k] = -np.inf
        else:
            xr = v[k - 1] * step
            z[k] = (fq - (f[v[k - 1]] + xr * xr)) / (2.0 * (xq - xr))
    if k < 0:
        for p in range(n):
            out[p] = np.inf
        return
    j = 0
    for p in range(n):
        xp = p * step
        while j < k and z[j + 1] < xp:
            j += 1
        d = xp - v[j] * step
        out[p] = d * d + f[v[j]]


@_jit
def _envelope_along(g, n, inner, step, l0, l1):  # type: ignore[no-untyped-def]
    """`_scaled_envelope` in place on lines ``l0`` to ``l1`` - 1 of ``g`` along one axis
    (laid out as in `_crossings_along`)."""
    f = np.empty(n)
    line_out = np.empty(n)
    hull = np.empty(n, dtype=np.intp)
    z = np.empty(n + 1)
    for line in range(l0, l1):
        base = (line // inner) * n * inner + line % inner
        for i in range(n):
            f[i] = g[base + i * inner]
        _scaled_envelope(f, n, step, hull, z, line_out)
        for i in range(n):
            g[base + i * inner] = line_out[i]


@_jit
def _inner(shape, axis):  # type: ignore[no-untyped-def]
    out = 1
    for a in range(axis + 1, len(shape)):
        out *= shape[a]
    return out


@_jit
def _crossing_sq_distance_serial(v, shape, steps):  # type: ignore[no-untyped-def]
    nd = len(shape)
    total = v.size
    best = np.full(total, np.inf)
    g = np.empty(total)
    for k in range(nd):
        _crossings_along(v, shape[k], _inner(shape, k), steps[k], 0, total // shape[k], g)
        for j in range(nd):
            if j != k:
                _envelope_along(g, shape[j], _inner(shape, j), steps[j], 0, total // shape[j])
        for i in range(total):
            best[i] = min(best[i], g[i])
    return best


@_pjit
def _crossing_passes_parallel(v, shape, steps, parts, best, g):  # type: ignore[no-untyped-def]
    nd = len(shape)
    total = v.size
    for k in range(nd):
        n, inner = shape[k], _inner(shape, k)
        lines = total // n
        for t in numba.prange(parts):
            _crossings_along(v, n, inner, steps[k], t * lines // parts, (t + 1) * lines // parts, g)
        for j in range(nd):
            if j != k:
                n, inner = shape[j], _inner(shape, j)
                lines = total // n
                for t in numba.prange(parts):
                    l0, l1 = t * lines // parts, (t + 1) * lines // parts
                    _envelope_along(g, n, inner, steps[j], l0, l1)
        for i in numba.prange(total):
            best[i] = min(best[i], g[i])


def _crossing_sq_distance_parallel(
    v: FloatArray, shape: IntArray, steps: FloatArray, parts: int
) -> FloatArray:
    best = np.full(v.size, np.inf)
    _crossing_passes_parallel(v, shape, steps, parts, best, np.empty(v.size))
    return best


def crossing_sq_distance(v: FloatArray, shape: IntArray, steps: FloatArray) -> FloatArray:
    """Squared distance from every point of a C-ordered grid (flat ``v``, any number of
    axes ``shape``, ``steps`` apart along each) to the nearest zero crossing of ``v`` on the
    grid's edges (`_crossings_along`): the exact transform, by separable passes. The
    crossings on the edges along axis k differ from grid points in coordinate k only, so
    their transform is the distance along k on each line, then the lower envelope of
    parabolas (Felzenszwalb and Huttenlocher) along each other axis in turn; the result is
    the least over k. inf everywhere when there is no crossing. Each pass is over lines
    that do not depend on one another: the threaded form gives the same values."""
    if parallel(v.size * len(shape)):
        parts = 4 * threads()
        out: FloatArray = _crossing_sq_distance_parallel(v, shape, steps, parts)
    else:
        out = _crossing_sq_distance_serial(v, shape, steps)
    return out


@_jit
def _clearance_rows(allowed, inside, outside, far, half, res, i0, i1, out):  # type: ignore[no-untyped-def]
    """Rows ``i0`` to ``i1`` - 1 of the clearance: from the column distances to the
    nearest other cell (``inside``) and to the nearest allowed one (``outside``)."""
    nx = allowed.shape[1]
    scratch = np.empty((3, nx), dtype=np.int64)
    d_in = np.empty(nx)
    d_out = np.empty(nx)
    for i in range(i0, i1):
        _row_squared_float(inside[i], far, scratch, d_in)
        _row_squared_float(outside[i], far, scratch, d_out)
        for j in range(nx):
            if allowed[i, j]:
                out[i, j] = np.sqrt(d_in[j]) * res - half
            else:
                out[i, j] = -(np.sqrt(d_out[j]) * res - half)


@_jit
def _clearance_values_serial(allowed, res):  # type: ignore[no-untyped-def]
    ny, nx = allowed.shape
    far = ny + nx + 1
    inside = np.empty((ny, nx), dtype=np.int64)  # to the nearest other cell, along columns
    outside = np.empty((ny, nx), dtype=np.int64)  # to the nearest allowed one
    _column_distances(allowed, True, far, 0, nx, inside)
    _column_distances(allowed, False, far, 0, nx, outside)
    out = np.empty((ny, nx))
    _clearance_rows(allowed, inside, outside, far, 0.5 * res, res, 0, ny, out)
    return out


@_pjit
def _clearance_values_parallel(allowed, res, parts):  # type: ignore[no-untyped-def]
    ny, nx = allowed.shape
    far = ny + nx + 1
    inside = np.empty((ny, nx), dtype=np.int64)
    outside = np.empty((ny, nx), dtype=np.int64)
    for p in numba.prange(2 * parts):  # blocks of columns, both transforms
        k = p % parts
        j0, j1 = k * nx // parts, (k + 1) * nx // parts
        if p < parts:
            _column_distances(allowed, True, far, j0, j1, inside)
        else:
            _column_distances(allowed, False, far, j0, j1, outside)
    out = np.empty((ny, nx))
    for k in numba.prange(parts):  # blocks of rows
        i0, i1 = k * ny // parts, (k + 1) * ny // parts
        _clearance_rows(allowed, inside, outside, far, 0.5 * res, res, i0, i1, out)
    return out


def clearance_values(allowed: NDArray[np.bool_], res: float) -> FloatArray:
    """`terrain_set.ClearanceMap.from_mask`'s values where both kinds of cell occur: the
    distance (m) from each allowed cell to the nearest other, less half a cell, and minus
    that from each other cell to the nearest allowed one."""
    if parallel(allowed.size):
        parts = min(allowed.shape[0], allowed.shape[1], 4 * threads())
        out: FloatArray = _clearance_values_parallel(allowed, res, parts)
    else:
        out = _clearance_values_serial(allowed, res)
    return out


@_jit
def enclosed_any(allowed):  # type: ignore[no-untyped-def]
    """Whether some disallowed cell of a 2-D grid is cut off from the grid's border by
    allowed ones: a region of disallowed cells (4-connected, as `scipy.ndimage.label`
    joins them by default) that touches no border cell. One flood from the border's
    disallowed cells, then a look for any it did not reach."""
    ny, nx = allowed.shape
    seen = np.zeros((ny, nx), dtype=np.bool_)
    stack = np.empty(ny * nx, dtype=np.int64)
    top = 0
    for i in range(ny):
        for j in range(nx):
            if (i == 0 or j == 0 or i == ny - 1 or j == nx - 1) and not allowed[i, j]:
                seen[i, j] = True
                stack[top] = i * nx + j
                top += 1
    while top > 0:
        top -= 1
        i, j = divmod(stack[top], nx)
        for di, dj in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            a, b = i + di, j + dj
            if 0 <= a < ny and 0 <= b < nx and not allowed[a, b] and not seen[a, b]:
                seen[a, b] = True
                stack[top] = a * nx + b
                top += 1
    for i in range(ny):
        for j in range(nx):
            if not allowed[i, j] and not seen[i, j]:
                return True
    return False


@_jit
def _flight_progress(d, t, df_lo, df_hi, slack):  # type: ignore[no-untyped-def]
    """The ends of the turn's progress at travel ``t`` from a take-off at ``d``. The
    progress at s = (x + d_i) / (d_i + d_f) lies in [max(s - lag, -counter), s] before s =
    lead_from and [s - lag, min(s + lead, 1)] after it (``slack`` = (lag, lead, counter,
    lead_from)); s runs over the d_f from ``df_lo`` to ``df_hi``. (It does not depend on
    psi_i: the walk reads it once for all psi_i.)"""
    lag, lead, counter, lead_from = slack
    p_lo = max(_clip(t / (d + df_hi), 0.0, 1.0) - lag, -counter)
    s_hi = _clip(t / (d + df_lo), 0.0, 1.0)
    p_hi = min(s_hi + lead, 1.0) if s_hi >= lead_from else s_hi
    return p_lo, p_hi


@_jit
def _band_ends(psi_i, turn, p_lo, p_hi, y_lo, y_step, n_yaw, tol):  # type: ignore[no-untyped-def]
    """The ends (indices of sampled yaws) of the yaw band psi_i + ``turn`` times the
    progress in [``p_lo``, ``p_hi``] (`_flight_progress`), widened by ``tol``, rounded to the
    nearest sampled yaws ``y_lo + y_step k`` (every yaw of the band lies within half a step
    of one of them: the sampled clearances have that cover taken off)."""
    ya = psi_i + turn * p_lo
    yb = psi_i + turn * p_hi
    ia = int(_clip(np.floor((min(ya, yb) - tol - y_lo) / y_step + 0.5), 0.0, n_yaw - 1.0))
    ib = int(_clip(np.floor((max(ya, yb) + tol - y_lo) / y_step + 0.5), 0.0, n_yaw - 1.0))
    return ia, ib


@_jit
def _spread(t, spread):  # type: ignore[no-untyped-def]
    """How far the legs may have spread beyond the stance's outline over the positions
    within half a step of travel t: (at most, per metre, half step, from) = ``spread``
    (positions before a travel of ``from`` are not checked)."""
    most, per_m, half, _ = spread
    return min(per_m * (t + half), most)


@_jit
def _band_min(tables, e, j, ia, ib):  # type: ignore[no-untyped-def]
    lv = 0
    while (2 << lv) <= ib - ia + 1:
        lv += 1
    return min(tables[e, lv, j, ia], tables[e, lv, j, ib - (1 << lv) + 1])


@_jit
def _flight_rows(  # type: ignore[no-untyped-def]
    count, tables, spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear, y_lo, y_step, n_yaw,
    slack, tol, q0, q1, out,
):  # fmt: skip
    """The walk over the ``relevant`` points of the (d_i, psi_i, psi_f) grid (its (d_i,
    psi_f) pairs ``q0`` to ``q1`` - 1, in C order, each with every psi_i) and the path's
    positions from ``from`` (``spread[3]``) that both flight kernels make, each band once
    per point and position (`_flight_progress`, `_band_ends`). With ``count`` (2, positions,
    yaws + 1) it marks the bands' ends there (`flight_needed`); else it writes to ``out``,
    per point, the least over its positions of the clearance over its band read from
    ``tables`` (`flight_band_min`). At a ``clear`` position every yaw's table entry is the
    same bound: no band is needed, and none is marked."""
    mark = count.shape[0] > 0
    n_i = len(pi)
    best = np.empty(n_i)
    for q in range(q0, q1):
        a, c = q // len(pf), q % len(pf)
        b_first, b_last = n_i, -1
        for b in range(n_i):
            best[b] = np.inf
            if relevant[a, b, c]:
                b_first, b_last = min(b_first, b), b
        if b_last < 0:
            continue
        for j in range(len(xs)):
            t = xs[j] + di[a]
            if t < spread[3] - spread[2] - 1e-9:  # its half step reaches `from`
                continue
            grown = _spread(t, spread)
            if clear[j]:
                if mark:
                    continue
                v = tables[1, 0, j, 0]
                if grown < spread[0]:
                    v = max(v, tables[0, 0, j, 0] - grown)
                for b in range(n_i):
                    if relevant[a, b, c]:
                        best[b] = min(best[b], v)
                continue
            p_lo, p_hi = _flight_progress(di[a], t, df_lo[c], df_hi[c], slack)
            if mark:
                # The band's ends grow with psi_i (its weight 1 - progress is >= 0), so the
                # bands of every psi_i between the first and the last relevant one lie
                # between those two's ends: a yaw to spare each side for rounding.
                ia, _ = _band_ends(
                    pi[b_first], pf[c] - pi[b_first], p_lo, p_hi, y_lo, y_step, n_yaw, tol
                )
                _, ib = _band_ends(
                    pi[b_last], pf[c] - pi[b_last], p_lo, p_hi, y_lo, y_step, n_yaw, tol
                )
                ia, ib = max(ia - 1, 0), min(ib + 1, n_yaw - 1)
                for e in range(2):
                    if e == 1 or grown < spread[0]:
                        count[e, j, ia] += 1
                        count[e, j, ib + 1] -= 1
                continue
            for b in range(b_first, b_last + 1):
                if not relevant[a, b, c]:
                    continue
                ia, ib = _band_ends(pi[b], pf[c] - pi[b], p_lo, p_hi, y_lo, y_step, n_yaw, tol)
                v = _band_min(tables, 1, j, ia, ib)
                if grown < spread[0]:
                    v = max(v, _band_min(tables, 0, j, ia, ib) - grown)
                best[b] = min(best[b], v)
        if not mark:
            for b in range(n_i):
                if relevant[a, b, c]:
                    out[a, b, c] = best[b]


@_jit
def _running_any(count, out, e, j):  # type: ignore[no-untyped-def]
    run = 0
    for y in range(out.shape[2]):
        run += count[e, j, y]
        out[e, j, y] = run > 0


@_jit
def _needed_from_counts(count, n_yaw):  # type: ignore[no-untyped-def]
    """The yaws under at least one band: a running sum of the marks along the yaws."""
    out = np.zeros((2, count.shape[1], n_yaw), dtype=np.bool_)
    for e in range(2):
        for j in range(count.shape[1]):
            _running_any(count, out, e, j)
    return out


@_jit
def _flight_needed_serial(  # type: ignore[no-untyped-def]
    spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear, y_lo, y_step, n_yaw, slack, tol_rad
):
    count = np.zeros((2, len(xs), n_yaw + 1), dtype=np.int64)
    no_tables = np.zeros((0, 0, 0, 0))
    no_out = np.zeros((0, 0, 0))
    _flight_rows(
        count, no_tables, spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear, y_lo, y_step,
        n_yaw, slack, tol_rad, 0, len(di) * len(pf), no_out,
    )  # fmt: skip
    return _needed_from_counts(count, n_yaw)


@_pjit
def _flight_marks_parallel(  # type: ignore[no-untyped-def]
    counts, no_tables, no_out, spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear, y_lo,
    y_step, n_yaw, slack, tol_rad,
):  # fmt: skip
    # Only the loop over parts here: numba's threaded compile of anything more costs
    # seconds on a fresh machine.
    parts = counts.shape[0]
    n = len(di) * len(pf)
    for t in numba.prange(parts):
        _flight_rows(
            counts[t], no_tables, spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear, y_lo,
            y_step, n_yaw, slack, tol_rad, (t * n) // parts, ((t + 1) * n) // parts, no_out,
        )  # fmt: skip


def _flight_needed_parallel(
    spread: tuple[float, ...], xs: FloatArray, di: FloatArray, pi: FloatArray, pf: FloatArray,
    df_lo: FloatArray, df_hi: FloatArray, relevant: NDArray[np.bool_],
    clear: NDArray[np.bool_], y_lo: float, y_step: float, n_yaw: int,
    slack: tuple[float, ...], tol_rad: float, parts: int,
) -> NDArray[np.bool_]:  # fmt: skip
    counts = np.zeros((parts, 2, len(xs), n_yaw + 1), dtype=np.int64)  # a count a part
    _flight_marks_parallel(
        counts, np.zeros((0, 0, 0, 0)), np.zeros((0, 0, 0)), spread, xs, di, pi, pf, df_lo,
        df_hi, relevant, clear, y_lo, y_step, n_yaw, slack, tol_rad,
    )  # fmt: skip
    count = counts.sum(axis=0)  # integers: the same sums in any order
    out: NDArray[np.bool_] = _needed_from_counts(count, n_yaw)
    return out


def flight_needed(
    spread: tuple[float, ...], xs: FloatArray, di: FloatArray, pi: FloatArray, pf: FloatArray,
    df_lo: FloatArray, df_hi: FloatArray, relevant: NDArray[np.bool_],
    clear: NDArray[np.bool_], y_lo: float, y_step: float, n_yaw: int,
    slack: tuple[float, ...], tol_rad: float,
) -> NDArray[np.bool_]:  # fmt: skip
    """Which (envelope: 0 the stance's, 1 the flight's; path position; sampled yaw) the
    bands of the ``relevant`` points of the (d_i, psi_i, psi_f) grid use (`flight_band_min`)
    at the positions not ``clear``: each band adds one at its first yaw and takes one off
    past its last, and a running sum along the yaws counts the bands over each."""
    args = (
        spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear, y_lo, y_step, n_yaw, slack,
        tol_rad,
    )  # fmt: skip
    if parallel(int(np.count_nonzero(relevant)) * len(xs)):
        parts = min(len(di) * len(pf), 4 * threads())
        return _flight_needed_parallel(*args, parts)
    return cast(NDArray[np.bool_], _flight_needed_serial(*args))


@_jit
def _flight_band_min_serial(  # type: ignore[no-untyped-def]
    tables, spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear, y_lo, y_step, slack, tol_rad
):
    no_count = np.zeros((0, 0, 0), dtype=np.int64)
    out = np.full((len(di), len(pi), len(pf)), np.inf)
    _flight_rows(
        no_count, tables, spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear, y_lo, y_step,
        tables.shape[3], slack, tol_rad, 0, len(di) * len(pf), out,
    )  # fmt: skip
    return out


@_pjit
def _flight_band_rows_parallel(  # type: ignore[no-untyped-def]
    out, no_count, tables, spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear, y_lo,
    y_step, slack, tol_rad,
):  # fmt: skip
    # Only the loop here (allocations outside: each array expression in a threaded
    # function is a threaded loop of its own to compile).
    for q in numba.prange(len(di) * len(pf)):
        _flight_rows(
            no_count, tables, spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear, y_lo,
            y_step, tables.shape[3], slack, tol_rad, q, q + 1, out,
        )  # fmt: skip


def _flight_band_min_parallel(
    tables: FloatArray, spread: tuple[float, ...], xs: FloatArray, di: FloatArray,
    pi: FloatArray, pf: FloatArray, df_lo: FloatArray, df_hi: FloatArray,
    relevant: NDArray[np.bool_], clear: NDArray[np.bool_], y_lo: float, y_step: float,
    slack: tuple[float, ...], tol_rad: float,
) -> FloatArray:  # fmt: skip
    out = np.full((len(di), len(pi), len(pf)), np.inf)
    _flight_band_rows_parallel(
        out, np.zeros((0, 0, 0), dtype=np.int64), tables, spread, xs, di, pi, pf, df_lo, df_hi,
        relevant, clear, y_lo, y_step, slack, tol_rad,
    )  # fmt: skip
    return out


def flight_band_min(
    tables: FloatArray, spread: tuple[float, ...], xs: FloatArray, di: FloatArray,
    pi: FloatArray, pf: FloatArray, df_lo: FloatArray, df_hi: FloatArray,
    relevant: NDArray[np.bool_], clear: NDArray[np.bool_], y_lo: float, y_step: float,
    slack: tuple[float, ...], tol_rad: float,
) -> FloatArray:  # fmt: skip
    """`terrain_set.flight_clearance` at the ``relevant`` points of its (d_i, psi_i, psi_f)
    grid (inf elsewhere): the least over the path's positions x in [-d_i, 0] of the least
    envelope clearance over the yaws of its band there (`_flight_progress`, `_band_ends`).
    ``tables[e, l, j, y]``: the minimum over yaws y .. y + 2^l - 1 at position ``xs[j]`` of
    envelope e (0: the stance's outline, 1: the flight's); at a ``clear`` position, one
    bound for every yaw and level (so any band's minimum is that bound). Where the legs
    have spread by g beyond the stance's outline (`_spread`), the robot lies within both
    the flight's outline and the stance's grown by g: its clearance is at least the flight
    outline's and at least the stance outline's less g."""
    work = int(np.count_nonzero(relevant)) * len(xs)
    f = _flight_band_min_parallel if parallel(work) else _flight_band_min_serial
    args = (
        tables, spread, xs, di, pi, pf, df_lo, df_hi, relevant, clear, y_lo, y_step, slack,
        tol_rad,
    )  # fmt: skip
    out: FloatArray = f(*args)
    return out


def warm_up() -> None:
    """Compile (or load from the disk cache) every kernel for the argument types the
    library passes, so that the first plan or search does not pay for it."""
    layout4 = (np.zeros(4), np.ones(4), np.ones(4), np.zeros(4, dtype=np.intp))
    strides4 = np.array([8, 4, 2, 1], dtype=np.intp)
    cells = np.zeros(16, dtype=np.int8)
    layout2 = (np.zeros(2), np.ones(2), np.ones(2), np.zeros(2, dtype=np.intp))
    grid2 = (np.zeros((2, 2)), (0, 1), 0, (*layout2, np.array([2, 1], dtype=np.intp)), 1.0)
    box = (np.zeros(4), np.ones(4), np.ones(4))
    layout3 = (np.zeros(3), np.ones(3), np.ones(3), np.zeros(3, dtype=np.intp))
    grid3 = (np.zeros((2, 2, 2)), (0, 1, 3), 0, (*layout3, np.array([4, 2, 1], dtype=np.intp)), 1.0)
    ps = pack_set(box, (cells, cells, (1.0, 0.0, 0.1), (*layout4, strides4)), [grid2] * 3 + [grid3])
    x = np.full((1, 4), 0.5)
    # Both forms of each kernel with both (`parallel` picks one by the call's size).
    for form in ("serial", "parallel"):
        kern = {name: globals()[f"_{name}_{form}"] for name in _TWO_FORMS}
        extra = (1,) if form == "parallel" else ()  # the parts
        kern["set_value"](*ps, x)
        kern["box_bound"](*ps, x, x, 0.1, *extra)
        kern["clearance_values"](np.eye(3, dtype=np.bool_), 0.02, *extra)
        signs = (np.array([-1.0, 1.0]), np.array([2], dtype=np.intp), np.ones(1))
        kern["crossing_sq_distance"](*signs, *extra)
        v = np.zeros(1)
        grid = np.array([0.0, 0.0, 1.0, 0.0, 0.0])
        kern["footprint_min"](np.zeros((2, 2)), v, v, v, v, v, v, grid, 1.0, *extra)
        _footprint_clear(np.zeros((2, 2)), v, v, v, v, v, v, grid, 1.0, 0.0)
        kern["regions_min"](
            np.zeros((2, 2)), v, v, v, v, np.zeros(1, dtype=np.intp),
            np.array([0, 1], dtype=np.intp), v, v, np.array([0, 1], dtype=np.intp), grid, 1.0,
        )  # fmt: skip
        one = np.ones(1)
        yes = np.ones((1, 1, 1), dtype=np.bool_)
        slack = (0.1, 0.1, 0.1, 0.3)
        spread = (0.1, 1.0, 0.01, 0.0)
        no = np.zeros(1, dtype=np.bool_)
        flight = (spread, -v, one, v, v, one, one, yes, no, 0.0, 1.0)
        kern["flight_needed"](*flight, 1, slack, 0.1, *extra)
        tables = np.zeros((2, 1, 1, 1))
        kern["flight_band_min"](tables, *flight, slack, 0.1)
    polish(*ps, x, np.zeros(1), np.zeros(4), np.ones(4), 0.5, np.eye(4))
    pyr = pack_pyramid([np.zeros((1, 1, 1, 1), dtype=np.int8)])
    t_pyr = pack_pyramid([np.zeros((1, 1))])
    rows = np.zeros((1, 7), dtype=np.intp)
    rows[0, :4] = (0, 1, 0, 2)
    block_bounds(
        0, np.zeros((1, 4), dtype=np.intp), np.ones((3, 4)), np.ones((3, 4)), np.ones(4),
        pyr.values, pyr.values, pyr.starts, pyr.shapes, t_pyr.values, t_pyr.starts,
        t_pyr.shapes, rows,
    )  # fmt: skip
    squared_edt(np.eye(3, dtype=np.bool_))
    enclosed_any(np.eye(3, dtype=np.bool_))
    children(np.zeros((1, 4), dtype=np.intp), 0, np.zeros(4, np.intp), np.ones(4, np.intp))
    halve_longest(np.zeros((1, 4)), np.ones((1, 4)), np.ones(4), np.ones((1, 4), np.bool_))
    prune_and_halve(
        np.zeros((1, 4)), np.ones((1, 4)), np.ones(1), np.ones((1, 4), np.bool_), 0.0, np.ones(4)
    )
    terrain_pyramid(np.zeros((2, 2)))
    terrain_pyramid(np.zeros((2, 2, 2)))
    lipschitz(np.zeros((2, 2)), 1.0)


# The kernels compiled in a serial and a parallel form (``_NAME_serial``, ``_NAME_parallel``).
_TWO_FORMS = (
    "set_value", "box_bound", "clearance_values", "crossing_sq_distance", "footprint_min",
    "flight_needed", "flight_band_min", "regions_min",
)  # fmt: skip
