"""Point cloud files: .npy (N x 3), .ply (ASCII, binary little-endian), .pcd (ASCII, binary).

The viewpoint travels as PCD's ``VIEWPOINT`` or a PLY comment ``omnijump viewpoint_world_m X Y
Z``. Any problem with a file is an `InputFileError` naming the file and the part of it.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from omnijump.errors import InputFileError, InvalidInputError
from omnijump.files import atomic_write, check_output_path, suffix_text
from omnijump.terrain.pointcloud import MAX_POINTS, MIN_POINTS, PointCloud

CLOUD_SUFFIXES = (".npy", ".ply", ".pcd")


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
    p = check_output_path(path, "cloud file", suffixes=CLOUD_SUFFIXES)
    atomic_write(p, lambda tmp: _write_cloud(cloud, tmp, p.suffix.lower(), ascii))
    return p


def _write_cloud(cloud: PointCloud, p: Path, suffix: str, ascii: bool) -> None:
    pts = cloud.points_world_m
    vp = cloud.viewpoint_world_m
    if suffix == ".npy":
        with open(p, "wb") as f:  # a file, not a name: numpy appends .npy to a .NPY name
            np.save(f, pts)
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
        raise InvalidInputError("cloud file", str(p), suffix_text(CLOUD_SUFFIXES))
