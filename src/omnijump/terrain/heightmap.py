"""Height maps: a regular grid of terrain heights (world z) over the plane.

Cell ``[i, j]`` (row i along y, column j along x) covers
``x in [origin_x + j r, origin_x + (j + 1) r)``, ``y in [origin_y + i r, origin_y + (i + 1) r)``
with ``r = resolution_m``: ``origin_m`` is the world (x, y) of the lower-left corner of cell
``[0, 0]``, so a map of a scene's bounds starts exactly at the bounds. Heights are world z.
"""

from __future__ import annotations

import math
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from omnijump.errors import InputFileError, InvalidInputError
from omnijump.files import atomic_write, check_output_path
from omnijump.geometry import FloatArray
from omnijump.terrain.npy_files import read_npy
from omnijump.terrain.scene_file import MAX_COORD_M, Bounds, Scene

DEFAULT_RESOLUTION_M = 0.02
MAX_CELLS = 25_000_000  # 100 m x 100 m at 2 cm: 200 MB of float64, the most we allocate
# Positions keep their precision: a map lies where scene coordinates may (MAX_COORD_M), with
# a margin for the cell a grid adds past its bounds; heights are bounded as scenes bound them
# (ground and box tops within a kilometre each).
MAX_MAP_M = MAX_COORD_M + 2.0
MAX_HEIGHT_M = 3 * MAX_COORD_M
_KEYS = ("heights_m", "resolution_m", "origin_m", "observed")

BoolArray = NDArray[np.bool_]


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


def check_resolution(resolution_m: float, field: str = "resolution_m") -> float:
    if (
        isinstance(resolution_m, bool)
        or not isinstance(resolution_m, int | float)
        or not math.isfinite(resolution_m)
        or not 0.001 <= resolution_m <= 1.0
    ):
        raise InvalidInputError(field, resolution_m, "a cell size between 0.001 and 1 m")
    return float(resolution_m)


def grid_shape(
    x_m: tuple[float, float], y_m: tuple[float, float], resolution_m: float
) -> tuple[int, int]:
    """(ny, nx) of a grid covering the rectangle; refuses grids too large to hold."""
    nx = max(2, math.ceil((x_m[1] - x_m[0]) / resolution_m - 1e-9))
    ny = max(2, math.ceil((y_m[1] - y_m[0]) / resolution_m - 1e-9))
    if nx * ny > MAX_CELLS:
        raise InvalidInputError(
            "resolution_m",
            resolution_m,
            f"a grid of at most {MAX_CELLS} cells (this area needs {nx} x {ny}; coarsen it)",
        )
    return ny, nx


