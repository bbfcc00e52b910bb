"""Tuning an arm: per-joint weights in the file format, the search under the chains'
certificates and the coupled-loop check, and what ``flexjoint tune`` writes."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import tomli_w

import flexjoint
from flexjoint._io import parse_toml
from flexjoint.analysis.arm_tuning import evaluate_arm, tuning_arms
from flexjoint.analysis.tuning import TuneOptions, tune_evaluations
from flexjoint.arm_scenario_toml import arm_scenario_from_mapping
from flexjoint.cli import main
from flexjoint.errors import ScenarioError
from flexjoint.scenario_files import read_scenario_text


def _data(preset: str, duration: float) -> dict:
    data = copy.deepcopy(parse_toml(*read_scenario_text(preset)))
    data["duration"] = duration
    data.setdefault("metrics", {})["after"] = 1.0
    return data


def test_each_joint_may_set_its_own_weights() -> None:
    data = _data("two-link-4096", 3.0)
    data["controller"]["joints"] = [{"feedback": {"q2": 20.0}}, {"filter": {"time_constant": 0.01}}]
    scenario = arm_scenario_from_mapping(data, "test")
    first, second = scenario.controller
    assert first.feedback.q2 == 20.0 and first.feedback.bandwidth == 6.0  # merged, not replaced
    assert second.feedback.q2 == 10.0 and second.lowpass.time_constant == 0.01
    assert first.lowpass.time_constant == 0.005
    for joints, message in (
        ([{}], "one \\[\\[controller.joints\\]\\] table per joint \\(2\\)"),
        ([{"kalman": {}}, {}], "controller.joints\\[0\\].kalman' is not a per-joint key"),
    ):
        data["controller"]["joints"] = joints
        with pytest.raises(ScenarioError, match=message):
            arm_scenario_from_mapping(data, "test")


def test_tuning_an_arm_keeps_the_best_certified_design_and_writes_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """One generation on two-link-position over 4 s: the tuned design is certified, costs
    no more than the scenario's (the search starts from it), and tuned.toml holds it: the
    file's design, scored again on the same arms, has the reported cost to the bit."""
    path = tmp_path / "arm.toml"
    path.write_text(tomli_w.dumps(_data("two-link-position", 4.0)), encoding="utf-8")
    scenario = flexjoint.load_scenario(path)
    budget = tune_evaluations(scenario, 1)
    assert budget == 8 * 5 * 2  # population 8 per parameter, five per joint
    out = tmp_path / "tuned"
    assert main(["tune", str(path), "--budget", "1", "--seed", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    data = json.loads((out / "tune.json").read_text(encoding="utf-8"))
    tuned, own = data["designs"]["tuned"], data["designs"]["paper"]
    assert data["evaluations"] == budget and tuned["certified"]
    assert tuned["cost"] <= own["cost"]
    # a rest-to-rest move comes to rest: the cost is the settling time plus overshoot
    assert f"-> {tuned['cost']:.4g} s (tuned)" in printed
    written = flexjoint.load_scenario(out / "tuned.toml")
    options = TuneOptions(**data["options"])
    arms = tuning_arms(scenario, options.plants, options.seed)
    again, _ = evaluate_arm(scenario, written.controller, arms, options, None)
    assert again.cost == tuned["cost"]
    for name in ("report.md", "report.html", "tuning.png"):
        assert (out / name).stat().st_size > 0


def test_tune_refuses_an_arm_without_a_box(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    data = _data("two-link-position", 2.0)
    del data["uncertainty"]
    path = tmp_path / "arm.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    assert main(["tune", str(path), "--out", str(tmp_path / "t")]) == 2
    assert "no [uncertainty] box" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()
