"""Point clouds: files (.npy, .ply, .pcd), outlier removal, and height maps built from them.

A cloud is N x 3 points in the world frame (m), with the sensor's viewpoint when known
(PCD's ``VIEWPOINT``, or a PLY comment ``omnijump viewpoint_world_m X Y Z``). From a cloud to
a height map (`heightmap_from_cloud`):

1. Statistical outlier removal: a point whose mean distance to its ``k`` nearest neighbours
   exceeds the cloud's mean by ``std_ratio`` standard deviations is dropped (flying pixels).
   Judged on one point per 1 cm voxel, which its voxel-mates follow (for speed).
2. Each cell takes the **median** height of its points (robust to the noise left over).
3. Unobserved cells are filled. With a viewpoint, along the line of sight: a cell between
   two observed cells on that line takes the lower of the two. A sampling gap lies between
   cells of one surface (both equal); a shadow is cast by something taller onto something
   lower behind it, so the lower side is the right one. Cells with nothing observed beyond
   them take the floor (the 2nd percentile of observed heights); cells with nothing
   observed before them (the blind zone at the sensor) take the first observed cell
   beyond. Without a viewpoint: the nearest observed cell within ``fill_radius_m``, the
   floor beyond (shadows then leak by up to that radius).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from omnijump.errors import InputFileError, InvalidInputError
from omnijump.terrain.heightmap import (
    DEFAULT_RESOLUTION_M,
    HeightMap,
    check_resolution,
    grid_shape,
)

CLOUD_SUFFIXES = (".npy", ".ply", ".pcd")
MIN_POINTS = 10
MAX_POINTS = 50_000_000

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PointCloud:
    """Points (N, 3) in the world frame, finite; the sensor's position if known."""

    points_world_m: FloatArray
    viewpoint_world_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.points_world_m)
        if p.ndim != 2 or p.shape[1] != 3 or not np.issubdtype(p.dtype, np.number):
            raise InvalidInputError("points_world_m", p.shape, "an N x 3 array of numbers")
        if not MIN_POINTS <= len(p) <= MAX_POINTS:
            raise InvalidInputError(
                "points_world_m", len(p), f"{MIN_POINTS} to {MAX_POINTS} points"
            )
        p = np.array(p, dtype=float)
        if not np.all(np.isfinite(p)):
            raise InvalidInputError("points_world_m", "non-finite values", "finite points only")
        p.setflags(write=False)
        object.__setattr__(self, "points_world_m", p)
        if self.viewpoint_world_m is not None:
            v = tuple(float(c) for c in self.viewpoint_world_m)
            if len(v) != 3 or not all(math.isfinite(c) for c in v):
                raise InvalidInputError(
                    "viewpoint_world_m", self.viewpoint_world_m, "3 finite numbers"
                )
            object.__setattr__(self, "viewpoint_world_m", v)

    def __len__(self) -> int:
        return len(self.points_world_m)


# ---------------------------------------------------------------------- files
def _finite_rows(points: np.ndarray) -> np.ndarray:
    """Depth sensors mark missing returns with NaN: such rows are no measurement."""
    return points[np.all(np.isfinite(points), axis=1)]


def _cloud(
    src: str, points: np.ndarray, viewpoint: tuple[float, float, float] | None
) -> PointCloud:
    points = _finite_rows(np.asarray(points, dtype=float))
    try:
        return PointCloud(points, viewpoint)
    except InvalidInputError as exc:
        raise InputFileError(src, exc.field, exc.value, exc.expected) from None


def load_cloud(path: str | Path) -> PointCloud:
    """Read ``.npy`` (N x 3), ``.ply`` (ASCII, binary little-endian), ``.pcd`` (ASCII, binary)."""
    p = Path(path)
    src = str(p)
    suffix = p.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        raise InputFileError(src, "file name", p.name, "a point cloud ending in .npy, .ply or .pcd")
    if not p.is_file():
        raise InputFileError(src, "file", src, "an existing point cloud file (not found)")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise InputFileError(src, "file", exc.strerror, "a readable file") from None
    if suffix == ".npy":
        return _load_npy(src, p)
    if suffix == ".ply":
        return _load_ply(src, raw)
    return _load_pcd(src, raw)


