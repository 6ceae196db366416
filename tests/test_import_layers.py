"""The package's import layers: no import loop between its packages or its files, no module
too long to find one's way in, and ``config.py`` at the bottom (it imports only ``errors``).

The imports are read from the source with :mod:`ast`, nothing is imported: every ``import``
and ``from ... import`` anywhere in a file, those inside functions (lazy imports) included,
relative ones resolved. ``from ego2robot.io import episode`` is the module
``ego2robot/io/episode.py`` when that file exists, else a name of ``ego2robot/io/__init__.py``.
A package is ``ego2robot.<name>`` (a folder or a top-level module such as ``config``).
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

from tests.helpers import REPO

PACKAGE = "ego2robot"
MAX_LINES = 600


def _modules() -> dict[str, Path]:
    """Dotted module name → file, for every ``.py`` file of the package."""
    out = {}
    for path in sorted((REPO / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(REPO).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


@cache
def import_graph() -> dict[str, frozenset[str]]:
    """Module → the package modules it imports anywhere in its file."""
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".") if is_package else name.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                targets = [f"{target}.{a.name}" if f"{target}.{a.name}" in modules else target for a in node.names]
            else:
                continue
            for target in targets:
                while target and target not in modules:  # a name inside a module: the module
                    target = target.rpartition(".")[0]
                if target.split(".")[0] == PACKAGE and target != name:
                    found.add(target)
        graph[name] = frozenset(found)
    return graph


def _package(module: str) -> str:
    return ".".join(module.split(".")[:2])


def _cycles(graph: dict[str, frozenset[str]]) -> list[list[str]]:
    """The strongly connected components with more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(graph.get(node, ())):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                other = stack.pop()
                on_stack.discard(other)
                component.append(other)
                if other == node:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return out


def test_the_scan_sees_lazy_and_relative_imports():
    graph = import_graph()
    assert "ego2robot.io.episode" in graph["ego2robot.visual.stage"]  # from ego2robot.io import episode
    assert "ego2robot.visual.masks.segmenter" in graph["ego2robot.visual.stage"]  # inside a function
    assert "ego2robot.errors" in graph["ego2robot.config"]


def test_no_import_loop_between_files():
    assert _cycles(import_graph()) == []


def test_no_import_loop_between_packages():
    packages: dict[str, set[str]] = {}
    for module, imported in import_graph().items():
        edges = packages.setdefault(_package(module), set())
        edges |= {_package(m) for m in imported if _package(m) != _package(module)}
    loops = _cycles({name: frozenset(edges) for name, edges in packages.items()})
    where = {
        tuple(loop): sorted(f"{m} -> {i}" for m, imported in import_graph().items() if _package(m) in loop
                            for i in imported if _package(i) in loop and _package(i) != _package(m))
        for loop in loops
    }  # fmt: skip
    assert loops == [], where


def test_no_module_is_over_600_lines():
    long = {str(path.relative_to(REPO)): n for path in _modules().values()
            if (n := len(path.read_text().splitlines())) > MAX_LINES}  # fmt: skip
    assert long == {}


def test_config_imports_only_errors():
    assert import_graph()["ego2robot.config"] == {"ego2robot.errors"}
