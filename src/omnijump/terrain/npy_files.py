"""Arrays in ``.npy`` form (a ``.npy`` cloud, the members of an ``.npz`` height map), read
only after their header is checked: a header may declare terabytes that a few bytes follow,
or a dtype that is not numbers."""

from __future__ import annotations

import math
from typing import IO

import numpy as np

from omnijump.errors import InputFileError
from omnijump.files import read_npy_header


def read_npy(
    src: str, field: str, fp: IO[bytes], data_bytes: int, max_items: int, kinds: str = "fiu"
) -> np.ndarray:
    """The array in ``fp`` (at the start of its ``.npy`` header), of at most ``max_items``
    items of the dtype kinds ``kinds`` (numpy's letters: float, integer, unsigned; ``b``: bool);
    ``data_bytes`` is how many bytes the stream holds from there. Any problem is an
    `InputFileError` naming ``src`` and ``field``."""
    start = fp.tell()
    try:
        shape, fortran, dtype = read_npy_header(fp)
    except (ValueError, EOFError, OSError) as exc:
        raise InputFileError(src, field, str(exc)[:80], "a .npy array (version 1 or 2)") from None
    if dtype.kind not in kinds or dtype.fields is not None or dtype.shape != ():
        expected = "booleans" if kinds == "b" else "numbers (float or integer)"
        raise InputFileError(src, field, str(dtype), expected)
    items = math.prod(shape)
    if items > max_items:
        raise InputFileError(src, field, shape, f"at most {max_items} items")
    need = items * dtype.itemsize
    have = data_bytes - (fp.tell() - start)
    if have != need:
        raise InputFileError(
            src, field, f"{have} bytes of data", f"{need} bytes for shape {shape} of {dtype}"
        )
    raw = fp.read(need)
    if len(raw) != need:
        raise InputFileError(src, field, f"{len(raw)} bytes of data", f"{need} bytes")
    return np.frombuffer(raw, dtype=dtype).reshape(shape, order="F" if fortran else "C")
