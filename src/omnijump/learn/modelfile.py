"""Learned-model files: numpy arrays plus JSON metadata in one ``.npz``, never a pickle.

A model file holds named float/int arrays and one ``metadata_json`` string array. It is read
with ``numpy.load(allow_pickle=False)``, so opening a file from elsewhere cannot run code.
The metadata names the robot the model was learned for (the SHA-256 of its MJCF): a model
trained on one robot says nothing about another, and loading refuses the mismatch.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from omnijump.errors import ModelFileError, short_repr
from omnijump.files import NpzError, atomic_write, read_npz
from omnijump.geometry import FloatArray
from omnijump.robot.model import mjcf_sha256

META_KEY = "metadata_json"


@dataclass(frozen=True)
class ModelFile:
    """The arrays and metadata of one model file."""

    arrays: dict[str, np.ndarray]
    metadata: dict[str, Any]
    source: str

    def array(
        self, name: str, ndim: int | None = None, shape: tuple[int | None, ...] | None = None
    ) -> FloatArray:
        """Float array ``name``, finite, of ``ndim`` dimensions or of ``shape`` (None: any
        length on that axis), or a `ModelFileError` naming the file and the array."""
        if name not in self.arrays:
            raise ModelFileError(f"{self.source}: missing array {name!r}")
        value = self.arrays[name]
        if value.dtype.kind != "f":
            raise ModelFileError(
                f"{self.source}: array {name!r} holds {value.dtype.str}, expected floats"
            )
        if ndim is not None and value.ndim != ndim:
            raise ModelFileError(
                f"{self.source}: array {name!r} has {value.ndim} dimensions, expected {ndim}"
            )
        if shape is not None and (
            value.ndim != len(shape)
            or any(
                want is not None and have != want
                for have, want in zip(value.shape, shape, strict=False)
            )
        ):
            want_text = "(" + ", ".join("n" if w is None else str(w) for w in shape) + ")"
            raise ModelFileError(
                f"{self.source}: array {name!r} has shape {value.shape}, expected {want_text}"
            )
        if not np.all(np.isfinite(value)):
            raise ModelFileError(f"{self.source}: array {name!r} holds NaN or infinity")
        return np.asarray(value, dtype=np.float64)

    def scalar(self, name: str) -> float:
        """0-d float array ``name`` as a float (`array`)."""
        return float(self.array(name, 0))

    def meta(self, key: str) -> Any:
        if key not in self.metadata:
            raise ModelFileError(f"{self.source}: metadata lacks {key!r}")
        return self.metadata[key]


SHIPPED_FILES = {
    "jfc": "jfc.npz",
    "warmstart": "warmstart.npz",
    "jfc_field": "jfc_field.npz",
    "train_rows": "jump_dataset_seed0.parquet",
    "test_rows": "jump_dataset_seed1.parquet",
    "test_rows_seed2": "jump_dataset_seed2.parquet",
    "test_rows_seed3": "jump_dataset_seed3.parquet",
}


def shipped_path(name: str) -> Path:
    """Where the package keeps one of its trained files (``SHIPPED_FILES``)."""
    from importlib import resources

    return Path(str(resources.files("omnijump") / "data" / SHIPPED_FILES[name]))


def robot_sha256(mjcf_path: str | Path | None = None) -> str:
    """SHA-256 of a robot MJCF (default: the shipped Mini Cheetah), as the dataset records it."""
    return mjcf_sha256(mjcf_path)


def save_model_file(
    path: str | Path, kind: str, version: int, arrays: dict[str, Any], metadata: dict[str, Any]
) -> Path:
    """Write ``arrays`` and ``metadata`` to ``path`` (.npz), atomically."""
    out = Path(path)
    if out.suffix != ".npz":
        raise ModelFileError(f"{out}: a model file name must end in .npz")
    meta = {"format": kind, "format_version": version, **metadata}
    payload: dict[str, Any] = {k: np.asarray(v) for k, v in arrays.items()}
    for name, value in payload.items():
        if value.dtype == object:  # would need pickle to read back
            raise TypeError(f"array {name!r} is an object array")
    payload[META_KEY] = np.array(json.dumps(meta, sort_keys=True))
    atomic_write(out, lambda tmp: np.savez_compressed(tmp, **payload))
    return out


def load_model_file(
    path: str | Path, kind: str, version: int, robot_mjcf_sha256: str | None
) -> ModelFile:
    """Read a model file of ``kind``; refuse it when it was made for another robot.

    ``robot_mjcf_sha256``: the hash of the robot in use (``robot_sha256()``), or None to skip
    the check (inspecting a file, not using it).
    """
    src = Path(path)
    if not src.is_file():
        raise ModelFileError(f"model file not found: {src}")
    try:
        arrays = read_npz(src)
    except NpzError as exc:
        raise ModelFileError(f"{src}: not a readable .npz model file ({exc})") from None
    if META_KEY not in arrays:
        raise ModelFileError(f"{src}: no {META_KEY!r} entry; not an omnijump model file")
    text = arrays.pop(META_KEY)
    if text.ndim != 0 or text.dtype.kind != "U":
        raise ModelFileError(f"{src}: {META_KEY!r} is not one string of JSON")
    try:
        meta = json.loads(str(text))
    except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
        raise ModelFileError(f"{src}: malformed metadata ({type(exc).__name__}: {exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != kind:
        found = meta.get("format") if isinstance(meta, dict) else None
        raise ModelFileError(f"{src}: a {short_repr(found)} file, expected {kind!r}")
    if meta.get("format_version") != version:
        raise ModelFileError(
            f"{src}: {kind} version {short_repr(meta.get('format_version'))}, "
            f"this omnijump reads {version}"
        )
    sha = meta.get("robot_mjcf_sha256")
    if robot_mjcf_sha256 is not None and sha != robot_mjcf_sha256:
        shown = sha[:12] if isinstance(sha, str) else short_repr(sha)
        raise ModelFileError(
            f"{src}: trained for the robot MJCF with SHA-256 {shown}..., "
            f"but the robot in use has {robot_mjcf_sha256[:12]}...; retrain it on a dataset "
            "generated with this robot (docs/CLASSIFIER.md)"
        )
    return ModelFile(arrays=arrays, metadata=meta, source=str(src))


def open_model(
    path: str | Path | None, shipped: str, kind: str, version: int, check_robot: str | None
) -> ModelFile:
    """``load_model_file`` with the package's defaults: ``path`` None is the shipped file
    ``shipped``; ``check_robot`` is an MJCF path whose hash the file must carry,
    ``"default"`` for the shipped robot, or None for no check."""
    src = Path(path) if path is not None else shipped_path(shipped)
    if check_robot is None:
        sha = None
    else:
        sha = robot_sha256(None if check_robot == "default" else check_robot)
    return load_model_file(src, kind, version, sha)
