"""The package's import graph has no cycle, every public name is importable, and removed names stay removed.

A module that imports one that imports it back (even lazily, inside a function) is the
kind of coupling that makes a change in one place break another; this test reads every
``import`` statement of the package, module-level and local, and fails on a cycle.
"""

from __future__ import annotations

import ast
import importlib
import pathlib

import pytest

import lqgltr

PKG = pathlib.Path(lqgltr.__file__).parent


def _imports(path: pathlib.Path) -> set[str]:
    """Names of the package's own modules that ``path`` imports (anywhere in the file)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                out.add(node.module.split(".")[0])
            else:  # from . import x, y
                out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("lqgltr."):
            out.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("lqgltr."):
                    out.add(a.name.split(".")[1])
    return out


def _graph() -> dict[str, set[str]]:
    mods = {p.stem for p in PKG.glob("*.py")}
    graph = {}
    for p in PKG.glob("*.py"):
        graph[p.stem] = {m for m in _imports(p) if m in mods and m != p.stem}
    return graph


def test_graph_is_read():
    g = _graph()
    # sanity: the reader sees the edges it must see
    assert "lti" in g["armax"] and "armax" in g["interop"] and "_validate" in g["lti"]


def test_no_import_cycle():
    g = _graph()
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(g[m]):
            if state.get(n) == 1:
                cycle = stack[stack.index(n):] + [n]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(g):
        if m not in state and m != "__init__":
            visit(m)


def test_public_names_resolve():
    for name in lqgltr.__all__:
        assert getattr(lqgltr, name) is not None, name


def test_removed_compatibility_names_stay_removed():
    # the package's lazy __getattr__ must not bring a removed module back
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("lqgltr.models")
    with pytest.raises(AttributeError):
        lqgltr.models  # noqa: B018
    assert "models" not in dir(lqgltr)
