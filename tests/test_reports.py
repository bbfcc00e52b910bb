"""``report.html`` of every command that writes a report: self-contained, units on every
table, metrics that do not apply absent; rendered by headless Chromium where installed."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from html_checks import check_report

from flexjoint.cli import main


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--out", str(out)]) == 0
    return out


def test_reproduce_report_has_the_printed_numbers_beside_the_computed(reproduced: Path) -> None:
    tables = check_report(reproduced / "report.html")
    design = tables[0]
    assert design[0] == ["quantity", "unit", "computed", "printed"]
    gf = next(row for row in design if row[0] == "‖GF‖∞")
    assert gf[2:] == ["0.77098", "0.7708"]  # printed: (51) of the paper
    text = (reproduced / "report.html").read_text(encoding="utf-8")
    tracking = text[text.index("paper-tracking (design (56))") :]
    assert "max |e| after 5 s" in tracking
    assert "settling time" not in tracking and "overshoot" not in tracking  # moving reference


def test_compare_report(tmp_path: Path) -> None:
    argv = ["compare", "paper-tracking", "--controllers", "eid,pd", "--out", str(tmp_path)]
    assert main(argv) == 0
    tables = check_report(tmp_path / "report.html")
    assert not any("settling" in cell for cell in tables[0][0])  # no column for tracking


def test_montecarlo_report(tmp_path: Path) -> None:
    argv = ["montecarlo", "paper-position", "--runs", "8", "--seed", "1", "--out", str(tmp_path)]
    assert main(argv) == 0
    tables = check_report(tmp_path / "report.html")
    assert tables[0][1][0] == "completed runs"


def test_analyze_report(tmp_path: Path) -> None:
    assert main(["analyze", "paper-position", "--out", str(tmp_path)]) == 0
    check_report(tmp_path / "report.html")
    assert (tmp_path / "analysis.md").exists()


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Debian's chromium is not installed")
def test_chromium_renders_the_report(reproduced: Path, tmp_path: Path) -> None:
    """A real browser draws the page: the screenshot has the text's dark pixels and the
    figures' colours (a blank or unstyled page would not)."""
    shot = tmp_path / "report.png"
    command = [
        "chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
        "--no-first-run", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,2400",
        f"--screenshot={shot}", (reproduced / "report.html").as_uri(),
    ]  # fmt: skip
    subprocess.run(command, check=True, capture_output=True, timeout=120)
    pixels = matplotlib.image.imread(shot)[..., :3]
    dark = (pixels.max(axis=2) < 0.3).mean()
    coloured = (np.ptp(pixels, axis=2) > 0.3).mean()
    assert 0.005 < dark < 0.5 and coloured > 0.001
