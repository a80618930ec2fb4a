"""The omnijump exception hierarchy: one root, subclasses that say what went wrong.

Every error a user can cause (a bad file, a bad argument) is an :class:`OmnijumpError`;
the CLI prints its message and exits non-zero instead of showing a traceback.
"""

from __future__ import annotations

from typing import Any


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
        super().__init__(f"{field}: expected {expected}, got {value!r}")


class RobotModelError(OmnijumpError):
    """The robot model file is missing, malformed or lacks what omnijump needs."""


class RenderError(OmnijumpError):
    """Headless rendering failed (usually no OpenGL backend; try MUJOCO_GL=egl)."""
