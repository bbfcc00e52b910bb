"""The layers of ``docs/architecture.md`` (defined in ``tools/layers.py``): every import
(lazy ones included, those under ``TYPE_CHECKING`` not) goes to the module's own layer
or below, or to a leaf, engines take parts, and the modules form no import cycle."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from layers import ENGINES, LAYERS, LEAVES, graph, imports, layer, modules, upward

from flexjoint.sim.engines import ENGINES as ENGINE_TABLE
from flexjoint.sim.engines import Engine

MODULES = modules()
GRAPH = graph()


def test_every_module_has_a_layer() -> None:
    for name in MODULES:
        layer(name)


def test_imports_go_down_or_to_a_leaf() -> None:
    assert upward(GRAPH) == []


@pytest.mark.parametrize("leaf", LEAVES)
def test_leaves_import_only_the_ground(leaf: str) -> None:
    assert all(layer(target) == 0 for target in GRAPH[leaf]), GRAPH[leaf]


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


def test_the_checker_sees_a_lazy_import_and_skips_type_checking(tmp_path: Path) -> None:
    """The same reading on a two-module package, and an upward import is reported."""
    (tmp_path / "a.py").write_text("def f():\n    from . import b\n")
    (tmp_path / "b.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from . import a\n"
    )
    found = {"p.a": tmp_path / "a.py", "p.b": tmp_path / "b.py"}
    assert imports("p.a", found["p.a"], found) == {"p.b"}
    assert imports("p.b", found["p.b"], found) == set()
    assert upward({"flexjoint.model.params": {"flexjoint.sim.dispatch"}}) == [
        ("flexjoint.model.params", "flexjoint.sim.dispatch")
    ]
    assert LAYERS[0][0] == "ground"


@pytest.mark.parametrize("engine", ENGINES)
def test_engines_take_parts_and_import_no_other_engine(engine: str) -> None:
    source = MODULES[engine].read_text(encoding="utf-8")
    assert "scenario" not in source.lower(), f"{engine} mentions a scenario"
    assert not GRAPH[engine] & set(ENGINES)
    assert not any(target.startswith("flexjoint.analysis") for target in GRAPH[engine])


@pytest.mark.parametrize("engine", ENGINE_TABLE, ids=lambda e: e.function)
def test_every_engine_takes_run_options_and_calls_its_kernel(engine: Engine) -> None:
    # the one list of engines (flexjoint.sim.engines): each takes RunOptions and no
    # scenario, and imports the compiled kernel the list names
    import inspect

    parameters = inspect.signature(engine.load()).parameters
    assert parameters["options"].annotation == "RunOptions"
    assert not any("scenario" in name for name in parameters)
    assert f"flexjoint.sim.{engine.kernel}" in GRAPH[f"flexjoint.sim.{engine.module}"]
