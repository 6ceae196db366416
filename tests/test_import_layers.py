"""The package's import layers: no import loop between its packages or its files, no module
too long to find one's way in, and ``config.py`` at the bottom (it imports only ``errors``).

The imports are read from the source with :mod:`ast` (the code-input scan's
``import_graph``), nothing is imported: every ``import`` and ``from ... import`` anywhere in
a file, those inside functions (lazy imports) included, relative ones resolved; modules a
file names in strings (plug-ins, adapters) are not imports here. ``from ego2robot.io import episode`` is the module
``ego2robot/io/episode.py`` when that file exists, else a name of ``ego2robot/io/__init__.py``.
A package is ``ego2robot.<name>`` (a folder or a top-level module such as ``config``).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from ego2robot.versioning import code_inputs
from tests.helpers import REPO

PACKAGE = "ego2robot"
MAX_LINES = 600


def _modules() -> dict[str, Path]:
    """Dotted module name → file, for every ``.py`` file of the package."""
    return {code_inputs.module_name(REPO, path): path for path in sorted((REPO / PACKAGE).rglob("*.py"))}


@cache
def import_graph() -> dict[str, frozenset[str]]:
    """Module → the package modules its import statements name anywhere in its file
    (``ego2robot.versioning.code_inputs.import_graph``: a package's ``__init__`` counts where
    a statement imports from it)."""
    return {name: frozenset(imported) for name, imported in code_inputs.import_graph(REPO).items()}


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
    assert "ego2robot.io.episode" in graph["ego2robot.visual.masks.stage"]  # from ego2robot.io import episode
    assert "ego2robot.visual.masks.segmenter" in graph["ego2robot.visual.masks.stage"]  # inside a function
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
        tuple(loop): sorted(
            f"{m} -> {i}"
            for m, imported in import_graph().items()
            if _package(m) in loop
            for i in imported
            if _package(i) in loop and _package(i) != _package(m)
        )
        for loop in loops
    }
    assert loops == [], where


def test_no_module_is_over_600_lines():
    long = {
        str(path.relative_to(REPO)): n
        for path in _modules().values()
        if (n := len(path.read_text().splitlines())) > MAX_LINES
    }
    assert long == {}


def test_config_imports_only_errors():
    assert import_graph()["ego2robot.config"] == {"ego2robot.errors"}
