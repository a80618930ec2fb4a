"""Writing files so that a crash, a kill or a full disk never leaves half of one, and
checking where an output will go before the work that makes it starts.

Every output goes to a temporary file beside its target (``.tmp-<random>-<name>``, so a
later run or a reader can tell debris from results) and is renamed over the target only
once it is complete and on disk; on any failure the temporary is removed and the old file,
if there was one, is left as it was. A failed write (a full disk, a file over ``ulimit -f``:
Python ignores SIGXFSZ, so the write fails with EFBIG) is an `OutputFileError` naming the
file.

`check_output_path` is the one check of an output path, made at the start of every command
and library call that writes, so that a path that cannot be written fails before minutes of
work rather than after them. It creates nothing: a missing folder is created by the write.
"""

from __future__ import annotations

import io
import math
import os
import stat
import uuid
import zipfile
import zlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from omnijump.errors import InputFileError, InvalidInputError, OutputFileError

TMP_PREFIX = ".tmp-"


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _target(path: str | Path) -> Path:
    """Where a write to ``path`` lands: through a symbolic link to the file it names (as
    an in-place write would), so the link stays a link."""
    out = Path(path)
    return Path(os.path.realpath(out)) if out.is_symlink() else out


NAME_MAX = 255  # bytes in one file name (Linux, macOS)


def _tmp_name(name: str) -> str:
    """``.tmp-<random>-<name>``, the name shortened (its suffix kept) to stay a valid name
    when ``name`` itself is near the longest allowed."""
    head = f"{TMP_PREFIX}{uuid.uuid4().hex}-"
    suffix = Path(name).suffix
    stem = name[: len(name) - len(suffix)]
    while stem and len((head + stem + suffix).encode()) > NAME_MAX:
        stem = stem[:-1]
    return head + stem + suffix


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """``write(tmp)`` then rename ``tmp`` to ``path``: readers see all of it or nothing.

    The temporary keeps the target's suffix, so writers that choose a format by the name
    (matplotlib, imageio, Pillow) write the right one. The parent folder is created. A
    symbolic link at ``path`` is written through: the file it points to is replaced. Any
    `OSError` (disk full, file too large, permission) becomes an `OutputFileError` naming
    ``path``; the temporary is removed and the old file is left as it was.
    """
    out = _target(path)
    tmp = out.parent / _tmp_name(out.name)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            write(tmp)
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
            os.replace(tmp, out)
        finally:
            tmp.unlink(missing_ok=True)
        fsync_dir(out.parent)
    except OutputFileError:
        raise
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
        if exc.errno is None and "written" in reason:  # numpy's short write: the disk is full
            reason = f"the disk is full or the file too large: {reason}"
        raise OutputFileError(
            str(path), f"could not write ({reason}); an old file there is left as it was", exc.errno
        ) from exc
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


def read_npy_header(fp: IO[bytes]) -> tuple[tuple[int, ...], bool, np.dtype[Any]]:
    """Shape, Fortran order and dtype of the ``.npy`` array at ``fp``, its header read and
    none of its data: what a reader checks before it allocates. A version other than 1.0
    or 2.0 is a ValueError."""
    fmt = np.lib.format
    version = fmt.read_magic(fp)
    if version == (1, 0):
        return fmt.read_array_header_1_0(fp)
    if version == (2, 0):
        return fmt.read_array_header_2_0(fp)
    raise ValueError(f"format version {version} (1.0 or 2.0 expected)")


def _read_npy(buf: io.BytesIO, size: int, name: str) -> np.ndarray:
    fmt = np.lib.format
    try:
        shape, _fortran, dtype = read_npy_header(buf)
    except ValueError as exc:
        raise NpzError(f"member {name!r}: .npy {exc}") from None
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


def suffix_text(suffixes: Sequence[str]) -> str:
    """``a file name ending in .a, .b or .c``."""
    names = list(suffixes)
    listed = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]
    return f"a file name ending in {listed}"


def _writable_folder(folder: Path) -> bool:
    return os.access(folder, os.W_OK | os.X_OK)


