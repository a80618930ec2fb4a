"""Point cloud files: .npy (N x 3), .ply (ASCII, binary little-endian), .pcd (ASCII, binary).

The viewpoint travels as PCD's ``VIEWPOINT`` or a PLY comment ``omnijump viewpoint_world_m X Y
Z``. Any problem with a file is an `InputFileError` naming the file and the part of it: every
header field is checked, the data must hold exactly what the header declares (no silent
truncation, no trailing data), and no declared size is allocated before the file is seen to
hold it.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from omnijump.errors import InputFileError, InvalidInputError
from omnijump.files import atomic_write, check_output_path, suffix_text
from omnijump.terrain.npy_files import read_npy
from omnijump.terrain.pointcloud import MAX_POINTS, MIN_POINTS, PointCloud
from omnijump.terrain.scene_file import MAX_COORD_M

CLOUD_SUFFIXES = (".npy", ".ply", ".pcd")
# Text is parsed into Python objects (about ten times its size in memory): ASCII clouds stay
# below 200 MB (some 7 million points); binary ones may hold MAX_POINTS points and extras.
MAX_ASCII_BYTES = 200_000_000
MAX_BINARY_BYTES = 4_000_000_000
MAX_COLUMNS = 1024  # numbers a point may carry (x, y, z, colour, normals, descriptors, ...)
_COUNT = re.compile(r"[0-9]{1,15}")


def _cloud(
    src: str, kind: str, points: np.ndarray, viewpoint: tuple[float, float, float] | None
) -> PointCloud:
    """The rows with finite x, y, z (depth sensors mark missing returns with NaN), checked."""
    points = np.asarray(points, dtype=float)
    finite = np.all(np.isfinite(points), axis=1)
    n_finite = int(np.count_nonzero(finite))
    if n_finite < MIN_POINTS:
        raise InputFileError(
            src,
            f"{kind} data",
            f"{n_finite} of {len(points)} points finite",
            f"at least {MIN_POINTS} points with finite x, y, z",
        )
    points = points[finite]
    far = np.flatnonzero(np.any(np.abs(points) > MAX_COORD_M, axis=1))
    if far.size:
        row = int(np.flatnonzero(finite)[far[0]])
        raise InputFileError(
            src,
            f"{kind} {'vertex' if kind == 'PLY' else 'point'} {row}",
            tuple(float(c) for c in points[far[0]]),
            f"coordinates within +-{MAX_COORD_M:g} m (as in scene files)",
        )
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
        size = p.stat().st_size
        if size > MAX_BINARY_BYTES:
            raise InputFileError(src, "file", f"{size} bytes", f"at most {MAX_BINARY_BYTES} bytes")
        if suffix == ".npy":
            with open(p, "rb") as f:
                return _load_npy(src, read_npy(src, "array", f, size, 3 * MAX_POINTS))
        raw = p.read_bytes()
    except OSError as exc:
        raise InputFileError(src, "file", exc.strerror, "a readable file") from None
    if suffix == ".ply":
        return _load_ply(src, raw)
    return _load_pcd(src, raw)


def _load_npy(src: str, a: np.ndarray) -> PointCloud:
    if a.ndim != 2 or a.shape[1] != 3:
        raise InputFileError(src, "array", a.shape, "an N x 3 array")
    if not MIN_POINTS <= a.shape[0] <= MAX_POINTS:
        raise InputFileError(src, "array", a.shape, f"{MIN_POINTS} to {MAX_POINTS} points")
    return _cloud(src, "npy", a, None)


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_PLY_FORMATS = ("ascii", "binary_little_endian")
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


def _parse_viewpoint(
    src: str, words: list[str], field: str, n: int = 3
) -> tuple[float, float, float]:
    try:
        v = tuple(float(w) for w in words)
    except ValueError:
        raise InputFileError(src, field, " ".join(words), f"{n} numbers") from None
    if len(v) != n or not all(math.isfinite(c) for c in v):
        raise InputFileError(src, field, " ".join(words), f"{n} finite numbers")
    if max(abs(c) for c in v[:3]) > MAX_COORD_M:
        raise InputFileError(
            src, field, " ".join(words), f"a position within +-{MAX_COORD_M:g} m (as in scenes)"
        )
    return (v[0], v[1], v[2])


def _count(src: str, field: str, word: str, low: int, high: int) -> int:
    if not _COUNT.fullmatch(word) or not low <= int(word) <= high:
        raise InputFileError(src, field, word, f"an integer from {low} to {high}")
    return int(word)


# One PLY element: its name, count and properties (name, numpy type; None for a list).
_Element = tuple[str, int, list[tuple[str, str | None]]]


def _ply_header(
    src: str, lines: list[str]
) -> tuple[str, list[_Element], tuple[float, float, float] | None]:
    if not lines or lines[0] != "ply":
        raise InputFileError(src, "PLY header", lines[0] if lines else "", "a first line 'ply'")
    fmt = None
    viewpoint = None
    elements: list[_Element] = []
    for ln in lines[1:]:
        words = ln.split()
        if words[0] == "format":
            if fmt is not None:
                raise InputFileError(src, "PLY format", ln, "one format line (given once)")
            if len(words) != 3 or words[1] not in _PLY_FORMATS or words[2] != "1.0":
                raise InputFileError(
                    src, "PLY format", " ".join(words[1:]), "ascii 1.0 or binary_little_endian 1.0"
                )
            fmt = words[1]
        elif words[0] == "comment" and ln.startswith("comment " + _VIEWPOINT_COMMENT):
            viewpoint = _parse_viewpoint(src, ln.split()[3:], "PLY viewpoint comment")
        elif words[0] in ("comment", "obj_info"):
            continue
        elif words[0] == "element" and len(words) == 3:
            if any(e[0] == words[1] for e in elements):
                raise InputFileError(src, "PLY element", words[1], "each element given once")
            elements.append((words[1], _count(src, "PLY element", words[2], 0, 10**12), []))
        elif words[0] == "property" and elements:
            _ply_property(src, ln, elements[-1][2])
        else:
            raise InputFileError(
                src, "PLY header", ln, "format, element, property or comment lines"
            )
    if fmt is None:
        raise InputFileError(src, "PLY format", None, "ascii 1.0 or binary_little_endian 1.0")
    return fmt, elements, viewpoint


def _ply_property(src: str, ln: str, props: list[tuple[str, str | None]]) -> None:
    words = ln.split()
    if len(words) == 3 and words[1] in _PLY_TYPES:
        name, kind = words[2], _PLY_TYPES[words[1]]
    elif len(words) == 5 and words[1] == "list" and {words[2], words[3]} <= set(_PLY_TYPES):
        name, kind = words[4], None  # a list: variable size
    else:
        raise InputFileError(
            src, "PLY property", ln, "'property TYPE NAME' or 'property list TYPE TYPE NAME'"
        )
    if any(pn == name for pn, _ in props):
        raise InputFileError(src, "PLY property", ln, "each property of an element given once")
    props.append((name, kind))


def _scalar_dtype(props: list[tuple[str, str | None]]) -> np.dtype | None:
    if any(t is None for _, t in props):
        return None
    return np.dtype([(pn, "<" + str(t)) for pn, t in props])


def _load_ply(src: str, raw: bytes) -> PointCloud:
    if not raw.startswith(b"ply"):
        raise InputFileError(src, "PLY header", raw[:10], "a file starting with 'ply'")
    m = re.search(rb"end_header\r?\n", raw)
    end = m.group(0) if m else b"end_header\n"
    lines, body = _split_header(src, raw, end, "PLY")
    fmt, elements, viewpoint = _ply_header(src, lines)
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
    if len(props) > MAX_COLUMNS:
        raise InputFileError(src, "PLY vertex properties", len(props), f"at most {MAX_COLUMNS}")
    cols = [pnames.index(c) for c in "xyz"]
    if fmt == "ascii":
        if len(raw) > MAX_ASCII_BYTES:
            raise InputFileError(src, "file", f"{len(raw)} bytes", "an ASCII cloud of 200 MB")
        rows = [r for r in body.split(b"\n") if r.strip()]
        lines_total = sum(e[1] for e in elements)  # one line per instance of every element
        if len(rows) != lines_total:
            raise InputFileError(
                src,
                "PLY data",
                f"{len(rows)} lines",
                f"{lines_total} lines, one per element instance ({n} vertices)",
            )
        skip = sum(e[1] for e in elements[:k])
        values = _ascii_rows(src, "PLY", rows[skip : skip + n], len(props), skip)
        return _cloud(src, "PLY", values[:, cols], viewpoint)
    offset = 0
    for name, count, eprops in elements[:k]:
        dt = _scalar_dtype(eprops)
        if dt is None:
            raise InputFileError(src, f"PLY element {name}", "list property", "vertex first")
        offset += count * dt.itemsize
    dtype = _scalar_dtype(props)
    assert dtype is not None
    need = offset + n * dtype.itemsize
    later = [_scalar_dtype(e[2]) for e in elements[k + 1 :]]
    if all(dt is not None for dt in later):  # else lists follow: their size is unknown here
        need += sum(
            e[1] * dt.itemsize for e, dt in zip(elements[k + 1 :], later, strict=True) if dt
        )
        if len(body) != need:
            raise InputFileError(src, "PLY data", f"{len(body)} bytes", f"{need} bytes")
    elif len(body) < need:
        raise InputFileError(src, "PLY data", f"{len(body)} bytes", f"at least {need} bytes")
    v = np.frombuffer(body, dtype=dtype, count=n, offset=offset)
    return _cloud(src, "PLY", np.stack([v[c].astype(float) for c in "xyz"], axis=1), viewpoint)


def _ascii_rows(src: str, kind: str, rows: list[bytes], ncols: int, first: int) -> np.ndarray:
    """``rows`` of ``ncols`` numbers each as an array; a bad line is named (1-based, counted
    from the first line of data, ``first`` lines before ``rows``)."""
    try:
        values = np.array(b" ".join(rows).split(), dtype=float)
    except ValueError:
        word = b"?"
        for w in b" ".join(rows).split():
            try:
                float(w)
            except ValueError:
                word = w
                break
        raise InputFileError(
            src, f"{kind} data", word.decode("ascii", "replace"), "numbers"
        ) from None
    if values.size != len(rows) * ncols:
        bad = next(i for i, r in enumerate(rows) if len(r.split()) != ncols)
        raise InputFileError(
            src,
            f"{kind} data",
            f"line {first + bad + 1} of the data: {len(rows[bad].split())} numbers",
            f"{ncols} numbers on every line",
        )
    return values.reshape(len(rows), ncols)


_PCD_TYPES = {(t, s): f"{t.lower()}{s}" for t in "IU" for s in (1, 2, 4, 8)} | {
    ("F", 4): "f4",
    ("F", 8): "f8",
}
_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS")
_PCD_VERSIONS = ("0.7", ".7", "0.6", ".6", "0.5", ".5")


def _pcd_head(src: str, lines: list[str]) -> dict[str, list[str]]:
    head: dict[str, list[str]] = {}
    for ln in lines:
        if ln.startswith("#"):
            continue
        key, *words = ln.split()
        if key.upper() not in _PCD_KEYS or not words:
            raise InputFileError(
                src, "PCD header", ln, f"lines 'KEY values' with KEY one of {', '.join(_PCD_KEYS)}"
            )
        if key.upper() in head:
            raise InputFileError(src, f"PCD {key.upper()}", ln, "each header line given once")
        head[key.upper()] = words
    return head


def _pcd_ints(src: str, head: dict[str, list[str]], key: str, default: list[str]) -> list[int]:
    words = head.get(key, default)
    if not all(_COUNT.fullmatch(w) for w in words):
        raise InputFileError(src, f"PCD {key}", " ".join(words), "non-negative integers")
    return [int(w) for w in words]


def _pcd_layout(src: str, head: dict[str, list[str]]) -> tuple[int, list[str], np.dtype]:
    """Points declared, fields, and the record dtype of one point (checked for ASCII too)."""
    version = head.get("VERSION", ["0.7"])
    if len(version) != 1 or version[0] not in _PCD_VERSIONS:
        raise InputFileError(src, "PCD VERSION", " ".join(version), "0.7 (or 0.6, 0.5)")
    fields = head.get("FIELDS", [])
    if len(set(fields)) != len(fields):
        raise InputFileError(src, "PCD FIELDS", fields, "each field named once")
    if not {"x", "y", "z"} <= set(fields):
        raise InputFileError(src, "PCD FIELDS", fields, "fields x, y and z")
    sizes = _pcd_ints(src, head, "SIZE", [])
    counts = _pcd_ints(src, head, "COUNT", ["1"] * len(fields))
    types = head.get("TYPE", [])
    for key, got in (("SIZE", sizes), ("TYPE", types), ("COUNT", counts)):
        if len(got) != len(fields):
            raise InputFileError(
                src, f"PCD {key}", head.get(key), f"{len(fields)} entries, one per field"
            )
    for f, t, s, c in zip(fields, types, sizes, counts, strict=True):
        if (t, s) not in _PCD_TYPES:
            what = "TYPE" if t not in "FIU" or len(t) != 1 else "SIZE"
            raise InputFileError(src, f"PCD {what}", f"{t}{s} for {f}", "F4, F8, I1..I8 or U1..U8")
        if not 1 <= c <= (1 if f in "xyz" else MAX_COLUMNS):
            raise InputFileError(
                src, "PCD COUNT", f"{c} for {f}", f"1 to {MAX_COLUMNS} (1 for x, y and z)"
            )
    if sum(counts) > MAX_COLUMNS:
        raise InputFileError(src, "PCD COUNT", sum(counts), f"at most {MAX_COLUMNS} numbers")
    width = _pcd_ints(src, head, "WIDTH", ["0"])
    height = _pcd_ints(src, head, "HEIGHT", ["1"])
    points = _pcd_ints(src, head, "POINTS", [str(width[0] * height[0])])
    if not len(width) == len(height) == len(points) == 1:
        raise InputFileError(src, "PCD header", "WIDTH/HEIGHT/POINTS", "one integer each")
    n = points[0]
    if "WIDTH" in head and width[0] * height[0] != n:
        raise InputFileError(
            src,
            "PCD WIDTH",
            f"WIDTH {width[0]} x HEIGHT {height[0]}",
            f"WIDTH x HEIGHT = POINTS ({n})",
        )
    if not MIN_POINTS <= n <= MAX_POINTS:
        raise InputFileError(src, "PCD POINTS", n, f"{MIN_POINTS} to {MAX_POINTS} points")
    dtype = np.dtype(
        [
            (f"f{i}", "<" + _PCD_TYPES[(t, s)], (c,))
            for i, (t, s, c) in enumerate(zip(types, sizes, counts, strict=True))
        ]
    )
    return n, fields, dtype


def _load_pcd(src: str, raw: bytes) -> PointCloud:
    m = re.search(rb"DATA [a-z_]+\r?\n", raw)
    if m is None:
        raise InputFileError(src, "PCD header", None, "a header with a DATA line")
    lines, body = _split_header(src, raw, m.group(0), "PCD")
    head = _pcd_head(src, lines)
    data_kind = m.group(0).decode().split()[1]
    n, fields, dtype = _pcd_layout(src, head)
    viewpoint = (
        _parse_viewpoint(src, head["VIEWPOINT"], "PCD VIEWPOINT", 7)
        if "VIEWPOINT" in head
        else None
    )
    if data_kind == "ascii":
        if len(raw) > MAX_ASCII_BYTES:
            raise InputFileError(src, "file", f"{len(raw)} bytes", "an ASCII cloud of 200 MB")
        rows = [r for r in body.split(b"\n") if r.strip()]
        if len(rows) != n:
            raise InputFileError(
                src, "PCD data", f"{len(rows)} lines", f"{n} lines, one per point (POINTS {n})"
            )
        ncols = sum(dtype[name].shape[0] for name in dtype.names or ())
        values = _ascii_rows(src, "PCD", rows, ncols, 0)
        starts = np.cumsum([0] + [dtype[name].shape[0] for name in dtype.names or ()])
        return _cloud(src, "PCD", values[:, [starts[fields.index(c)] for c in "xyz"]], viewpoint)
    if data_kind != "binary":
        raise InputFileError(src, "PCD DATA", data_kind, "ascii or binary (not binary_compressed)")
    if len(body) != n * dtype.itemsize:
        raise InputFileError(
            src, "PCD data", f"{len(body)} bytes", f"{n * dtype.itemsize} bytes (POINTS {n})"
        )
    rec = np.frombuffer(body, dtype=dtype, count=n)
    pts = np.stack([rec[f"f{fields.index(c)}"][:, 0].astype(float) for c in "xyz"], axis=1)
    return _cloud(src, "PCD", pts, viewpoint)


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