def _load_npy(src: str, p: Path) -> PointCloud:
    try:
        a = np.load(p, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InputFileError(src, "file", str(exc)[:80], "a .npy array (no pickles)") from None
    if not isinstance(a, np.ndarray) or a.ndim != 2 or a.shape[1] != 3:
        raise InputFileError(src, "array", getattr(a, "shape", None), "an N x 3 array")
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise InputFileError(src, "array", str(a.dtype), "numbers (float or integer)")
    return _cloud(src, a, None)


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_VIEWPOINT_COMMENT = "omnijump viewpoint_world_m"


def _split_header(src: str, raw: bytes, end: bytes, kind: str) -> tuple[list[str], bytes]:
    idx = raw.find(end)
    if idx < 0:
        raise InputFileError(
            src, f"{kind} header", None, f"a header ending in {end.decode().strip()!r}"
        )
    try:
        header = raw[:idx].decode("ascii")
    except UnicodeDecodeError:
        raise InputFileError(src, f"{kind} header", "non-ASCII bytes", "an ASCII header") from None
    return [ln.strip() for ln in header.splitlines() if ln.strip()], raw[idx + len(end) :]


def _parse_viewpoint(src: str, words: list[str], field: str) -> tuple[float, float, float]:
    try:
        v = tuple(float(w) for w in words[:3])
    except ValueError:
        raise InputFileError(src, field, " ".join(words), "three numbers") from None
    if len(v) != 3 or not all(math.isfinite(c) for c in v):
        raise InputFileError(src, field, " ".join(words), "three finite numbers")
    return (v[0], v[1], v[2])


def _load_ply(src: str, raw: bytes) -> PointCloud:
    if not raw.startswith(b"ply"):
        raise InputFileError(src, "PLY header", raw[:10], "a file starting with 'ply'")
    m = re.search(rb"end_header\r?\n", raw)
    end = m.group(0) if m else b"end_header\n"
    lines, body = _split_header(src, raw, end, "PLY")
    fmt = None
    viewpoint = None
    elements: list[tuple[str, int, list[tuple[str, str | None]]]] = []
    for ln in lines[1:]:
        words = ln.split()
        if words[0] == "format":
            fmt = words[1] if len(words) > 1 else None
        elif words[0] == "comment" and ln.startswith("comment " + _VIEWPOINT_COMMENT):
            viewpoint = _parse_viewpoint(src, ln.split()[3:], "PLY viewpoint comment")
        elif words[0] in ("comment", "obj_info"):
            continue
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and elements:
            if len(words) == 3 and words[1] in _PLY_TYPES:
                elements[-1][2].append((words[2], _PLY_TYPES[words[1]]))
            elif len(words) == 5 and words[1] == "list":
                elements[-1][2].append((words[4], None))  # a list: variable size
            else:
                raise InputFileError(
                    src, "PLY property", ln, "'property TYPE NAME' of a known type"
                )
        else:
            raise InputFileError(
                src, "PLY header", ln, "format, element, property or comment lines"
            )
    if fmt not in ("ascii", "binary_little_endian"):
        raise InputFileError(src, "PLY format", fmt, "ascii or binary_little_endian")
    names = [e[0] for e in elements]
    if "vertex" not in names:
        raise InputFileError(src, "PLY element", names, "a 'vertex' element")
    k = names.index("vertex")
    _, n, props = elements[k]
    pnames = [pn for pn, _ in props]
    if not {"x", "y", "z"} <= set(pnames) or any(t is None for _, t in props):
        raise InputFileError(src, "PLY vertex properties", pnames, "scalar properties x, y, z")
    if not MIN_POINTS <= n <= MAX_POINTS:
        raise InputFileError(src, "PLY vertex count", n, f"{MIN_POINTS} to {MAX_POINTS} points")
    cols = [pnames.index(c) for c in "xyz"]
    if fmt == "ascii":
        rows = [r for r in body.split(b"\n") if r.strip()]
        skip = sum(e[1] for e in elements[:k])  # one line per instance of earlier elements
        data = rows[skip : skip + n]
        try:
            values = np.array(b" ".join(data).split(), dtype=float)
        except ValueError:
            raise InputFileError(src, "PLY vertex data", "a non-number", "numbers") from None
        if len(data) != n or values.size != n * len(props):
            raise InputFileError(
                src, "PLY vertex data", len(data), f"{n} lines of {len(props)} numbers"
            )
        return _cloud(src, values.reshape(n, len(props))[:, cols], viewpoint)
    offset = 0
    for name, count, eprops in elements[:k]:
        if any(t is None for _, t in eprops):
            raise InputFileError(src, f"PLY element {name}", "list property", "vertex first")
        offset += count * int(np.dtype([(pn, "<" + str(t)) for pn, t in eprops]).itemsize)
    dtype = np.dtype([(pn, "<" + str(t)) for pn, t in props])
    if len(body) < offset + n * dtype.itemsize:
        raise InputFileError(src, "PLY vertex data", len(body), f"{n * dtype.itemsize} bytes")
    v = np.frombuffer(body, dtype=dtype, count=n, offset=offset)
    return _cloud(src, np.stack([v[c].astype(float) for c in "xyz"], axis=1), viewpoint)


_PCD_TYPES = {(t, s): f"{t.lower()}{s}" for t in "IU" for s in (1, 2, 4, 8)} | {
    ("F", 4): "f4",
    ("F", 8): "f8",
}


def _load_pcd(src: str, raw: bytes) -> PointCloud:
    m = re.search(rb"DATA [a-z_]+\r?\n", raw)
    if m is None:
        raise InputFileError(src, "PCD header", None, "a header with a DATA line")
    lines, body = _split_header(src, raw, m.group(0), "PCD")
    head: dict[str, list[str]] = {}
    for ln in lines:
        if ln.startswith("#"):
            continue
        words = ln.split()
        head[words[0].upper()] = words[1:]
    data_kind = m.group(0).decode().split()[1]
    fields = head.get("FIELDS", [])
    if not {"x", "y", "z"} <= set(fields):
        raise InputFileError(src, "PCD FIELDS", fields, "fields x, y and z")
    try:
        sizes = [int(s) for s in head.get("SIZE", [])]
        counts = [int(c) for c in head.get("COUNT", ["1"] * len(fields))]
        n = int(head.get("POINTS", head.get("WIDTH", ["-1"]))[0])
    except (ValueError, IndexError):
        raise InputFileError(src, "PCD header", "SIZE/COUNT/POINTS", "integers") from None
    types = head.get("TYPE", [])
    if not (len(sizes) == len(types) == len(counts) == len(fields)):
        raise InputFileError(src, "PCD header", "FIELDS/SIZE/TYPE/COUNT", "one entry per field")
    if not MIN_POINTS <= n <= MAX_POINTS:
        raise InputFileError(src, "PCD POINTS", n, f"{MIN_POINTS} to {MAX_POINTS} points")
    viewpoint = (
        _parse_viewpoint(src, head["VIEWPOINT"], "PCD VIEWPOINT") if "VIEWPOINT" in head else None
    )
    cols = []
    col = 0
    for _f, c in zip(fields, counts, strict=True):
        cols.append(col)
        col += c
    xyz = [cols[fields.index(c)] for c in "xyz"]
    if data_kind == "ascii":
        rows = [r for r in body.split(b"\n") if r.strip()][:n]
        try:
            values = np.array(b" ".join(rows).split(), dtype=float)
        except ValueError:
            raise InputFileError(src, "PCD data", "a non-number", "numbers") from None
        if len(rows) != n or values.size != n * col:
            raise InputFileError(src, "PCD data", len(rows), f"{n} lines of {col} numbers")
        return _cloud(src, values.reshape(n, col)[:, xyz], viewpoint)
    if data_kind != "binary":
        raise InputFileError(src, "PCD DATA", data_kind, "ascii or binary (not binary_compressed)")
    try:
        dtype = np.dtype(
            [
                (f"f{i}", "<" + _PCD_TYPES[(t, s)], (c,))
                for i, (t, s, c) in enumerate(zip(types, sizes, counts, strict=True))
            ]
        )
    except KeyError:
        raise InputFileError(
            src, "PCD TYPE/SIZE", list(zip(types, sizes, strict=True)), "F4, F8, I1..I8, U1..U8"
        ) from None
    if len(body) < n * dtype.itemsize:
        raise InputFileError(src, "PCD data", len(body), f"{n * dtype.itemsize} bytes")
    rec = np.frombuffer(body, dtype=dtype, count=n)
    pts = np.stack([rec[f"f{fields.index(c)}"][:, 0].astype(float) for c in "xyz"], axis=1)
    return _cloud(src, pts, viewpoint)


def save_cloud(cloud: PointCloud, path: str | Path, ascii: bool = False) -> Path:
    """Write a cloud: ``.npy`` (float64), ``.ply`` (binary little-endian float32, or ASCII),
    ``.pcd`` (ASCII). PLY and PCD keep the viewpoint."""
    p = Path(path)
    suffix = p.suffix.lower()
    pts = cloud.points_world_m
    vp = cloud.viewpoint_world_m
    if suffix == ".npy":
        np.save(p, pts)
    elif suffix == ".ply":
        head = ["ply", f"format {'ascii' if ascii else 'binary_little_endian'} 1.0"]
        if vp is not None:
            head.append(f"comment {_VIEWPOINT_COMMENT} {vp[0]!r} {vp[1]!r} {vp[2]!r}")
        head += [f"element vertex {len(pts)}", "property float x", "property float y",
                 "property float z", "end_header"]  # fmt: skip
        with open(p, "wb") as f:
            f.write(("\n".join(head) + "\n").encode("ascii"))
            if ascii:
                np.savetxt(f, pts, fmt="%.6f")
            else:
                f.write(pts.astype("<f4").tobytes())
    elif suffix == ".pcd":
        v = vp if vp is not None else (0.0, 0.0, 0.0)
        head = [
            "# .PCD v0.7 - Point Cloud Data file format",
            "VERSION 0.7",
            "FIELDS x y z",
            "SIZE 4 4 4",
            "TYPE F F F",
            "COUNT 1 1 1",
            f"WIDTH {len(pts)}",
            "HEIGHT 1",
            f"VIEWPOINT {v[0]!r} {v[1]!r} {v[2]!r} 1 0 0 0",
            f"POINTS {len(pts)}",
            "DATA ascii",
        ]
        with open(p, "wb") as f:
            f.write(("\n".join(head) + "\n").encode("ascii"))
            np.savetxt(f, pts, fmt="%.6f")
    else:
        raise InvalidInputError("cloud file", str(p), "a file name ending in .npy, .ply or .pcd")
    return p


# ---------------------------------------------------------------------- filtering
def remove_outliers(
    points: FloatArray, k: int = 8, std_ratio: float = 2.5, voxel_m: float = 0.01
) -> NDArray[np.bool_]:
    """Mask of the points kept by statistical outlier removal (see the module docstring)."""
    if k < 1 or not math.isfinite(std_ratio) or std_ratio <= 0:
        raise InvalidInputError("outlier filter", (k, std_ratio), "k >= 1 and a positive std_ratio")
    if len(points) <= k:
        return np.ones(len(points), dtype=bool)
    # Near the sensor a cell holds thousands of points: judge one representative per
    # voxel (voxel_m, first point) and let its voxel-mates share the verdict. This keeps the
    # k-d tree to the number of occupied voxels, not of points (10x fewer in a scan here).
    v = np.floor((points - points.min(axis=0)) / voxel_m).astype(np.int64)
    if v.max() >= 1 << 21:  # 21 bits a coordinate: one int64 key, a 1-D sort
        raise InvalidInputError("cloud", "extent", f"at most {(1 << 21) * voxel_m:.0f} m across")
    keys = (v[:, 0] << 42) | (v[:, 1] << 21) | v[:, 2]
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    reps = points[first]
    if len(reps) <= k:
        return np.ones(len(points), dtype=bool)
    dist, _ = cKDTree(reps).query(reps, k=k + 1, workers=-1)
    mean_d = dist[:, 1:].mean(axis=1)  # column 0 is the point itself
    keep_rep = mean_d <= mean_d.mean() + std_ratio * mean_d.std()
    return np.asarray(keep_rep[inverse.ravel()])


@dataclass(frozen=True)
class CloudGridding:
    """A height map built from a cloud, with what happened to the points on the way."""

    heightmap: HeightMap
    points_in: int
    points_outliers: int
    points_outside: int
    cells_observed: int
    fill_method: str  # "line_of_sight" or "nearest"
    floor_height_m: float


def heightmap_from_cloud(
    cloud: PointCloud,
    resolution_m: float = DEFAULT_RESOLUTION_M,
    bounds_m: tuple[tuple[float, float], tuple[float, float]] | None = None,
    outlier_k: int = 8,
    outlier_std_ratio: float = 2.5,
    fill_radius_m: float = 0.10,
) -> CloudGridding:
    """Filter, grid (median per cell) and fill a cloud into a height map (module docstring)."""
    res = check_resolution(resolution_m)
    pts = cloud.points_world_m
    keep = (
        remove_outliers(pts, outlier_k, outlier_std_ratio)
        if outlier_k > 0
        else np.ones(len(pts), bool)
    )
    kept = pts[keep]
    if bounds_m is None:
        lo = np.floor(kept[:, :2].min(axis=0) / res) * res
        hi = kept[:, :2].max(axis=0) + 1e-9
        bx, by = (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))
    else:
        bx, by = bounds_m
        if not (bx[0] < bx[1] and by[0] < by[1]):
            raise InvalidInputError("bounds_m", bounds_m, "x and y intervals with low < high")
    ny, nx = grid_shape(bx, by, res)
    origin = (bx[0], by[0])
    j = np.floor((kept[:, 0] - origin[0]) / res).astype(np.int64)
    i = np.floor((kept[:, 1] - origin[1]) / res).astype(np.int64)
    inside = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
    flat = (i * nx + j)[inside]
    z = kept[inside, 2]
    if len(z) < MIN_POINTS:
        raise InvalidInputError("cloud", len(z), f"at least {MIN_POINTS} points inside the map")
    order = np.lexsort((z, flat))
    fs, zs = flat[order], z[order]
    starts = np.flatnonzero(np.r_[True, fs[1:] != fs[:-1]])
    counts = np.diff(np.r_[starts, len(fs)])
    medians = 0.5 * (zs[starts + (counts - 1) // 2] + zs[starts + counts // 2])
    cells = np.full(ny * nx, np.nan)
    cells[fs[starts]] = medians
    heights = cells.reshape(ny, nx)
    observed = np.isfinite(heights)
    floor_m = float(np.percentile(heights[observed], 2))
    if cloud.viewpoint_world_m is not None:
        filled = _fill_line_of_sight(
            heights, observed, res, origin, cloud.viewpoint_world_m, floor_m
        )
        method = "line_of_sight"
    else:
        filled = _fill_nearest(heights, observed, res, fill_radius_m, floor_m)
        method = "nearest"
    return CloudGridding(
        heightmap=HeightMap(filled, res, origin, observed),
        points_in=len(pts),
        points_outliers=int(np.count_nonzero(~keep)),
        points_outside=int(np.count_nonzero(~inside)),
        cells_observed=int(np.count_nonzero(observed)),
        fill_method=method,
        floor_height_m=floor_m,
    )


def _fill_nearest(
    heights: FloatArray, observed: NDArray[np.bool_], res: float, radius_m: float, floor_m: float
) -> FloatArray:
    dist, (ii, jj) = ndimage.distance_transform_edt(~observed, return_indices=True)
    filled = heights[ii, jj]
    filled[dist * res > radius_m] = floor_m
    return np.asarray(filled)


def _march(
    observed: NDArray[np.bool_],
    heights: FloatArray,
    start_ij: tuple[NDArray[np.float64], NDArray[np.float64]],
    dir_ij: tuple[NDArray[np.float64], NDArray[np.float64]],
    limit_steps: NDArray[np.float64],
    step: float,
) -> FloatArray:
    """Height of the first observed cell along each ray (in cell units); NaN if none."""
    ny, nx = observed.shape
    out = np.full(len(start_ij[0]), np.nan)
    active = np.arange(len(out))
    k = 1
    while active.size:
        t = k * step
        fi = start_ij[0][active] + dir_ij[0][active] * t
        fj = start_ij[1][active] + dir_ij[1][active] * t
        i = np.floor(fi).astype(np.int64)
        j = np.floor(fj).astype(np.int64)
        on = (i >= 0) & (i < ny) & (j >= 0) & (j < nx) & (t <= limit_steps[active])
        hit = np.zeros(active.size, dtype=bool)
        hit[on] = observed[i[on], j[on]]
        out[active[hit]] = heights[i[hit], j[hit]]
        active = active[on & ~hit]
        k += 1
    return out


def _fill_line_of_sight(
    heights: FloatArray,
    observed: NDArray[np.bool_],
    res: float,
    origin: tuple[float, float],
    viewpoint: tuple[float, float, float],
    floor_m: float,
) -> FloatArray:
    filled = heights.copy()
    ui, uj = np.nonzero(~observed)
    if ui.size == 0:
        return filled
    # Work in cell units: centre of cell (i, j) is (i + 0.5, j + 0.5).
    ci, cj = ui.astype(float) + 0.5, uj.astype(float) + 0.5
    vi = (viewpoint[1] - origin[1]) / res
    vj = (viewpoint[0] - origin[0]) / res
    dist = np.asarray(np.hypot(ci - vi, cj - vj), dtype=float)
    safe = np.where(dist > 1e-9, dist, 1.0)
    di = np.asarray(np.where(dist > 1e-9, (ci - vi) / safe, 1.0), dtype=float)
    dj = np.asarray(np.where(dist > 1e-9, (cj - vj) / safe, 0.0), dtype=float)
    step = 0.7  # cell units: short enough to visit every cell the line crosses diagonally
    unlimited = np.full(ui.size, np.inf)
    near = _march(observed, heights, (ci, cj), (-di, -dj), dist, step)
    far = _march(observed, heights, (ci, cj), (di, dj), unlimited, step)
    value = np.where(np.isnan(near), far, np.fmin(near, far))
    value = np.where(np.isnan(far), floor_m, value)
    filled[ui, uj] = value
    return filled