def check_output_path(
    path: str | Path,
    field: str,
    *,
    suffixes: Sequence[str] = (),
    folder: bool = False,
    any_case: bool = True,
    inputs: Sequence[str | Path | None] = (),
) -> Path:
    """``path`` if an output can be written there, else an `InvalidInputError` naming
    ``field``. Creates nothing.

    A file output (``folder=False``) must end in one of ``suffixes`` (in any case, unless
    not ``any_case``: the formats whose readers want the lower-case name), must not
    be an existing folder or anything but a regular file (a device, a pipe), and must not
    be one of ``inputs`` (writing it would destroy what is being read). A folder output
    (``folder=True``) must be a folder if it exists. Either way the nearest existing
    folder above it must be a folder, not a file, and writable. A symbolic link is judged
    by the file it points to (`atomic_write` writes through it).
    """
    out = Path(path)
    given = str(out)
    if str(path) == "":
        raise InvalidInputError(field, given, "a file or folder name")
    on_the_way = Path(out.anchor or ".")
    for part in out.parts[1:] if out.anchor else out.parts:
        # ``new/../x`` would make the folder ``new`` to climb out of it, and the write could
        # land on what it made: a ``..`` must climb out of a folder that exists.
        if part == ".." and not on_the_way.is_dir():
            raise InvalidInputError(field, given, "a path whose '..' climbs out of a folder")
        on_the_way /= part
    suffix = out.suffix.lower() if any_case else out.suffix
    if not folder and suffixes and suffix not in {s.lower() if any_case else s for s in suffixes}:
        raise InvalidInputError(field, given, suffix_text(suffixes))
    real = Path(os.path.realpath(out))
    for other in inputs:
        if other is not None and Path(os.path.realpath(other)) == real:
            raise InvalidInputError(
                field, given, f"a file other than {other}, which this also uses"
            )
    try:
        mode: int | None = os.stat(out).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:  # ENOTDIR: a file on the way; ELOOP, EACCES
        mode = None
        if not isinstance(exc, NotADirectoryError):
            raise InvalidInputError(
                field, given, f"a path that can be reached ({exc.strerror})"
            ) from None
    if mode is not None:
        if folder and not stat.S_ISDIR(mode):
            raise InvalidInputError(field, given, "a folder (this is a file)")
        if not folder and stat.S_ISDIR(mode):
            raise InvalidInputError(field, given, "a file name (this is a folder)")
        if not folder and not stat.S_ISREG(mode):
            raise InvalidInputError(field, given, "a regular file (this is a device or pipe)")
        if folder:
            if not _writable_folder(out):
                raise InvalidInputError(field, given, "a writable folder")
            return out
        if not folder and not os.access(out, os.W_OK):
            raise InvalidInputError(field, given, "a file that may be replaced (it is read-only)")
    for above in out.absolute().parents:
        if not os.path.lexists(above):
            continue
        if above.is_symlink() and not above.exists():
            raise InvalidInputError(field, given, f"a path in a folder ({above} is a broken link)")
        if not above.is_dir():
            raise InvalidInputError(field, given, f"a path in a folder ({above} is a file)")
        if not _writable_folder(above):
            raise InvalidInputError(field, given, f"a path in a writable folder ({above} is not)")
        break
    return out


# ---------------------------------------------------------------------------- documents
class FieldReader:
    """Walks a parsed document (a scene's YAML, a plan's JSON), converting values and
    naming the field of every mistake: the rules every loader of the project shares
    (numbers are numbers and finite within a bound, no unknown keys, required keys there)."""

    container = "a mapping"  # how a message calls the document's objects
    root = ""  # the field name of the document itself
    max_number = math.inf  # the bound on a number where a field gives none

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, field: str, value: Any, expected: str) -> InputFileError:
        return InputFileError(self.source, field, value, expected)

    def mapping(
        self, value: Any, field: str, required: tuple[str, ...], optional: tuple[str, ...] = ()
    ) -> dict[str, Any]:
        allowed = required + optional
        if not isinstance(value, dict):
            raise self.fail(
                field or self.root, value, f"{self.container} with keys {', '.join(allowed)}"
            )
        for key in value:
            if key not in allowed:
                raise self.fail(
                    f"{field}.{key}" if field else str(key),
                    key,
                    f"no unknown key (allowed here: {', '.join(allowed)})",
                )
        for key in required:
            if key not in value:
                raise self.fail(f"{field}.{key}" if field else key, None, "a value (required)")
        return value

    def number(self, value: Any, field: str, limit: float | None = None) -> float:
        bound = self.max_number if limit is None else limit
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(field, value, "a number")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number) or abs(number) > bound:
            raise self.fail(field, value, f"a finite number within +-{bound:g}")
        return number
