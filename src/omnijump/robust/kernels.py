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

The feasible set is passed as `PackedSet`, five plain arrays (a tuple of arrays would cost
reference counts at every access in the inner loops): the classifier's two blended int8
slices (4-D, flat), the three terrain grids (2-D, float64) one after the other, and the
numbers: the box of parameter ranges, the sigmas, the slices' weights and layout (lows,
steps, last index, last cell, strides) and each terrain grid's (`FP_*` and `IP_*` say
where each lies).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from omnijump.geometry import FloatArray

IntArray = NDArray[np.intp]


Layout = tuple[FloatArray, FloatArray, FloatArray, IntArray, IntArray]


class PackedSet(NamedTuple):
    """A `FeasibleActionSet` as plain arrays (see the module docstring)."""

    p0: NDArray[np.int8]  # flat slices of the classifier's field
    p1: NDArray[np.int8]
    terrain: FloatArray  # the three terrain grids, flat, one after the other
    fp: FloatArray  # the numbers (FP_*)
    ip: IntArray  # the integers (IP_*)


# Where each number lies in ``fp``: box lows, highs and sigmas (4 each), the slices'
# weights (w0, w1, quantum), their grid's lows, steps and last indices (4 each), then per
# terrain grid (FP_TERRAIN + 8 g): lows, steps and last indices (2 each) and its scale.
FP_BOX_LO, FP_BOX_HI, FP_SIGMA, FP_WEIGHTS = 0, 4, 8, 12
FP_P_LO, FP_P_STEP, FP_P_TOP, FP_TERRAIN = 16, 20, 24, 28
FP_SIZE = FP_TERRAIN + 3 * 8
# In ``ip``: whether there is a classifier part, how many terrain grids (0 or 3), the
# slices' last cells and strides (4 each), then per terrain grid (IP_TERRAIN + 8 g): its
# two dims, its offset (1: twice as fine as the classifier's grid), last cells, strides
# (2 each) and where its values start in ``terrain``.
IP_HAS_P, IP_N_T, IP_P_CELL, IP_P_STRIDE, IP_TERRAIN = 0, 1, 4, 8, 12
IP_SIZE = IP_TERRAIN + 3 * 8


def pack_set(
    box: tuple[FloatArray, FloatArray, FloatArray],
    physical: tuple[NDArray[np.int8], NDArray[np.int8], tuple[float, float, float], Layout] | None,
    terrain: list[tuple[FloatArray, tuple[int, int], int, Layout, float]],
) -> PackedSet:
    """Pack the parts: ``box`` (lows, highs, sigmas); ``physical`` (the two slices, their
    weights and quantum, their layout) or None; ``terrain`` (values, dims, offset, layout,
    scale) for each of three grids or none. A layout is (lows, steps, last indices, last
    cells, strides in elements)."""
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
        f, i = FP_TERRAIN + 8 * g, IP_TERRAIN + 8 * g
        fp[f : f + 2], fp[f + 2 : f + 4], fp[f + 4 : f + 6], fp[f + 6] = lo, step, top, scale
        ip[i : i + 2], ip[i + 2], ip[i + 3 : i + 5] = dims, offset, cell
        ip[i + 5 : i + 7], ip[i + 7] = strides, start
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
def footprint_min(  # type: ignore[no-untyped-def]
    values, px, py, c, s, su, sv, x0, y0, res, col0, row0
):
    """Per pose, the least bilinear value of ``values`` over the footprint samples (su, sv)
    turned by (c, s) = (cos, sin) of its yaw and moved to (px, py); ``values`` is a window
    from column ``col0`` and row ``row0`` of a grid whose cell (0, 0) is centred on (x0, y0)."""
    n, m = len(px), len(su)
    out = np.empty(n)
    for k in range(n):
        best = np.inf
        for q in range(m):
            x = px[k] + c[k] * su[q] - s[k] * sv[q]
            y = py[k] + s[k] * su[q] + c[k] * sv[q]
            v = bilinear_one(values, (x - x0) / res - col0, (y - y0) / res - row0)
            best = min(best, v)
        out[k] = best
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
def _interp2(tv, fp, ip, g, xa, xb):  # type: ignore[no-untyped-def]
    """Terrain grid ``g`` at one point (its two coordinates; `Grid.__call__`)."""
    f, i = FP_TERRAIN + 8 * g, IP_TERRAIN + 8 * g
    ia, fa = _frac(xa, fp[f], fp[f + 2], fp[f + 4], ip[i + 3])
    ib, fb = _frac(xb, fp[f + 1], fp[f + 3], fp[f + 5], ip[i + 4])
    sa, sb = ip[i + 5], ip[i + 6]
    base = ip[i + 7] + ia * sa + ib * sb
    acc = (1.0 - fa) * (1.0 - fb) * tv[base]
    acc += fa * (1.0 - fb) * tv[base + sa]
    acc += (1.0 - fa) * fb * tv[base + sb]
    acc += fa * fb * tv[base + sa + sb]
    return acc * fp[f + 6]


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
        i = IP_TERRAIN + 8 * g
        v = min(v, _interp2(tv, fp, ip, g, x[k, ip[i]], x[k, ip[i + 1]]))
    return v


