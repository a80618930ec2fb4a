"""The command line's words: library field names as flags, and comma-separated values."""

from __future__ import annotations

import math

from omnijump.errors import InputFileError, InvalidInputError, OmnijumpError

# Library field names (`InvalidInputError.field`) and the flag a user gives each with.
# The library names its own fields; where a command passes a flag's value on unchecked,
# the error it gets back is shown with the flag the user typed.
FIELD_FLAGS: dict[str, str] = {
    "out": "--out",
    "video": "--video",
    "mjcf": "--mjcf",
    "samples": "--samples",
    "seed": "--seed",
    "workers": "--workers",
    "repeats": "--repeats",
    "scenes": "--scenes",
    "trials": "--trials",
    "mode": "--mode",
    "methods": "--methods",
    "warm_start": "--warm-start",
    "jumps": "--jumps",
    "selection": "--selection",
    "time_limit_s": "--time-limit-s",
    "resolution_m": "--resolution",
    "noise.pos_m": "--noise-pos-m",
    "noise.yaw_rad": "--noise-yaw-rad",
    "noise.friction_frac": "--noise-friction-frac",
    "noise.motor_frac": "--noise-motor-frac",
    "noise.seed": "--seed",
}


def user_message(exc: OmnijumpError) -> str:
    """The error as the CLI prints it: a library field named by its flag (an entry of an
    input file keeps its own name)."""
    if isinstance(exc, InvalidInputError) and not isinstance(exc, InputFileError):
        flag = FIELD_FLAGS.get(exc.field)
        if flag is not None:
            return str(InvalidInputError(flag, exc.value, exc.expected))
    return str(exc)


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


def float_list(flag: str, text: str, count: int | None = None) -> tuple[float, ...]:
    """Comma-separated numbers (``count`` of them, where given), or a user error naming
    ``flag``."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InvalidInputError(flag, text, "comma-separated numbers") from None
    if count is not None and len(values) != count:
        raise InvalidInputError(flag, text, f"{count} comma-separated numbers")
    return values
