"""Writing files so that a crash, a kill or a full disk never leaves half of one.

Every output goes to a temporary file beside its target (``.tmp-<random>-<name>``, so a
later run or a reader can tell debris from results) and is renamed over the target only
once it is complete and on disk; on any failure the temporary is removed and the old file,
if there was one, is left as it was.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from pathlib import Path

TMP_PREFIX = ".tmp-"


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """``write(tmp)`` then rename ``tmp`` to ``path``: readers see all of it or nothing.

    The temporary keeps the target's suffix, so writers that choose a format by the name
    (matplotlib, imageio, numpy) write the right one. The parent folder is created.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f"{TMP_PREFIX}{uuid.uuid4().hex}-{out.name}"
    try:
        write(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    fsync_dir(out.parent)
    return out


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_text(text))