@_jit
def _value_above(p0, p1, tv, fp, ip, x, k, floor):  # type: ignore[no-untyped-def]
    """F at ``x[k]`` where it exceeds ``floor``; where it does not, some value <= floor (the
    parts are taken cheapest first and the rest skipped once their min is at the floor)."""
    v = _box_distance(fp, x, k)
    for g in range(ip[IP_N_T]):
        if v <= floor:
            return v
        i = IP_TERRAIN + 8 * g
        v = min(v, _interp2(tv, fp, ip, g, x[k, ip[i]], x[k, ip[i + 1]]))
    if ip[IP_HAS_P] and v > floor:
        v = min(v, _interp4(p0, p1, fp, ip, x, k))
    return v


@_jit
def set_value(p0, p1, tv, fp, ip, x):  # type: ignore[no-untyped-def]
    """F at points ``x`` (n, 4): `FeasibleActionSet.value`."""
    out = np.empty(len(x))
    for k in range(len(x)):
        out[k] = _value_one(p0, p1, tv, fp, ip, x, k)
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
def _lerp_tree(vals, fr, k, buf_a, buf_b):  # type: ignore[no-untyped-def]
    """Max over the box's corners and the value at its centre of the multilinear function
    with corner values ``vals`` (2^k, bit j: upper end of axis j) and per axis the box's
    fractions (low end, middle, high end) in ``fr`` (k, 3): axis by axis, as
    `grid.cell_box_max_and_centre` interpolates."""
    size = 1 << k
    for c in range(size):
        buf_a[c] = vals[c]
    groups = 1
    cur, nxt = buf_a, buf_b
    for j in range(k):
        half = size >> 1
        for g in range(groups):
            for qi in range(2):
                f = fr[j, 2 * qi]
                for c in range(half):
                    v0 = cur[g * size + 2 * c]
                    v1 = cur[g * size + 2 * c + 1]
                    nxt[(g * 2 + qi) * half + c] = v0 + f * (v1 - v0)
        groups *= 2
        size = half
        cur, nxt = nxt, cur
    best = -np.inf
    for g in range(groups):
        best = max(best, cur[g])
    # The centre: the middle fraction along every axis.
    size = 1 << k
    for c in range(size):
        buf_a[c] = vals[c]
    for j in range(k):
        half = size >> 1
        f = fr[j, 1]
        for c in range(half):
            v0 = buf_a[2 * c]
            v1 = buf_a[2 * c + 1]
            buf_a[c] = v0 + f * (v1 - v0)
        size = half
    return best, buf_a[0]


