"""Every shipped preset through every command, on short settings: each exits 0."""

from __future__ import annotations

from pathlib import Path

import pytest
import tomli_w

from flexjoint._io import parse_toml
from flexjoint.cli import main
from flexjoint.scenario_files import preset_names, read_scenario_text


def _short(tmp_path: Path, preset: str, duration: float) -> str:
    """``preset`` over ``duration`` s (metrics after half of it), as a scenario file."""
    data = parse_toml(*read_scenario_text(preset))
    data["duration"] = duration
    data.setdefault("metrics", {})["after"] = duration / 2
    path = tmp_path / f"{preset}-{duration:g}.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("preset", preset_names())
def test_every_command_serves_every_preset(
    preset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """1 s runs; tune scores max |e| or settling after 3 s, so its run lasts 4 s, one
    generation of the search."""
    path = _short(tmp_path, preset, 1.0)
    commands = {
        "design": ["design", path],
        "simulate": ["simulate", path],
        "compare": ["compare", path, "--controllers", "eid,pd"],
        "montecarlo": ["montecarlo", path, "--runs", "2", "--out", str(tmp_path / "mc")],
        "analyze": ["analyze", path, "--out", str(tmp_path / "analysis")],
        "tune": ["tune", _short(tmp_path, preset, 4.0), "--budget", "1",
                 "--out", str(tmp_path / "tuned")],
        "export": ["export", path, "--out", str(tmp_path / "export")],
    }  # fmt: skip
    for name, argv in commands.items():
        code = main(argv)
        captured = capsys.readouterr()
        assert code == 0, f"{name}: {captured.err}"
