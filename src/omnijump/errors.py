"""The omnijump exception hierarchy: one root, subclasses that say what went wrong.

Every error a user can cause (a bad file, a bad argument) is an :class:`OmnijumpError`;
the CLI prints its message and exits non-zero instead of showing a traceback.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from collections.abc import Sequence
from typing import Any

# Values in messages are shown shortened: a hostile file can hold a value (a YAML alias
# bomb, a huge list) whose full repr would take gigabytes and minutes to build.
_SHORT = reprlib.Repr()  # keyword arguments only from Python 3.12
_SHORT.maxlevel, _SHORT.maxstring, _SHORT.maxother, _SHORT.maxlong = 3, 300, 120, 40
_SHORT.maxlist = _SHORT.maxtuple = _SHORT.maxdict = _SHORT.maxset = 6


def short_repr(value: Any) -> str:
    """``repr(value)``, bounded in size and depth whatever the value holds."""
    return _SHORT.repr(value)


class OmnijumpError(Exception):
    """Root of every error omnijump raises on purpose."""


class InvalidInputError(OmnijumpError, ValueError):
    """A value given by the caller is invalid.

    Carries the offending ``field``, the ``value`` given and what was ``expected`` so that
    messages name all three.
    """

    def __init__(self, field: str, value: Any, expected: str) -> None:
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"{field}: expected {expected}, got {short_repr(value)}")

    def __reduce__(self) -> tuple[Any, ...]:
        # Rebuilt from the constructor's arguments, so that the error crosses a process
        # pool's pipe: the default (the class called with ``args``) breaks the pool.
        return (type(self), (self.field, self.value, self.expected))


class RobotModelError(OmnijumpError):
    """The robot model file is missing, malformed or lacks what omnijump needs."""


class RenderError(OmnijumpError):
    """Headless rendering failed (usually no OpenGL backend; try MUJOCO_GL=egl)."""


class InputFileError(InvalidInputError):
    """A file given by the caller is missing, unreadable or holds an invalid value.

    ``source`` is the file; ``field`` names the entry inside it (``boxes[1].size_m``,
    ``heights_m``, ``PLY header``) so that the message points at the line to fix.
    """

    def __init__(self, source: str, field: str, value: Any, expected: str) -> None:
        super().__init__(field, value, expected)
        self.source = source
        self.args = (f"{source}: {self.args[0]}",)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.source, self.field, self.value, self.expected))


class SceneFileError(InputFileError):
    """A scene file (YAML) is missing, malformed or describes an impossible scene."""


class ModelFileError(OmnijumpError):
    """A learned-model file (classifier, warm starts) is missing, malformed or for another robot."""


def finite_numbers(field: str, values: Sequence[float], n: int) -> tuple[float, ...]:
    """``values`` as ``n`` floats, or an `InvalidInputError` naming ``field``."""
    if len(values) != n or not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
        raise InvalidInputError(field, values, f"{n} finite numbers")
    return tuple(float(v) for v in values)


# Seeds: what numpy's ``default_rng``, scikit-learn's ``random_state`` and OMPL all take.
SEED_LIMIT = 2**32


def check_seed(value: Any, field: str = "seed") -> int:
    """``value`` as a seed, a non-negative integer below 2**32, or an `InvalidInputError`
    naming ``field`` (a negative seed would otherwise fail deep inside numpy or
    scikit-learn, or mean "unseeded" to OMPL)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidInputError(field, value, "a non-negative integer below 2**32")
    seed = int(value)
    if not 0 <= seed < SEED_LIMIT:
        raise InvalidInputError(field, value, "a non-negative integer below 2**32")
    return seed


class OutputFileError(OmnijumpError, OSError):
    """An output could not be written (disk full, file too large, no permission).

    ``path`` is the file; the old file at ``path``, if there was one, is left as it was.
    An `OSError` too, so that code that handles failed writes keeps doing so.
    """

    def __init__(self, path: str, problem: str, errno: int | None = None) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.errno = errno
        self.problem = problem

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.path, self.problem, self.errno))


def check_count(field: str, value: Any, low: int, high: int | None = None) -> int:
    """``value`` as an integer in [low, high] (``high`` None: no upper bound), or an
    `InvalidInputError` naming ``field``.

    ``high`` bounds the work one number may ask for: a count typed with a few zeros too
    many must be refused at once, not run for a year or grow memory until the machine
    stops.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) < low:
        raise InvalidInputError(field, value, f"an integer >= {low:,}")
    if high is not None and int(value) > high:
        raise InvalidInputError(field, value, f"an integer from {low:,} to {high:,}")
    return int(value)