@_jit
def _cell_fractions(lo_ax, step, top_cell, a, b, fr, d_out):  # type: ignore[no-untyped-def]
    """Cell index of the box's middle along one axis and the box's fractions in it."""
    mid = 0.5 * (a + b)
    cell = int(_clip(np.floor((mid - lo_ax) / step), 0.0, float(top_cell)))
    origin = lo_ax + cell * step
    fr[d_out, 0] = (a - origin) / step
    fr[d_out, 1] = (mid - origin) / step
    fr[d_out, 2] = (b - origin) / step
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
    return _lerp_tree(vals, fr, 4, buf_a, buf_b)


@_jit
def box_bound(p0, p1, tv, fp, ip, lo, hi, tolerance):  # type: ignore[no-untyped-def]
    """`FeasibleActionSet.box_bound` for boxes (n, 4) each within one classifier cell:
    the upper bound of F over each box, F's parts' least value at its centre, and per box
    the axes worth splitting."""
    n = lo.shape[0]
    bound = np.empty(n)
    centre = np.empty(n)
    useful = np.zeros((n, 4), dtype=np.bool_)
    quarter = 0.25 * tolerance
    vals = np.empty(16)
    fr = np.empty((4, 3))
    buf_a = np.empty(32)
    buf_b = np.empty(32)
    mid = np.empty((1, 4))
    for r in range(n):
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
            i = IP_TERRAIN + 8 * g
            da, db = ip[i], ip[i + 1]
            if ip[i + 2] == 0:
                t_max, t_mid = _terrain_cell_bound(tv, fp, ip, g, lo, hi, r, fr, vals, buf_a, buf_b)
            else:
                t_max = _terrain_fine_bound(tv, fp, ip, g, lo, hi, r)
                t_mid = _interp2(tv, fp, ip, g, mid[0, da], mid[0, db])
            b = min(b, t_max)
            c = min(c, t_mid)
            if t_max - t_mid > quarter:
                useful[r, da] = True
                useful[r, db] = True
        bound[r] = b
        centre[r] = c
    return bound, centre, useful


@_jit
def _terrain_cell_bound(tv, fp, ip, g, lo, hi, r, fr, vals, buf_a, buf_b):  # type: ignore[no-untyped-def]
    """Max over box ``r`` (within one cell) of terrain grid ``g`` and its centre value."""
    f, i = FP_TERRAIN + 8 * g, IP_TERRAIN + 8 * g
    base = ip[i + 7]
    for e in range(2):
        d = ip[i + e]
        cell = _cell_fractions(fp[f + e], fp[f + 2 + e], ip[i + 3 + e], lo[r, d], hi[r, d], fr, e)
        base += cell * ip[i + 5 + e]
    sa, sb = ip[i + 5], ip[i + 6]
    sc = 1.0 * fp[f + 6]
    vals[0] = sc * tv[base]
    vals[1] = sc * tv[base + sa]
    vals[2] = sc * tv[base + sb]
    vals[3] = sc * tv[base + sa + sb]
    return _lerp_tree(vals, fr, 2, buf_a, buf_b)


@_jit
def _terrain_fine_bound(tv, fp, ip, g, lo, hi, r):  # type: ignore[no-untyped-def]
    """`Grid.max_over_boxes` of terrain grid ``g`` over box ``r`` (at most two of its cells
    along each axis): the interpolant at {low end, grid line inside, high end} per axis."""
    a0, m0, b0 = _with_line(fp, ip, g, 0, lo, hi, r)
    a1, m1, b1 = _with_line(fp, ip, g, 1, lo, hi, r)
    best = -np.inf
    for u in (a0, m0, b0):
        for v in (a1, m1, b1):
            best = max(best, _interp2(tv, fp, ip, g, u, v))
    return best


@_jit
def _with_line(fp, ip, g, e, lo, hi, r):  # type: ignore[no-untyped-def]
    """Along axis ``e`` of terrain grid ``g``: the box's low end, the grid line inside it
    (the low end when there is none) and its high end."""
    f, i = FP_TERRAIN + 8 * g, IP_TERRAIN + 8 * g
    d = ip[i + e]
    a, b = lo[r, d], hi[r, d]
    above = np.floor((a - fp[f + e]) / fp[f + 2 + e] + 1e-9) + 1.0
    line = fp[f + e] + above * fp[f + 2 + e]
    return a, (line if (line < b and line > a) else a), b


