"""``flexjoint compare`` and the ``[controller] type`` scenario key."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import flexjoint
from flexjoint.analysis.compare import parse_controllers
from flexjoint.cli import main
from flexjoint.control.baselines import PDSettings, SMCSettings
from flexjoint.errors import ScenarioError

PRESET = Path(flexjoint.__file__).parent / "scenarios" / "paper-position.toml"
METRIC_KEYS = {
    "settling_time",
    "overshoot",
    "steady_state_error",
    "iae",
    "max_error_after",
    "rms_error",
    "peak_torque",
    "rms_torque",
    "peak_deflection",
}


def test_compare_json_is_one_object_keyed_by_controller(capsys: pytest.CaptureFixture) -> None:
    assert main(["compare", "paper-position", "--controllers", "eid,pd,smc", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert list(data) == ["eid", "pd", "smc"]
    for entry in data.values():
        assert set(entry) >= METRIC_KEYS and set(entry["nominal"]) >= METRIC_KEYS
        assert set(entry["units"]) >= METRIC_KEYS and entry["units"]["overshoot"] == "%"
    # EID's perturbed run is the one `flexjoint simulate` gives (same metrics)
    single = flexjoint.simulate(flexjoint.load_scenario("paper-position")).metrics()
    assert data["eid"]["settling_time"] == pytest.approx(single.settling_time, abs=2e-3)
    assert data["eid"]["peak_torque"] == pytest.approx(single.peak_torque, rel=1e-4)


def test_compare_writes_table_csv_json_and_figure(tmp_path: Path) -> None:
    """Each CSV row holds the metrics of that controller's run on that plant: EID's
    perturbed row is `flexjoint.simulate` of the scenario at the comparison's 5 ms step
    (the same run: equal to the last digit of ``repr``)."""
    import csv
    import dataclasses

    assert (
        main(["compare", "paper-position", "--controllers", "eid,eso", "--out", str(tmp_path)]) == 0
    )
    for name in ("comparison.md", "comparison.csv", "comparison.json", "comparison.png"):
        assert (tmp_path / name).stat().st_size > 0
    with (tmp_path / "comparison.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["controller"], r["plant"]) for r in rows] == [
        ("eid", "perturbed"), ("eid", "nominal"), ("eso", "perturbed"), ("eso", "nominal"),
    ]  # fmt: skip
    scenario = flexjoint.load_scenario("paper-position")
    alone = dataclasses.replace(scenario, solver=flexjoint.SolverOptions(step=5e-3))
    m = flexjoint.simulate(alone).metrics(scenario.metrics_after, scenario.settling_band)
    for key in METRIC_KEYS:
        assert float(rows[0][key]) == getattr(m, key), key
    assert rows[0]["status"] == rows[2]["status"] == "ok"


def test_compare_gives_each_refusal_its_reason(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """A refused controller is listed under the table with its reason, on the terminal
    and in comparison.md; the figure's legend holds only the controllers that ran."""
    argv = ["compare", "position-4096", "--controllers", "eid,fl-oracle", "--out", str(tmp_path)]
    assert main(argv) == 0
    reason = "fl-oracle refused: fl-oracle reads velocities; the scenario's digital loop reads " \
        "encoders only"  # fmt: skip
    assert reason in capsys.readouterr().out.splitlines()
    assert f"- {reason}" in (tmp_path / "comparison.md").read_text(encoding="utf-8").splitlines()


def test_the_comparison_figure_draws_only_what_ran(tmp_path: Path) -> None:
    from flexjoint.analysis.compare import compare
    from flexjoint.report.compare import comparison_figure

    runs = compare(flexjoint.load_scenario("position-4096"), ["eid", "fl-oracle"])
    fig = comparison_figure(runs, "t")
    legend = fig.axes[1].get_legend()
    labels = [text.get_text() for text in legend.get_texts()]
    assert labels[0] == "$q_d$" and [label.split()[0] for label in labels[1:]] == ["eid"]
    assert legend.get_title().get_text().startswith("refused: fl-oracle")
    # the torque row draws the 50 ms moving average of τ
    drawn = fig.axes[4].get_lines()[0].get_ydata()
    eid = runs[0].result
    width = 50
    assert drawn[500] == pytest.approx(float(eid.tau[475:525].mean()), rel=1e-12)
    assert len(drawn) == eid.t.size and width == round(0.05 / (eid.t[1] - eid.t[0]))


@pytest.mark.parametrize("text", ["", "eid,foo", "eid,eid"])
def test_bad_controller_lists_are_refused(text: str) -> None:
    with pytest.raises(ScenarioError, match="--controllers"):
        parse_controllers(text)


def _with_controller(tmp_path: Path, table: str) -> Path:
    text = PRESET.read_text()
    start = text.index("[controller]")
    end = text.index("[solver]")
    path = tmp_path / "custom.toml"
    path.write_text(text[:start] + table + "\n" + text[end:])
    return path


def test_scenario_key_selects_a_baseline(tmp_path: Path) -> None:
    path = _with_controller(tmp_path, '[controller]\ntype = "smc"\nswitching_gain = 50.0\n')
    scenario = flexjoint.load_scenario(path)
    assert scenario.controller == SMCSettings(switching_gain=50.0)
    assert flexjoint.simulate(scenario).ok
    pd = flexjoint.load_scenario(_with_controller(tmp_path, '[controller]\ntype = "pd"\n'))
    assert pd.controller == PDSettings()
    with pytest.raises(ScenarioError, match="uses controller type 'pd'"):
        _ = pd.design


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('type = "lqg"', "must be one of eid, pd, fl, eso, smc"),
        ('type = "pd"\nkp = -1.0', "controller.kp must be a finite number > 0"),
        ('type = "eso"\nrho = 1.0', "allowed keys in \\[controller\\]: type, observer_bandwidth"),
        ('type = "fl"\nmeasurement = "psychic"', "must be one of tracker, oracle"),
    ],
)
def test_bad_controller_tables_are_refused(tmp_path: Path, table: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        flexjoint.load_scenario(_with_controller(tmp_path, "[controller]\n" + table + "\n"))
