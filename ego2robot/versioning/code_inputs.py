"""The package code a workflow step runs, computed from its imports.

A rule's job runs ``workflow/scripts/<name>.py``, which imports one or more functions from
``ego2robot.workflow`` (``from ego2robot.workflow import hands_job, run_job``). The files
those functions can execute are the step's *code inputs*: Snakemake reruns the rule's jobs
when one of them changes, and ``dvc.yaml`` lists the same files as the stage's deps
(``python -m ego2robot.versioning.dvc_stages`` writes it from ``workflow/dvc.template.yaml``).

The closure is read from the source with :mod:`ast`, nothing is imported:

- in the entry module (``ego2robot/workflow.py``) only its module-level imports and the
  imports inside the named functions, and inside the module's functions those call by name
  (the job functions import their stage lazily, so one job does not depend on every stage);
- in every other module, all of its imports, lazy ones inside functions included (a module
  is taken whole: a function of it the step does not call still counts);
- ``import a.b.c`` and ``from a.b import c`` also run the packages' ``__init__.py`` files,
  but only their module level (their import statements) where nothing but submodules is
  taken from them: a package's ``__init__`` function a step never calls is not its code;
  ``from ego2robot.io import episode`` is the module ``ego2robot/io/episode.py`` when that
  file exists, otherwise a name of ``ego2robot/io/__init__.py`` (which then counts whole);
- modules named in strings: a string constant that is the dotted name of a package module
  (``sources.ADAPTERS`` maps adapter names to them), and a plug-in group's name passed to a
  call (``plugins.make("ego2robot.segmenters", ...)``), which stands for the package's own
  modules registered in that group in ``pyproject.toml`` (the plug-ins the package ships).

Only files under ``ego2robot/`` count: third-party code is pinned by the lock file.
"""

from __future__ import annotations

import ast
import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

PACKAGE = "ego2robot"


@dataclass(frozen=True)
class ModuleImports:
    """What one parsed module imports: ``module_level`` outside every function, and per
    top-level function (methods included under their class's name) its own imports and
    the module's top-level names it uses (to follow calls inside the module)."""

    module_level: frozenset[str]
    by_function: dict[str, frozenset[str]]
    names_by_function: dict[str, frozenset[str]]

    @property
    def everything(self) -> frozenset[str]:
        """All modules the file imports anywhere."""
        out = set(self.module_level)
        for imports in self.by_function.values():
            out |= imports
        return frozenset(out)


def module_file(root: Path, module: str) -> Path | None:
    """The file of package module ``module`` (dotted) under ``root``, or None when it is no
    module of the package (a name inside one, or another distribution)."""
    if module != PACKAGE and not module.startswith(PACKAGE + "."):
        return None
    parts = module.split(".")
    as_package = root.joinpath(*parts, "__init__.py")
    if as_package.is_file():
        return as_package
    as_module = root.joinpath(*parts[:-1], parts[-1] + ".py")
    return as_module if as_module.is_file() else None


def module_name(root: Path, path: Path) -> str:
    """The dotted name of the package file ``path`` (``.../io/__init__.py`` → ``ego2robot.io``)."""
    parts = list(path.resolve().relative_to(root.resolve()).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@cache
def _plugin_modules(root: Path) -> dict[str, frozenset[str]]:
    """Plug-in group → the package modules ``pyproject.toml`` registers in it."""
    pyproject = root / "pyproject.toml"
    if not pyproject.is_file():
        return {}
    groups = tomllib.loads(pyproject.read_text()).get("project", {}).get("entry-points", {})
    return {
        group: frozenset(target.split(":")[0] for target in entries.values() if target.startswith(PACKAGE + "."))
        for group, entries in groups.items()
    }


PARENT = "^"  # before a package imported only for its submodules: its __init__'s module level runs, not its functions


def _resolve_from(root: Path, current: str, node: ast.ImportFrom, is_package: bool) -> list[str]:
    """The modules one ``from X import a, b`` names: X.a where that is a module, and X —
    as ``PARENT + X`` when every name is a submodule (then only X's module level runs)."""
    if node.level:
        base = current.split(".") if is_package else current.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    children = [f"{target}.{alias.name}" for alias in node.names]
    submodules = [c for c in children if module_file(root, c) is not None]
    return [PARENT + target if len(submodules) == len(children) else target, *submodules]


def _string_module(root: Path, node: ast.Constant) -> set[str]:
    """The package module a string constant names (``"ego2robot.sources.egodex"``), if any."""
    text = node.value
    if isinstance(text, str) and text.startswith(PACKAGE + ".") and text.replace(".", "").replace("_", "").isalnum():
        return {text} if module_file(root, text) is not None else set()
    return set()


def _plugin_group_modules(root: Path, node: ast.Call) -> set[str]:
    """The package's plug-in modules of a group a call names (``plugins.make("ego2robot.segmenters", ...)``)."""
    groups = _plugin_modules(root)
    found: set[str] = set()
    for arg in node.args:
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str) and arg.value in groups:
            found |= groups[arg.value]
    return found


