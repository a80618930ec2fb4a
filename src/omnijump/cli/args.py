"""Parsing of the command line's comma-separated values (poses, points)."""

from __future__ import annotations

import math

from omnijump.errors import InvalidInputError


def parse_numbers(
    flag: str, text: str, count: int, expected: str, limit: float = math.inf
) -> tuple[float, ...]:
    """``count`` comma-separated finite numbers smaller than ``limit`` in magnitude, or a
    user error naming ``flag`` and saying what was ``expected``."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) and abs(v) < limit for v in values):
        raise InvalidInputError(flag, text, expected)
    return values