@_jit
def _lower_envelope(f, n, v, z, out):  # type: ignore[no-untyped-def]
    """1-D squared distance transform (Felzenszwalb and Huttenlocher): ``out[p]`` =
    min over q of (p - q)^2 + f[q], over the q where f is finite (inf where none is)."""
    k = -1
    for q in range(n):
        if f[q] == np.inf:
            continue
        fq = f[q] + q * q
        while k >= 0:
            r = v[k]
            s = (fq - (f[r] + r * r)) / (2.0 * (q - r))
            if s <= z[k]:
                k -= 1
            else:
                break
        k += 1
        v[k] = q
        z[k] = (
            -np.inf
            if k == 0
            else (fq - (f[v[k - 1]] + v[k - 1] * v[k - 1])) / (2.0 * (q - v[k - 1]))
        )
    if k < 0:
        for p in range(n):
            out[p] = np.inf
        return
    j = 0
    for p in range(n):
        while j < k and z[j + 1] < p:
            j += 1
        d = p - v[j]
        out[p] = d * d + f[v[j]]


@_jit
def squared_edt(feature):  # type: ignore[no-untyped-def]
    """Squared Euclidean distance (in cells) from every cell of a 2-D grid to the nearest
    ``feature`` cell (0 on them; inf everywhere when there is none): the exact transform
    (Meijster's two phases: the distance along each column by two scans, then the lower
    envelope of parabolas along each row), the same integers whose roots
    `scipy.ndimage.distance_transform_edt` returns."""
    ny, nx = feature.shape
    far = ny + nx + 1  # more than any distance along a column: no feature in it
    col = np.empty((ny, nx), dtype=np.intp)
    for j in range(nx):
        col[0, j] = 0 if feature[0, j] else far
    for i in range(1, ny):  # down the rows, then back up: row by row, cache-friendly
        for j in range(nx):
            col[i, j] = 0 if feature[i, j] else min(col[i - 1, j] + 1, far)
    for i in range(ny - 2, -1, -1):
        for j in range(nx):
            col[i, j] = min(col[i, j], col[i + 1, j] + 1)
    g = np.empty((ny, nx))
    f = np.empty(nx)
    out1 = np.empty(nx)
    v = np.empty(nx, dtype=np.intp)
    z = np.empty(nx + 1)
    for i in range(ny):
        for j in range(nx):
            c = col[i, j]
            f[j] = np.inf if c >= far else float(c * c)
        _lower_envelope(f, nx, v, z, out1)
        for j in range(nx):
            g[i, j] = out1[j]
    return g


@_jit
def clearance_values(allowed, res):  # type: ignore[no-untyped-def]
    """`terrain_set.ClearanceMap.from_mask`'s values where both kinds of cell occur: the
    distance (m) from each allowed cell to the nearest other, less half a cell, and minus
    that from each other cell to the nearest allowed one."""
    inside = squared_edt(~allowed)
    outside = squared_edt(allowed)
    ny, nx = allowed.shape
    out = np.empty((ny, nx))
    half = 0.5 * res
    for i in range(ny):
        for j in range(nx):
            if allowed[i, j]:
                out[i, j] = np.sqrt(inside[i, j]) * res - half
            else:
                out[i, j] = -(np.sqrt(outside[i, j]) * res - half)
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
    ps = pack_set(box, (cells, cells, (1.0, 0.0, 0.1), (*layout4, strides4)), [grid2] * 3)
    x = np.full((1, 4), 0.5)
    set_value(*ps, x)
    polish(*ps, x, np.zeros(1), np.zeros(4), np.ones(4), 0.5, np.eye(4))
    box_bound(*ps, x, x, 0.1)
    squared_edt(np.eye(3, dtype=np.bool_))
    clearance_values(np.eye(3, dtype=np.bool_), 0.02)
    v = np.zeros(1)
    footprint_min(np.zeros((2, 2)), v, v, v, v, v, v, 0.0, 0.0, 1.0, 0.0, 0.0)