@cache
def parse_imports(root: Path, path: Path, named: bool = True) -> ModuleImports:
    """The package modules ``path`` imports (dotted names; parents not yet added); with
    ``named`` also those it names in strings (what it may import by name)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    current = module_name(root, path)
    is_package = path.name == "__init__.py"

    def imports_in(node: ast.AST, skip_functions: bool) -> frozenset[str]:
        found: set[str] = set()
        stack = [node]
        while stack:
            item = stack.pop()
            if skip_functions and item is not node and isinstance(item, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            if isinstance(item, ast.Import):
                found |= {alias.name for alias in item.names}
            elif isinstance(item, ast.ImportFrom):
                found |= set(_resolve_from(root, current, item, is_package))
            elif named and isinstance(item, ast.Constant):
                found |= _string_module(root, item)
            elif named and isinstance(item, ast.Call):
                found |= _plugin_group_modules(root, item)
            stack.extend(ast.iter_child_nodes(item))
        # `import x.y.name` names x.y (a name inside a module: the module)
        resolved = {m if module_file(root, m.lstrip(PARENT)) is not None else m.rpartition(".")[0] for m in found}
        return frozenset(m for m in resolved if module_file(root, m.lstrip(PARENT)) is not None)

    by_function: dict[str, frozenset[str]] = {}
    names_by_function: dict[str, frozenset[str]] = {}
    for item in tree.body:
        if isinstance(item, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            by_function[item.name] = imports_in(item, skip_functions=False)
            names_by_function[item.name] = frozenset(n.id for n in ast.walk(item) if isinstance(n, ast.Name))
    return ModuleImports(
        module_level=imports_in(tree, skip_functions=True), by_function=by_function, names_by_function=names_by_function
    )


def _with_parents(module: str) -> list[str]:
    """``a.b.c`` → ``^a``, ``^a.b``, ``a.b.c`` (importing a module runs its packages' module level)."""
    direct = not module.startswith(PARENT)
    parts = module.lstrip(PARENT).split(".")
    return [PARENT + ".".join(parts[: i + 1]) for i in range(len(parts) - 1)] + [
        ("" if direct else PARENT) + ".".join(parts)
    ]


def closure(root: Path, entry: str, names: tuple[str, ...] | None = None) -> list[Path]:
    """The package files importing ``entry`` (dotted) can run, sorted.

    With ``names``, only those top-level functions of ``entry`` count (and the module's
    functions they use by name); without, the whole module. ``root`` is the folder that
    holds the ``ego2robot`` package (the repository).
    """
    root = Path(root).resolve()
    entry_file = module_file(root, entry)
    if entry_file is None:
        raise ValueError(f"{entry!r} is no module of {PACKAGE} under {root}")
    parsed = parse_imports(root, entry_file)
    if names is None:
        start = set(parsed.everything)
    else:
        missing = [n for n in names if n not in parsed.by_function]
        if missing:
            raise ValueError(f"{entry_file}: no top-level function {missing}")
        wanted, todo = set(), list(names)
        while todo:
            name = todo.pop()
            if name in wanted:
                continue
            wanted.add(name)
            todo += [n for n in parsed.names_by_function[name] if n in parsed.by_function]
        start = set(parsed.module_level).union(*(parsed.by_function[n] for n in wanted))
    # A package reached only as a parent runs its module level (its import statements); one
    # imported for its names runs whole, as any module (lazy imports, named modules).
    seen: dict[str, bool] = {}  # module → whole (True) or module level only
    todo = [m for module in [entry, *start] for m in _with_parents(module)]
    while todo:
        item = todo.pop()
        whole, module = not item.startswith(PARENT), item.lstrip(PARENT)
        if module_file(root, module) is None or seen.get(module, False) or (module in seen and not whole):
            continue
        seen[module] = whole
        if module == entry and names is not None:
            continue  # its imports are the ones counted above
        parsed_module = parse_imports(root, module_file(root, module), named=whole)
        for imported in parsed_module.everything if whole else parsed_module.module_level:
            todo += _with_parents(imported)
    return sorted(module_file(root, m).relative_to(root) for m in seen)


def script_entries(script: Path) -> list[tuple[str, tuple[str, ...]]]:
    """The package imports of a ``workflow/scripts`` file: ``[(module, (names...)), ...]``."""
    tree = ast.parse(Path(script).read_text(), filename=str(script))
    out: list[tuple[str, tuple[str, ...]]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == PACKAGE:
            out.append((node.module, tuple(alias.name for alias in node.names)))
        elif isinstance(node, ast.Import):
            out += [(alias.name, ()) for alias in node.names if alias.name.split(".")[0] == PACKAGE]
    return out


def script_code_inputs(root: Path, script: Path) -> list[str]:
    """The package files a rule's ``script:`` runs, as paths relative to ``root``, sorted.

    ``from M import f, g`` counts ``f`` and ``g`` of ``M`` (or the modules ``M.f``, ``M.g``
    where those are modules); ``import M`` counts the whole of ``M``."""
    root = Path(root).resolve()
    entries = script_entries(script)
    if not entries:
        raise ValueError(f"{script}: imports nothing from {PACKAGE}")
    files: set[Path] = set()
    for module, names in entries:
        submodules = tuple(n for n in names if module_file(root, f"{module}.{n}") is not None)
        functions = tuple(n for n in names if n not in submodules)
        for sub in submodules:
            files |= set(closure(root, f"{module}.{sub}"))
        if functions or not names:
            files |= set(closure(root, module, functions or None))
    return sorted(str(f) for f in files)


def import_graph(root: Path, named: bool = False) -> dict[str, set[str]]:
    """Every package module → the package modules its import statements name anywhere
    (lazy ones too; with ``named`` also the modules it names in strings), for the layering
    tests (tests/test_import_layers.py): parents' ``__init__`` files are not added, a module
    importing itself is left out."""
    root = Path(root).resolve()
    graph: dict[str, set[str]] = {}
    for path in sorted((root / PACKAGE).rglob("*.py")):
        name = module_name(root, path)
        graph[name] = {m.lstrip(PARENT) for m in parse_imports(root, path, named).everything} - {name}
    return graph
