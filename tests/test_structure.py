"""The code's shape: short functions, each shared type defined once (issue 18's rules)."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import omnijump

SRC = Path(omnijump.__file__).parent
MAX_FUNCTION_LINES = 120


def _modules() -> list[tuple[Path, ast.Module]]:
    return [(p, ast.parse(p.read_text(), str(p))) for p in sorted(SRC.rglob("*.py"))]


def test_the_source_tree_is_found() -> None:
    # Guards the checks below against passing on an empty tree.
    assert len(_modules()) > 50


def test_no_function_is_longer_than_120_lines() -> None:
    long = []
    for path, tree in _modules():
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                start = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                lines = (node.end_lineno or start) - start + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(SRC)}:{node.lineno} {node.name} ({lines})")
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: {long}"


def test_each_class_and_type_alias_is_defined_once() -> None:
    """Two classes of one name (two JumpFrames, two ProcessNoises) are two concepts that a
    reader cannot tell apart; a type alias written twice drifts."""
    where: dict[str, list[str]] = defaultdict(list)
    for path, tree in _modules():
        for node in tree.body:
            if isinstance(node, ast.ClassDef):
                where[node.name].append(str(path.relative_to(SRC)))
            elif (
                isinstance(node, ast.Assign)
                and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name)
                and isinstance(node.value, ast.Subscript | ast.BinOp)
                and node.targets[0].id[:1].isupper()
                and not node.targets[0].id.isupper()  # constants are not types
            ):
                where[node.targets[0].id].append(f"{path.relative_to(SRC)} (alias)")
    twice = {name: paths for name, paths in where.items() if len(paths) > 1}
    assert not twice, f"defined more than once: {twice}"
