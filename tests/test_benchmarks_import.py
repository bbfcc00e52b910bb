"""Every benchmark and example script imports, and the ``flexjoint.X`` names it reads
exist: the scripts are run by hand, not by the suite, so a renamed function or type
would otherwise go unseen (annotations included, which Python does not evaluate)."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest

import flexjoint

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted([*(ROOT / "benchmarks").glob("*.py"), *(ROOT / "examples").glob("*.py")])


@pytest.mark.parametrize("path", SCRIPTS, ids=[f"{p.parent.name}/{p.stem}" for p in SCRIPTS])
def test_script_imports_and_its_public_names_exist(
    path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(str(path.parent))  # the benchmarks import timing.py
    spec = importlib.util.spec_from_file_location(f"script_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # top level only: each runs its work under __main__
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = {node.attr for node in ast.walk(tree)
             if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
             and node.value.id == "flexjoint"}  # fmt: skip
    missing = sorted(n for n in names if not hasattr(flexjoint, n))
    assert not missing, f"{path.name} reads flexjoint.{', flexjoint.'.join(missing)}"
