"""Design analysis (GF, loop, sensitivity) and the tuner (determinism, outputs)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from html_checks import check_report

import flexjoint
from flexjoint.analysis.design_analysis import (
    closed_loop_poles,
    disturbance_response,
    eid_loop,
    gf_response,
    sensitivity,
)
from flexjoint.analysis.tuning import (
    TuneOptions,
    evaluate,
    tune,
    tuned_scenario,
    tuning_plants,
)
from flexjoint.cli import main
from flexjoint.report.tuning import tuned_toml, write_tuning
from flexjoint.scenario_files import read_scenario_text


def test_gf_response_peaks_at_the_certified_norm(position: flexjoint.Scenario) -> None:
    """The sampled |GF(jω)| maximum agrees with SLICOT's ‖GF‖∞ (51): 0.7710 at the
    peak frequency; a 600-point grid resolves the peak to 1e-3."""
    cert = position.design.certificate
    omega = np.linspace(0.5, 2.0, 3001) * cert.gf_peak_frequency
    gains = gf_response(position.design, omega)
    assert np.max(gains) == pytest.approx(cert.gf_hinf, rel=1e-6)
    assert omega[np.argmax(gains)] == pytest.approx(cert.gf_peak_frequency, rel=1e-3)


def test_eid_loop_against_a_direct_solve(position: flexjoint.Scenario) -> None:
    """python-control's response of the loop equals C(jωI − A)⁻¹B solved directly
    with numpy, and the EID estimate cuts low-frequency δ by more than 100×."""
    loop = eid_loop(position.design)
    A, B, C = np.asarray(loop.A), np.asarray(loop.B), np.asarray(loop.C)
    omega = np.array([0.1, 1.0, 10.0])
    h = [(C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B))[0, 0] for w in omega]
    with_eid, without = disturbance_response(position.design, omega)
    np.testing.assert_allclose(with_eid, np.abs(h), rtol=1e-8)
    assert with_eid[0] < without[0] / 100


def test_loop_poles_are_feedback_poles_and_the_small_gain_loop(
    position: flexjoint.Scenario,
) -> None:
    """In (e, e − ê, x_f) the loop is block triangular: its poles are A + BK_f's and
    those of the estimation-error/filter loop that condition 2 certifies, all stable."""
    poles = closed_loop_poles(position.design)
    for p in position.design.certificate.feedback_poles:
        assert np.min(np.abs(poles - p)) < 1e-6 * max(1.0, abs(p))
    assert np.all(poles.real < 0.0)


def test_sensitivity_to_rho_crosses_the_small_gain_bound(position: flexjoint.Scenario) -> None:
    """Lowering ρ weakens the observer: ‖GF‖∞ rises past 1 (measured 1.04 at ρ = 1e3) and
    the loop loses stability; at the paper's ρ = 1e6 it is 0.771 as in (51)."""
    sweep = sensitivity(position.nominal, position.design.settings, "rho", np.array([1e3, 1e6]))
    assert sweep.gf_hinf[0] > 1.0 > sweep.gf_hinf[1]
    assert sweep.gf_hinf[1] == pytest.approx(0.7710, abs=1e-4)
    assert sweep.slowest_pole[0] > 0.0 > sweep.slowest_pole[1]


def test_analyze_cli_writes_figures(tmp_path: Path) -> None:
    from flexjoint.cli import main

    assert main(["analyze", "paper-position", "--out", str(tmp_path)]) == 0
    for name in ("gf.png", "poles.png", "disturbance.png", "sensitivity.png"):
        assert (tmp_path / name).stat().st_size > 0
    data = json.loads((tmp_path / "analysis.json").read_text())
    assert data["gf_hinf"] == pytest.approx(0.7710, abs=1e-4)


@pytest.fixture(scope="module")
def quick() -> flexjoint.Scenario:
    """The tracking preset over 4 s: a cheap tuning problem."""
    return dataclasses.replace(flexjoint.load_scenario("paper-tracking"), duration=4.0)


OPTIONS = TuneOptions(budget=40, seed=3, plants=2, after=2.0)


