"""The package's layers, read from its own imports: one definition for the
architecture test (``tests/test_architecture.py``) and the docs' layer figure.

``python tools/layers.py`` prints each layer's modules and any import that goes up.
"""

from __future__ import annotations

import ast
from pathlib import Path

from flexjoint.sim.engines import ENGINE_MODULES

SRC = Path(__file__).resolve().parents[1] / "src"
LAYERS = (
    ("ground", ("_io", "_validation", "_schema", "_compiled", "_blas", "errors", "_version",
                "_html")),
    ("parts", ("model", "reference", "specification", "solver")),
    ("design", ("design",)),
    ("control", ("control",)),
    ("scenario data", ("scenario", "scenario_joints")),
    ("scenario files", ("scenario_toml", "arm_scenario_toml", "scenario_files", "scenarios")),
    ("sim", ("sim",)),
    ("analysis", ("analysis",)),
    ("top", ("report", "export", "cli", "")),
)
"""Layers bottom-up, by the first part of the module's name inside the package."""
LEAVES = (
    "flexjoint.analysis.metrics",
    "flexjoint.report.figures",
)
"""Modules that import only the ground: any layer may call them (a result its metrics
and its figure)."""


def modules() -> dict[str, Path]:
    """Every module of the package by dotted name, with its file."""
    found = {}
    for path in sorted((SRC / "flexjoint").rglob("*.py")):
        parts = path.relative_to(SRC).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package modules that module ``name`` imports, lazily or not (not those under
    ``if TYPE_CHECKING:``), its own package's ``__init__`` left out."""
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


def layer(name: str) -> int:
    """Index in :data:`LAYERS` of module ``name``."""
    inner = name.removeprefix("flexjoint").removeprefix(".").split(".")[0]
    return next(i for i, (_, firsts) in enumerate(LAYERS) if inner in firsts)


ENGINES = ENGINE_MODULES
"""The engines' modules (:data:`flexjoint.sim.engines.ENGINES`): they take parts (plant,
disturbances, reference, controller, options)."""


def graph() -> dict[str, set[str]]:
    """Each module's imports of other package modules (lazy ones included)."""
    found = modules()
    return {name: imports(name, path, found) for name, path in found.items()}


def upward(edges: dict[str, set[str]]) -> list[tuple[str, str]]:
    """Imports that go to a higher layer and not to a leaf."""
    return [
        (name, target)
        for name, targets in sorted(edges.items())
        for target in sorted(targets)
        if layer(target) > layer(name) and target not in LEAVES
    ]


if __name__ == "__main__":
    edges = graph()
    for index, (title, _) in enumerate(LAYERS):
        names = sorted(n for n in edges if layer(n) == index)
        shown = ", ".join(n.removeprefix("flexjoint.") or "flexjoint" for n in names)
        print(f"{index} {title}: {shown}")
    for name, target in upward(edges):
        print(f"upward: {name} -> {target}")
