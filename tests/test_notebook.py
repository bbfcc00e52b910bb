"""examples/tour.ipynb runs top to bottom in a real kernel (nbclient), and shows its
results, designs and certificates as HTML tables (their ``_repr_html_``)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "tour.ipynb"


@pytest.fixture(scope="module")
def executed() -> object:
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(cell.get("outputs") for cell in notebook.cells if cell.cell_type == "code")
    nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3").execute()
    return notebook


def _html(cell: object) -> str:
    return "".join(out.get("data", {}).get("text/html", "") for out in cell.outputs)  # type: ignore[attr-defined]


def test_the_tour_runs_and_shows_tables(executed: object) -> None:
    cells = [c for c in executed.cells if c.cell_type == "code"]  # type: ignore[attr-defined]
    assert all(out.output_type != "error" for c in cells for out in c.outputs)
    captions = [re.findall(r"<caption>(.*?)</caption>", _html(c)) for c in cells]
    assert captions[0] == ["EID design", "EID stability certificate, (45)-(47)"]
    assert captions[1] == ["simulation paper-position", "metrics"]
    assert captions[3] == ["Kalman-estimator EID certificate"]
    assert captions[4] == ["metrics"]
    assert captions[6] == ["simulation two-link-position", "metrics per joint"]  # one result type
    assert any("image/png" in out.get("data", {}) for out in cells[2].outputs)


def test_the_tables_hold_the_papers_numbers(executed: object) -> None:
    """‖GF‖∞ 0.77098 (the paper prints 0.7708, (51)) and the 5.547 s settling time the
    README's console block shows for `flexjoint simulate paper-position`."""
    cells = [c for c in executed.cells if c.cell_type == "code"]  # type: ignore[attr-defined]
    assert "<td>‖GF‖∞ (condition 2: &lt; 1)</td><td>0.77098 at" in _html(cells[0])
    assert "<td>settling time</td><td>5.547</td><td>s</td>" in _html(cells[1])
    assert "<td>verdict</td><td>certified</td>" in _html(cells[3])
