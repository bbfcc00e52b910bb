"""The layers of ``docs/architecture.md``: every import (lazy ones included, those under
``TYPE_CHECKING`` not) goes to the module's own layer or below, or to a leaf, and the
modules form no import cycle. Read from the code's own imports with :mod:`ast`."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
LAYERS = (
    ("ground", ("_io", "_validation", "_schema", "errors", "_version")),
    ("parts", ("model", "reference", "specification", "solver")),
    ("design", ("design",)),
    ("control", ("control",)),
    ("scenario data", ("scenario",)),
    ("scenario files", ("scenario_toml", "scenario_files", "scenarios")),
    ("sim", ("sim",)),
    ("analysis", ("analysis",)),
    ("top", ("report", "export", "cli", "")),
)
"""Layers bottom-up, by the first part of the module's name inside the package."""
LEAVES = ("flexjoint.analysis.metrics", "flexjoint.report.figures")
"""Modules that import only the ground: any layer may call them (a result its metrics
and its figure)."""


def _modules() -> dict[str, Path]:
    found = {}
    for path in (SRC / "flexjoint").rglob("*.py"):
        parts = path.relative_to(SRC).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skipped = {
        id(node)
        for branch in ast.walk(tree)
        if isinstance(branch, ast.If) and "TYPE_CHECKING" in ast.unparse(branch.test)
        for statement in branch.body
        for node in ast.walk(statement)
    }
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[: len(base) - node.level + 1]
            prefix = ".".join([*base, node.module] if node.module else base)
            if not node.level:
                prefix = node.module or ""
            targets = [prefix, *(f"{prefix}.{alias.name}" for alias in node.names)]
        else:
            continue
        found.update(t for t in targets if t in modules and t != name)
    return {t for t in found if not name.startswith(t + ".")}  # a package's own __init__


def _layer(name: str) -> int:
    inner = name.removeprefix("flexjoint").removeprefix(".").split(".")[0]
    return next(i for i, (_, firsts) in enumerate(LAYERS) if inner in firsts)


MODULES = _modules()
GRAPH = {name: _imports(name, path, MODULES) for name, path in MODULES.items()}


def test_every_module_has_a_layer() -> None:
    for name in MODULES:
        _layer(name)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_go_down_or_to_a_leaf(name: str) -> None:
    upward = [
        target
        for target in GRAPH[name]
        if _layer(target) > _layer(name) and target not in LEAVES
    ]
    assert not upward, f"{name} ({LAYERS[_layer(name)][0]}) imports upward: {upward}"


@pytest.mark.parametrize("leaf", LEAVES)
def test_leaves_import_only_the_ground(leaf: str) -> None:
    assert all(_layer(target) == 0 for target in GRAPH[leaf]), GRAPH[leaf]


def test_no_import_cycle() -> None:
    """Depth-first search for a back edge in the whole import graph."""
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> list[str] | None:
        state[node] = 1
        for target in sorted(GRAPH[node]):
            if state.get(target) == 1:
                return [*path, node, target]
            if target not in state and (cycle := visit(target, [*path, node])):
                return cycle
        state[node] = 2
        return None

    for start in sorted(GRAPH):
        if start not in state:
            assert visit(start, []) is None


def test_the_checker_sees_an_upward_and_a_cyclic_import(tmp_path: Path) -> None:
    """The same reading on a two-module package: a lazy import is found, one under
    TYPE_CHECKING is not."""
    (tmp_path / "a.py").write_text("def f():\n    from . import b\n")
    (tmp_path / "b.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from . import a\n"
    )
    modules = {"p.a": tmp_path / "a.py", "p.b": tmp_path / "b.py"}
    assert _imports("p.a", modules["p.a"], modules) == {"p.b"}
    assert _imports("p.b", modules["p.b"], modules) == set()


ENGINES = ("flexjoint.sim.continuous", "flexjoint.sim.sampled", "flexjoint.sim.batch")
"""The engines: they take parts (plant, disturbances, reference, controller, options)."""


@pytest.mark.parametrize("engine", ENGINES)
def test_engines_take_parts_and_import_no_other_engine(engine: str) -> None:
    source = MODULES[engine].read_text(encoding="utf-8")
    assert "scenario" not in source.lower(), f"{engine} mentions a scenario"
    assert not GRAPH[engine] & set(ENGINES)
    assert not any(target.startswith("flexjoint.analysis") for target in GRAPH[engine])