def test_tuner_is_deterministic_for_a_seed(quick: flexjoint.Scenario) -> None:
    first = tune(quick, OPTIONS)
    second = tune(quick, OPTIONS)
    assert first.history == second.history
    assert first.best.settings == second.best.settings
    other = tune(quick, dataclasses.replace(OPTIONS, seed=4))
    assert other.history != first.history


def test_tuned_design_is_better_certified_and_within_the_torque_limit(
    quick: flexjoint.Scenario,
) -> None:
    """Checked from outside the search: the design it returns is not the starting one
    and costs strictly less; its certificate, recomputed from the settings alone
    (EIDDesign.from_settings, no cache), holds with the tuner's margin; and re-run on
    the tuning plants through simulate_plant (the single-run engine, not the batch
    the search used) it needs no more peak torque than the starting design."""
    from flexjoint.sim.dispatch import simulate_plant

    result = tune(quick, OPTIONS)
    assert result.best.settings != result.paper.settings
    assert result.best.cost < result.paper.cost
    cert = flexjoint.EIDDesign.from_settings(quick.nominal, result.best.settings).certificate
    assert cert.observer_stable and cert.feedback_stable
    assert cert.gf_hinf <= OPTIONS.margin
    plants = tuning_plants(quick, OPTIONS.plants, OPTIONS.seed)
    tuned = tuned_scenario(quick, result.best.settings)  # with a step the tuned γ resolves
    for plant, limit in zip(plants, result.paper_peaks, strict=True):
        run = simulate_plant(tuned, plant)
        # the search measures peaks at its 5 ms nodes; the 1 ms output grid may see 1 % more
        assert run.ok and np.abs(run.tau).max() <= 1.01 * limit


def test_uncertified_candidates_are_refused(quick: flexjoint.Scenario) -> None:
    """ρ = 1e3 fails condition 2 (‖GF‖∞ 1.04 > 0.95): refused without simulating."""
    c = quick.controller
    weak = dataclasses.replace(c, observer=dataclasses.replace(c.observer, rho=1e3))  # type: ignore[type-var]
    ev = evaluate(quick, weak, tuning_plants(quick, 1, 0), OPTIONS, np.full(3, 100.0))
    assert ev.cost >= 1e3 and "GF" in ev.refused


def test_tuned_toml_is_a_complete_scenario(quick: flexjoint.Scenario, tmp_path: Path) -> None:
    result = tune(quick, OPTIONS)
    text, _ = read_scenario_text("paper-tracking")
    path = tmp_path / "tuned.toml"
    path.write_text(tuned_toml(text, quick, result.best.settings), encoding="utf-8")
    loaded = flexjoint.load_scenario(path)
    assert loaded.controller == result.best.settings
    assert loaded.uncertainty == quick.uncertainty
    assert flexjoint.simulate(dataclasses.replace(loaded, duration=1.0)).ok