@dataclass(frozen=True)
class HeightMap:
    """Terrain heights on a grid, with the cells that were observed (None: all of them)."""

    heights_m: FloatArray
    resolution_m: float
    origin_m: tuple[float, float]
    observed: BoolArray | None = None

    def __post_init__(self) -> None:
        h = np.asarray(self.heights_m)
        if h.ndim != 2 or min(h.shape) < 2 or not np.issubdtype(h.dtype, np.number):
            raise InvalidInputError("heights_m", h.shape, "a 2-D array of numbers, at least 2 x 2")
        if h.size > MAX_CELLS:
            raise InvalidInputError("heights_m", h.shape, f"at most {MAX_CELLS} cells")
        h = h.astype(float)
        if not np.all(np.isfinite(h)):
            raise InvalidInputError(
                "heights_m", int(np.count_nonzero(~np.isfinite(h))), "finite heights only"
            )
        object.__setattr__(self, "heights_m", _readonly(h))
        object.__setattr__(self, "resolution_m", check_resolution(self.resolution_m))
        if np.abs(h).max() > MAX_HEIGHT_M:
            raise InvalidInputError(
                "heights_m", float(np.abs(h).max()), f"heights within +-{MAX_HEIGHT_M:g} m"
            )
        origin = tuple(np.asarray(self.origin_m, dtype=float).ravel())
        if len(origin) != 2 or not all(math.isfinite(v) for v in origin):
            raise InvalidInputError("origin_m", self.origin_m, "two finite numbers (x, y)")
        object.__setattr__(self, "origin_m", (float(origin[0]), float(origin[1])))
        x0, x1, y0, y1 = self.extent_m
        if max(abs(x0), abs(x1), abs(y0), abs(y1)) > MAX_MAP_M:
            raise InvalidInputError(
                "origin_m",
                self.origin_m,
                f"a map within +-{MAX_MAP_M:g} m, as scene coordinates are (this one spans x "
                f"{x0:.6g}..{x1:.6g}, y {y0:.6g}..{y1:.6g})",
            )
        if self.observed is not None:
            obs = np.asarray(self.observed)
            if obs.shape != h.shape or obs.dtype != bool:
                raise InvalidInputError(
                    "observed", obs.shape, f"a boolean array of shape {h.shape}"
                )
            object.__setattr__(self, "observed", _readonly(obs))

    # ------------------------------------------------------------------ grid
    @property
    def shape(self) -> tuple[int, int]:
        ny, nx = self.heights_m.shape
        return int(ny), int(nx)

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the cells' outer edges (matplotlib's extent)."""
        ny, nx = self.shape
        x0, y0 = self.origin_m
        return (x0, x0 + nx * self.resolution_m, y0, y0 + ny * self.resolution_m)

    def cell_centers_x_m(self) -> FloatArray:
        return np.asarray(
            self.origin_m[0] + (np.arange(self.shape[1]) + 0.5) * self.resolution_m, dtype=float
        )

    def cell_centers_y_m(self) -> FloatArray:
        return np.asarray(
            self.origin_m[1] + (np.arange(self.shape[0]) + 0.5) * self.resolution_m, dtype=float
        )

    def cell_index(
        self, x_m: ArrayLike, y_m: ArrayLike
    ) -> tuple[NDArray[np.intp], NDArray[np.intp], BoolArray]:
        """Row, column of the cells holding (x, y), and whether each point is on the map."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        j = np.floor((x - self.origin_m[0]) / self.resolution_m)
        i = np.floor((y - self.origin_m[1]) / self.resolution_m)
        ny, nx = self.shape
        inside = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
        return (
            np.where(inside, i, 0).astype(np.intp),
            np.where(inside, j, 0).astype(np.intp),
            inside,
        )

    def heights_at_m(self, x_m: ArrayLike, y_m: ArrayLike) -> FloatArray:
        """Height of the cell under each point; NaN off the map."""
        i, j, inside = self.cell_index(x_m, y_m)
        return np.where(inside, self.heights_m[i, j], np.nan)

    @property
    def observed_fraction(self) -> float:
        return 1.0 if self.observed is None else float(self.observed.mean())

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write an ``.npz`` with ``heights_m``, ``resolution_m``, ``origin_m`` (+ ``observed``)."""
        p = Path(path)
        check_output_path(p, "height map file", suffixes=(".npz",))
        arrays: dict[str, np.ndarray] = {
            "heights_m": np.asarray(self.heights_m),
            "resolution_m": np.array(self.resolution_m),
            "origin_m": np.array(self.origin_m),
        }
        if self.observed is not None:
            arrays["observed"] = np.asarray(self.observed)

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as f:  # a file, not a name: numpy appends .npz to .NPZ
                np.savez_compressed(f, **arrays)  # type: ignore[arg-type]

        atomic_write(p, write)
        return p

    @classmethod
    def load(cls, path: str | Path) -> HeightMap:
        """Read an ``.npz`` height map (no pickles); any problem names the file and the key."""
        p = Path(path)
        src = str(p)
        if p.suffix.lower() != ".npz":
            raise InputFileError(src, "file name", p.name, "a height map ending in .npz")
        if not p.is_file():
            raise InputFileError(src, "file", src, "an existing height map file (not found)")
        arrays = _read_npz(src, p)
        for key in ("heights_m", "resolution_m", "origin_m"):
            if key not in arrays:
                raise InputFileError(src, key, None, f"an array named {key!r} in the archive")
        res = arrays["resolution_m"]
        if res.shape != () or not np.issubdtype(res.dtype, np.number):
            raise InputFileError(src, "resolution_m", res.shape, "one number (a 0-d array)")
        try:
            return cls(
                heights_m=arrays["heights_m"],
                resolution_m=float(res),
                origin_m=tuple(arrays["origin_m"].astype(float).ravel()),
                observed=arrays.get("observed"),
            )
        except (InvalidInputError, ValueError, TypeError) as exc:
            field = exc.field if isinstance(exc, InvalidInputError) else "arrays"
            expected = exc.expected if isinstance(exc, InvalidInputError) else "numeric arrays"
            value = exc.value if isinstance(exc, InvalidInputError) else str(exc)[:60]
            raise InputFileError(src, field, value, expected) from None


def _read_npz(src: str, p: Path) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` height map, each checked from its header before it is read
    (no pickles; no member may declare more cells than a map may hold)."""
    limits = {"heights_m": MAX_CELLS, "observed": MAX_CELLS, "resolution_m": 16, "origin_m": 16}
    arrays: dict[str, np.ndarray] = {}
    try:
        with zipfile.ZipFile(p) as z:
            for info in z.infolist():
                key = info.filename.removesuffix(".npy")
                if key not in _KEYS or key in arrays:
                    raise InputFileError(
                        src, info.filename[:80], "unknown key", ", ".join(_KEYS) + " (each once)"
                    )
                with z.open(info) as f:
                    kinds = "b" if key == "observed" else "fiu"
                    arrays[key] = read_npy(src, key, f, info.file_size, limits[key], kinds)
    except InputFileError:
        raise
    except (
        OSError, EOFError, ValueError, RuntimeError, NotImplementedError, zlib.error,
        zipfile.BadZipFile, zipfile.LargeZipFile,
    ) as exc:  # fmt: skip
        raise InputFileError(src, "file", str(exc)[:80], "an .npz archive of arrays") from None
    return arrays


def grid_for_bounds(
    bounds: Bounds, resolution_m: float
) -> tuple[tuple[float, float], tuple[int, int]]:
    """Origin and shape of the grid that covers ``bounds`` from its lower-left corner."""
    res = check_resolution(resolution_m)
    return (bounds.x_m[0], bounds.y_m[0]), grid_shape(bounds.x_m, bounds.y_m, res)


def rasterize_scene(scene: Scene, resolution_m: float = DEFAULT_RESOLUTION_M) -> HeightMap:
    """The scene's height map over its bounds: each cell takes the height at its centre."""
    res = check_resolution(resolution_m)
    origin, (ny, nx) = grid_for_bounds(scene.bounds, res)
    xc = origin[0] + (np.arange(nx) + 0.5) * res
    yc = origin[1] + (np.arange(ny) + 0.5) * res
    heights = scene.grid_heights_m(
        np.asarray(xc, dtype=np.float64), np.asarray(yc, dtype=np.float64)
    )
    return HeightMap(heights, res, origin)
