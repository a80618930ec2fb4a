"""Writing files so that a crash, a kill or a full disk never leaves half of one.

Every output goes to a temporary file beside its target (``.tmp-<random>-<name>``, so a
later run or a reader can tell debris from results) and is renamed over the target only
once it is complete and on disk; on any failure the temporary is removed and the old file,
if there was one, is left as it was.
"""

from __future__ import annotations

import io
import math
import os
import uuid
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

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


# ---------------------------------------------------------------------------- reading
# An .npz from elsewhere is read within bounds: a few kilobytes of deflated zeros can claim
# gigabytes, and a .npy header can claim an array larger than the bytes that follow it.
NPZ_MAX_BYTES = 256 * 2**20  # unpacked, all members together (the shipped files: < 7 MB)
NPZ_MAX_MEMBERS = 256
_NPZ_KINDS = "biufUS"  # booleans, numbers and strings: never objects (pickles) or records


def read_npz(
    path: str | Path, max_bytes: int = NPZ_MAX_BYTES, max_members: int = NPZ_MAX_MEMBERS
) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file by name, read with ``allow_pickle=False``.

    Raises `NpzError` saying what is wrong (the caller names the file): not a zip (a
    truncated file), a corrupt member (CRC), a member that is not a ``.npy`` array, a name
    twice, too many members or bytes, an object, record or zero-size dtype, or an array
    larger than its data.
    """
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            if len(infos) > max_members:
                raise NpzError(f"{len(infos)} members, at most {max_members} expected")
            total = sum(i.file_size for i in infos)
            if total > max_bytes:
                raise NpzError(f"{total} bytes unpacked, at most {max_bytes} expected")
            arrays: dict[str, np.ndarray] = {}
            for info in infos:
                name = info.filename
                if not name.endswith(".npy"):
                    raise NpzError(f"member {name!r} is not a .npy array")
                if name[:-4] in arrays:
                    raise NpzError(f"member {name!r} twice")
                with zf.open(info) as member:
                    raw = member.read()  # the declared size at most; checks the CRC
                arrays[name[:-4]] = _read_npy(io.BytesIO(raw), len(raw), name)
            return arrays
    except NpzError:
        raise
    except (OSError, EOFError, ValueError, TypeError, KeyError, NotImplementedError) as exc:
        raise NpzError(f"{type(exc).__name__}: {exc}") from None
    except (zipfile.BadZipFile, zlib.error, RuntimeError, MemoryError, OverflowError) as exc:
        raise NpzError(f"{type(exc).__name__}: {exc}") from None


def _read_npy(buf: io.BytesIO, size: int, name: str) -> np.ndarray:
    fmt = np.lib.format
    version = fmt.read_magic(buf)
    if version == (1, 0):
        shape, _fortran, dtype = fmt.read_array_header_1_0(buf)
    elif version == (2, 0):
        shape, _fortran, dtype = fmt.read_array_header_2_0(buf)
    else:
        raise NpzError(f"member {name!r}: .npy version {version} (1.0 or 2.0 expected)")
    if dtype.kind not in _NPZ_KINDS or dtype.hasobject or dtype.itemsize == 0:
        raise NpzError(f"member {name!r}: dtype {dtype.str} (numbers or strings expected)")
    need = math.prod(shape) * dtype.itemsize
    if need > size - buf.tell():
        raise NpzError(
            f"member {name!r}: shape {shape} of {dtype.str} needs {need} bytes, "
            f"{size - buf.tell()} follow its header"
        )
    buf.seek(0)
    array: np.ndarray = fmt.read_array(buf, allow_pickle=False)
    return array


class NpzError(ValueError):
    """What is wrong with an ``.npz`` file (`read_npz`), without its name: the caller
    raises its own error, naming the file."""
