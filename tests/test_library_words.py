"""The library speaks its own words: no error raised outside omnijump.cli names a --flag.

The library names the field (``out``, ``perturbation.pos_x_m``); cli.args shows it to the
user as the flag they typed, in the command they typed it in.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from omnijump.cli.args import COMMAND_FIELD_FLAGS, FIELD_FLAGS, user_message
from omnijump.errors import InputFileError, InvalidInputError

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "omnijump"
FLAG = re.compile(r"(^|[\s`(])--[a-z]")


def _strings(node: ast.AST) -> list[str]:
    """Every string constant in ``node`` (f-strings' literal parts included)."""
    return [
        n.value for n in ast.walk(node) if isinstance(n, ast.Constant) and isinstance(n.value, str)
    ]


def _flags_in_errors(path: Path) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Raise) and node.exc is not None:
            found += [
                f"{path.name}:{node.lineno}: {s!r}" for s in _strings(node.exc) if FLAG.search(s)
            ]
        elif isinstance(node, ast.Call):
            name = getattr(node.func, "id", getattr(node.func, "attr", ""))
            if name.endswith("Error") and node.args:
                found += [
                    f"{path.name}:{node.lineno}: {s!r}"
                    for arg in node.args
                    for s in _strings(arg)
                    if FLAG.search(s)
                ]
    return found


def test_no_library_error_names_a_command_line_flag() -> None:
    files = [p for p in PACKAGE.rglob("*.py") if "cli" not in p.relative_to(PACKAGE).parts]
    assert len(files) > 50
    offenders = [hit for p in sorted(files) for hit in _flags_in_errors(p)]
    assert not offenders, "\n".join(offenders)


def test_the_cli_shows_library_fields_as_their_flags() -> None:
    flags = [*FIELD_FLAGS.values(), *(f for c in COMMAND_FIELD_FLAGS.values() for f in c.values())]
    assert all(flag.startswith("--") for flag in flags)
    msg = user_message(InvalidInputError("perturbation.pos_x_m", 0.5, "a standard deviation"))
    assert msg.startswith("--noise-pos-m: expected a standard deviation")
    # One field, spelled by each command's own flag.
    friction = InvalidInputError("perturbation.friction_frac", 2.0, "a fraction")
    assert user_message(friction, "jump").startswith("--noise-friction:")
    assert user_message(friction, "execute").startswith("--noise-friction-frac:")
    # An entry of a file keeps its own name, and unknown fields pass through unchanged.
    assert user_message(InputFileError("a.yaml", "out", 1, "x")).startswith("a.yaml: out:")
    assert user_message(InvalidInputError("edge", 3, "an edge index")).startswith("edge:")


def test_a_number_too_large_is_told_its_bound_not_its_count() -> None:
    """`--to 1e9,0,0` was told "expected three numbers": it had three."""
    from omnijump.cli.args import parse_numbers

    with pytest.raises(InvalidInputError, match=r"three numbers, each within \+-1000, got"):
        parse_numbers("--to", "1e9,0,0", 3, "three numbers", limit=1000)
    with pytest.raises(InvalidInputError, match=r"--to: expected three numbers, got '1,0'"):
        parse_numbers("--to", "1,0", 3, "three numbers", limit=1000)
    assert parse_numbers("--to", "1,2,3", 3, "three numbers", limit=1000) == (1.0, 2.0, 3.0)
