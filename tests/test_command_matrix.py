"""Every shipped preset through every command, on short settings: each exits 0, or (tune
of an arm) exits 2 with its reason and writes nothing."""

from __future__ import annotations

from pathlib import Path

import pytest
import tomli_w

from flexjoint._io import parse_toml
from flexjoint.cli import main
from flexjoint.scenario_files import preset_names, read_scenario_text

ARM_REFUSALS = {"tune": "searches one chain's weights"}
"""The commands that serve single links only, and the start of their reason."""


def _short(tmp_path: Path, preset: str) -> Path:
    """``preset`` over 1 s (metrics after 0.5 s), as a scenario file."""
    data = parse_toml(*read_scenario_text(preset))
    data["duration"] = 1.0
    data.setdefault("metrics", {})["after"] = 0.5
    path = tmp_path / f"{preset}.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


@pytest.mark.parametrize("preset", preset_names())
def test_every_command_serves_every_preset(
    preset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = str(_short(tmp_path, preset))
    arm = "links" in parse_toml(*read_scenario_text(preset))
    commands = {
        "design": ["design", path],
        "simulate": ["simulate", path],
        "compare": ["compare", path, "--controllers", "eid,pd"],
        "montecarlo": ["montecarlo", path, "--runs", "2", "--out", str(tmp_path / "mc")],
        "analyze": ["analyze", path, "--out", str(tmp_path / "analysis")],
        "export": ["export", path, "--out", str(tmp_path / "export")],
    }
    for name, argv in commands.items():
        code = main(argv)
        captured = capsys.readouterr()
        if arm and name in ARM_REFUSALS:
            assert code == 2, name
            assert ARM_REFUSALS[name] in captured.err and "for now" not in captured.err
            assert not (tmp_path / name).exists()
        else:
            assert code == 0, f"{name}: {captured.err}"
