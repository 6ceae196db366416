"""The benchmarks are thin clients of the library: read with ``ast``, no file under
``benchmarks/`` imports ``tests`` or another benchmark, or changes ``sys.path``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
FILES = sorted(BENCHMARKS.glob("*.py"))
NAMES = {path.stem for path in FILES}


def imported_modules(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, module) of every import, at the top and inside functions alike."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
            if node.module == "benchmarks":  # from benchmarks import egodex_truth
                out += [(node.lineno, f"benchmarks.{alias.name}") for alias in node.names]
    return out


def sys_path_changes(tree: ast.AST) -> list[int]:
    """Lines that call ``sys.path.<anything>(...)`` or assign to ``sys.path``."""

    def is_sys_path(node: ast.AST) -> bool:
        return (
            isinstance(node, ast.Attribute)
            and node.attr == "path"
            and isinstance(node.value, ast.Name)
            and node.value.id == "sys"
        )

    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and is_sys_path(node.func.value):
            lines.append(node.lineno)
        elif isinstance(node, (ast.Assign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            lines += [node.lineno for t in targets if is_sys_path(t)]
    return lines


def test_there_are_benchmarks():
    assert len(FILES) > 10


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_benchmark_imports_only_the_library(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    wrong = [
        f"{path.name}:{line}: import {module}"
        for line, module in imported_modules(tree)
        if module.split(".")[0] == "tests"
        or module.split(".")[0] in NAMES
        or (module.startswith("benchmarks.") and module.split(".")[1] in NAMES)
    ]
    assert not wrong, (
        "benchmarks get shared code from ego2robot (ego2robot.evaluation), not from tests or each other:\n"
        + "\n".join(wrong)
    )
    changed = sys_path_changes(tree)
    assert not changed, f"{path.name}: sys.path changed on lines {changed}"


def test_the_checks_catch_what_they_are_for():
    source = (
        "import sys\nsys.path.insert(0, 'x')\nfrom tests.helpers import copy_repo\nimport real_visual\n"
        "from benchmarks import egodex_truth\ndef f():\n    import tests.tiny_models\n"
    )
    tree = ast.parse(source)
    modules = [m for _, m in imported_modules(tree)]
    assert {"tests.helpers", "real_visual", "benchmarks.egodex_truth", "tests.tiny_models"} <= set(modules)
    assert sys_path_changes(tree) == [2]
