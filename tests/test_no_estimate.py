"""EID without its estimate (``eid-no-estimate``) for every n: the observer-based state
feedback alone, the comparison the EID estimate is judged by."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import flexjoint
from flexjoint.analysis.montecarlo import Study, run_study
from flexjoint.cli import main
from flexjoint.control.arm_eid import arm_eid_controller
from flexjoint.design.arm_eid import ArmEIDDesign
from flexjoint.sim.arm import simulate_arm
from flexjoint.sim.assembly import without_estimate
from flexjoint.sim.dispatch import run_controller
from flexjoint.sim.parts import RunOptions


def test_the_link_leaves_out_what_the_one_link_arm_leaves_out() -> None:
    """The link's controller (δ̃'s column of u_e zeroed in its linear part) and the one-link
    arm's (:func:`~flexjoint.control.arm_base.drop_estimate` on the stacked chain) are
    two implementations of one law: on paper-position's perturbed link they agree to
    what the one-link arm agrees to the link with the estimate (tests/test_arm_control.py:
    1e-6 rad, the two engines' integration errors)."""
    link = flexjoint.load_scenario("paper-position")
    scenario = dataclasses.replace(link, solver=flexjoint.SolverOptions(step=5e-3))
    single = run_controller(scenario, without_estimate(scenario))
    design = ArmEIDDesign.from_settings(scenario.arm, (scenario.controller,))
    arm = simulate_arm(scenario.true_arm, arm_eid_controller(design, use_estimate=False),
                       scenario.references, scenario.joint_disturbances, scenario.initial_states,
                       RunOptions(scenario.duration, scenario.output_step))  # fmt: skip
    assert single.ok and arm.ok
    assert np.max(np.abs(arm.q[:, 0] - single.q)) < 1e-6
    with_estimate = flexjoint.simulate(scenario)
    assert np.max(np.abs(with_estimate.q - single.q)) > 0.1  # the estimate matters here


def test_compare_runs_it_on_a_link_and_refuses_it_on_the_kalman_estimator(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["compare", "paper-position", "--controllers", "eid,eid-no-estimate",
                 "--json"]) == 0  # fmt: skip
    data = json.loads(capsys.readouterr().out)
    assert data["eid-no-estimate"]["status"] == "ok"
    # the paper's claim for the estimate: the lumped disturbance is rejected (measured
    # max |e| after 5 s 0.071 rad with it, 1.56 rad without)
    assert data["eid-no-estimate"]["max_error_after"] > 5 * data["eid"]["max_error_after"]
    assert main(["compare", "position-4096", "--controllers", "eid,eid-no-estimate"]) == 0
    printed = capsys.readouterr().out
    assert "eid-no-estimate refused: eid-no-estimate leaves δ̃ out of the tracker design" in printed
    assert "with the Kalman estimator" in printed


def test_a_study_runs_it_on_the_same_draws() -> None:
    scenario = flexjoint.load_scenario("paper-position")
    own, _ = run_study(Study(scenario, 8, seed=3))
    without, _ = run_study(Study(scenario, 8, seed=3, controller="eid-no-estimate"))
    drawn = [c for c in own.columns if c.startswith("drawn_")]
    assert own[drawn].equals(without[drawn])
    assert (without["max_error_after"] > own["max_error_after"]).all()
    with pytest.raises(flexjoint.errors.ScenarioError, match="Kalman estimator"):
        Study(flexjoint.load_scenario("position-4096"), 8, controller="eid-no-estimate")
