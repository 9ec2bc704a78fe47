"""The house's layout: no import cycles between modules or packages, and the plumbing stays below.

Module-level imports only (imports inside functions are deliberate lazy loads; ``TYPE_CHECKING``
blocks never run). A package node is a top-level package (``common``, ``factory``, ...) or a
sub-package of ``factory`` (``factory.sources``, ...); ``factory``'s own root modules
(``factory.config``, ``factory.preview``, ``factory.stats``) count as nodes of their own.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

from common.paths import REPO_ROOT

PACKAGES = ("common", "factory", "crowd", "train", "evaluate", "bench")


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((REPO_ROOT / package).rglob("*.py")):
            parts = path.relative_to(REPO_ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


def _module_level_imports(path: Path) -> Iterator[tuple[str, int]]:
    """(imported module, line) of the statements that run at import time."""

    def walk(body: list[ast.stmt]) -> Iterator[ast.stmt]:
        for node in body:
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                yield from walk(node.orelse)
            elif isinstance(node, (ast.If, ast.Try, ast.With)):
                for block in ("body", "orelse", "finalbody", "handlers"):
                    for child in getattr(node, block, []) or []:
                        yield from walk(child.body if isinstance(child, ast.ExceptHandler) else [child])
            else:
                yield node

    for node in walk(ast.parse(path.read_text()).body):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module, node.lineno
            for alias in node.names:  # ``from factory import config`` imports a module
                yield f"{node.module}.{alias.name}", node.lineno


def import_graph() -> dict[str, set[str]]:
    """{module: project modules it imports at module level}."""
    modules = _modules()
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        for target, _ in _module_level_imports(path):
            if target in modules and target != name:
                graph[name].add(target)
    return graph


def package_of(module: str) -> str:
    parts = module.split(".")
    if parts[0] != "factory" or len(parts) == 1:
        return parts[0]
    return ".".join(parts[:2])


def find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of the directed graph (as a path), or [] if it has none."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = 2
        return []

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return []


def test_cycle_finder_finds_a_cycle() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) == []


def test_no_module_import_cycles() -> None:
    assert find_cycle(import_graph()) == []


@pytest.mark.parametrize("level", ["top-level packages", "factory sub-packages"])
def test_no_package_import_cycles(level: str) -> None:
    node = (lambda m: m.split(".")[0]) if level == "top-level packages" else package_of
    packages: dict[str, set[str]] = {}
    for module, targets in import_graph().items():
        packages.setdefault(node(module), set()).update(node(t) for t in targets if node(t) != node(module))
    assert find_cycle(packages) == []


def test_plumbing_and_crowd_import_no_application_package() -> None:
    """common/ is below everything; crowd/ (shared by factory and evaluate) needs only common/."""
    allowed = {"common": {"common"}, "crowd": {"common", "crowd"}}
    for module, targets in import_graph().items():
        top = module.split(".")[0]
        if top in allowed:
            assert {t.split(".")[0] for t in targets} <= allowed[top], module