def test_write_tuning_report(
    quick: flexjoint.Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import flexjoint.report.tuning as report

    monkeypatch.setattr(report, "CHECK_RUNS", 16)  # the 1000-plant check is for the CLI
    result = tune(quick, OPTIONS)
    text, _ = read_scenario_text("paper-tracking")
    data = write_tuning(quick, text, result, OPTIONS, tmp_path)
    assert set(data["designs"]) == {"paper", "tuned"}  # type: ignore[arg-type]
    assert "| ‖GF‖∞ | 1 |" in (tmp_path / "report.md").read_text()
    assert (tmp_path / "tuned.toml").exists()
    rows = [row[0] for row in check_report(tmp_path / "report.html")[0]]
    assert not any("settling" in row for row in rows)  # a moving reference
    assert "null" in (tmp_path / "tune.json").read_text()  # undefined metrics, never NaN


def test_equal_weights_cap_the_feedback_bandwidth(position: flexjoint.Scenario) -> None:
    """With Q2 = q2·I, as q2 grows three poles tend to the stable roots of
    1 − s² + s⁴ − s⁶ (the cheap-control limit: spectral factor of Σ|s^k|², k < 4);
    bandwidth ω scales that limit to ω · roots."""
    from flexjoint.design.error_system import ErrorSystem
    from flexjoint.design.gains import FeedbackWeights, feedback_gain

    system = ErrorSystem.from_nominal(position.nominal)
    roots = np.roots([-1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 1.0])
    limit = np.sort_complex(roots[roots.real < 0])
    for omega in (None, 3.0):
        Kf = feedback_gain(system, FeedbackWeights(q2=1e8, bandwidth=omega))
        poles = np.linalg.eigvals(system.A + system.B @ Kf)
        slow = np.sort_complex(poles[np.argsort(np.abs(poles))[:3]])
        np.testing.assert_allclose(slow, (omega or 1.0) * limit, rtol=0.02)
    same = feedback_gain(system, FeedbackWeights(q2=150.0, bandwidth=1.0))
    np.testing.assert_allclose(same, feedback_gain(system, FeedbackWeights(q2=150.0)), rtol=1e-12)


def test_tune_command_runs_to_a_tuned_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``flexjoint tune`` to success on the tracking preset over 4 s (one generation):
    the printed line states what the cost measures, in rad, with tune.json's numbers;
    tuned.toml is a scenario holding the tuned design; its cost, recomputed from that
    file with the single-run engine on the tuning plants, is the one printed (the
    search ran the batch engine: both are accurate to 1e-6 rad, against a cost of
    order 1e-2 rad); and the robustness check is what `flexjoint montecarlo` finds
    on tuned.toml with the same seed, draws and runs."""
    import flexjoint.report.tuning as report
    from flexjoint.sim.dispatch import simulate_plant

    monkeypatch.setattr(report, "CHECK_RUNS", 40)
    text, _ = read_scenario_text("paper-tracking")
    assert "\nduration = 20.0\n" in text
    source = tmp_path / "short.toml"
    source.write_text(text.replace("\nduration = 20.0\n", "\nduration = 4.0\n"), encoding="utf-8")
    out = tmp_path / "tuned"
    argv = ["tune", str(source), "--budget", "1", "--seed", "0", "--out", str(out)]
    assert main(argv) == 0
    line = capsys.readouterr().out.splitlines()[0]
    data = json.loads((out / "tune.json").read_text(encoding="utf-8"))
    paper, tuned = data["designs"]["paper"], data["designs"]["tuned"]
    assert (
        f"cost (mean max |e| after 3 s over 14 plants) {paper['cost']:.4g} rad (scenario's "
        f"design) -> {tuned['cost']:.4g} rad (tuned)"
    ) in line
    assert tuned["cost"] <= paper["cost"]
    scenario = flexjoint.load_scenario(out / "tuned.toml")
    c = scenario.controller
    assert (c.observer.rho, c.feedback.q2, c.gamma, c.lowpass.time_constant) == (  # type: ignore[union-attr]
        tuned["rho"], tuned["q2"], tuned["gamma"], tuned["time_constant"],
    )  # fmt: skip
    plants = tuning_plants(flexjoint.load_scenario(source), TuneOptions().plants, 0)
    errors = [simulate_plant(scenario, p).metrics(after=3.0).max_error_after for p in plants]
    assert float(np.mean(errors)) == pytest.approx(tuned["cost"], rel=1e-4)
    study = tmp_path / "mc"
    mc = ["montecarlo", str(out / "tuned.toml"), "--runs", "40", "--seed", "0", "--design",
          "lhs", "--chunk-size", "250", "--out", str(study)]  # fmt: skip
    assert main(mc) == 0
    summary = json.loads((study / "summary.json").read_text(encoding="utf-8"))
    assert summary["fraction_stable"] == tuned["box"]["fraction_stable"]
    assert summary["fraction_meeting_spec"] == tuned["box"]["fraction_meeting_spec"]


def test_tune_refuses_a_scenario_it_cannot_search_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """A PD scenario: the refusal is the only line (no note on the budget's rounding)."""
    text, _ = read_scenario_text("paper-position")
    head, _, _ = text.partition("[controller]")
    source = tmp_path / "pd.toml"
    source.write_text(head + '[controller]\ntype = "pd"\n', encoding="utf-8")
    assert main(["tune", str(source), "--budget", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "tuning needs an EID controller" in err


def _wide_position(duration: float = 8.0) -> flexjoint.Scenario:
    """position-4096 with its box widened to ±30 % (issue 31's study)."""
    from flexjoint.model.uncertainty import UncertaintySet

    scenario = flexjoint.load_scenario("position-4096")
    return dataclasses.replace(scenario, duration=duration,
                               uncertainty=UncertaintySet.relative(scenario.nominal, 0.3))


def test_robust_scoring_adds_the_corners_and_takes_the_worst() -> None:
    from flexjoint.design.robust_margin import robust_margin

    scenario = _wide_position()
    plain = tuning_plants(scenario, 4, 1)
    robust = tuning_plants(scenario, 4, 1, robust=True)
    assert len(robust) == len(plain) + 2**5
    assert robust[2:34] == scenario.uncertainty.plant_corners(scenario.nominal)
    options = TuneOptions(plants=4, seed=1, robust=True)
    peaks = np.full(len(robust), np.inf)
    # the scenario's own design has a corner whose sampled loop is unstable (its
    # robust margin says which): refused, naming it
    refused = evaluate(scenario, scenario.controller, robust, options, peaks)
    margin = robust_margin(scenario.design, scenario.loop_check, scenario.uncertainty)
    assert margin.corners > 1.0 and "unstable at the box corner" in refused.refused
    assert f"{margin.corners:.6g}" in refused.refused
    # inside the ±20 % box the same design passes, and its worst case bounds its mean
    inside = dataclasses.replace(scenario, uncertainty=flexjoint.load_scenario(
        "position-4096").uncertainty)
    plants = tuning_plants(inside, 4, 1, robust=True)
    worst = evaluate(inside, inside.controller, plants, options, np.full(len(plants), np.inf))
    mean = evaluate(inside, inside.controller, plants, dataclasses.replace(options, robust=False),
                    np.full(len(plants), np.inf))
    assert worst.feasible and worst.mean_settling >= mean.mean_settling
    assert 0 <= worst.worst_plant < len(plants)


def test_robust_tuning_refuses_what_it_cannot_score(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    text, _ = read_scenario_text("position-4096")
    head, _, tail = text.partition("[uncertainty]")
    _, _, rest = tail.partition("[specification]")
    source = tmp_path / "disturbances-only.toml"
    source.write_text(head + "[uncertainty]\ndisturbance_amplitude = 0.2\n\n[specification]"
                      + rest, encoding="utf-8")
    assert main(["tune", str(source), "--robust", "--budget", "40"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bounds none of m, L, I, J, K" in err
    assert main(["tune", "two-link-4096", "--robust", "--budget", "40"]) == 2
    assert "is an arm" in capsys.readouterr().err


def test_robust_tune_command_reports_the_worst_plant(tmp_path: Path) -> None:
    import tomllib

    import tomli_w

    text, _ = read_scenario_text("position-4096")
    data = tomllib.loads(text)
    data["duration"] = 8.0
    source = tmp_path / "short.toml"
    source.write_text(tomli_w.dumps(data), encoding="utf-8")
    out = tmp_path / "tuned"
    assert main(["tune", str(source), "--robust", "--budget", "40", "--seed", "1",
                 "--out", str(out)]) == 0
    report = json.loads((out / "tune.json").read_text(encoding="utf-8"))
    assert report["options"]["robust"] is True
    worst = report["designs"]["tuned"]["worst_plant"]
    box = flexjoint.load_scenario(str(source)).uncertainty
    for key in ("m", "L", "I", "J", "K"):  # a plant of the box
        low, high = getattr(box, key)
        assert low * (1 - 1e-12) <= worst[key] <= high * (1 + 1e-12)
    assert (out / "worst.png").stat().st_size > 0
    assert "worst plant" in (out / "report.md").read_text(encoding="utf-8")
