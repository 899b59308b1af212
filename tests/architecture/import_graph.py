"""The project's import graph, read from the source with :mod:`ast` (nothing is imported).

Used by ``test_layers.py``; kept apart so the rules can be checked on made-up trees too.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Import", "cycles", "module_files", "read_imports"]


@dataclass(frozen=True, slots=True)
class Import:
    """One import of a project module by another.

    Attributes:
        source: the importing module (dotted).
        target: the imported project module (dotted; a package stands for its ``__init__``).
        line: where in the source file.
        type_only: inside an ``if TYPE_CHECKING:`` block (no import at run time).
    """

    source: str
    target: str
    line: int
    type_only: bool


def module_files(root: Path, packages: Iterable[str]) -> dict[str, Path]:
    """Every module of ``packages`` under ``root``: dotted name -> file."""
    out: dict[str, Path] = {}
    for pkg in packages:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = list(f.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def _resolve(name: str, modules: Mapping[str, Path]) -> str | None:
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def read_imports(modules: Mapping[str, Path]) -> list[Import]:
    """Every import, at any depth (functions too), of one project module by another.

    ``from a.b import c`` counts as importing ``a.b.c`` when that is a module, else ``a.b``.
    A module importing its own enclosing package is not counted (Python runs the
    package's ``__init__`` first anyway).
    """
    out: list[Import] = []
    for mod, path in modules.items():
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(), filename=str(path))
        type_only_nodes: set[int] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.If) and _is_type_checking(node.test):
                for sub in node.body:
                    type_only_nodes.update(id(n) for n in ast.walk(sub))
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [t for a in node.names if (t := _resolve(a.name, modules))]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    pkg = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    pkg = pkg[: len(pkg) - node.level + 1]
                    base = ".".join([*pkg, *([node.module] if node.module else [])])
                for a in node.names:
                    t = _resolve(f"{base}.{a.name}", modules) if base else None
                    if t is None or t == _resolve(base, modules):
                        t = _resolve(base, modules)
                    if t:
                        targets.append(t)
            for t in targets:
                if t != mod and not mod.startswith(t + "."):
                    out.append(Import(mod, t, node.lineno, id(node) in type_only_nodes))
    return out


def cycles(imports: Iterable[Import]) -> list[tuple[str, ...]]:
    """The import cycles: each strongly connected group of modules (sorted), largest first."""
    graph: dict[str, set[str]] = {}
    for i in imports:
        graph.setdefault(i.source, set()).add(i.target)
        graph.setdefault(i.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[tuple[str, ...]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm; the graph is a few hundred modules
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(tuple(sorted(group)))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found, key=lambda g: (-len(g), g))
