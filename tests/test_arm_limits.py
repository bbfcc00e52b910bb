"""An arm's digital loop honours its scenario's limits as a single link's does: the rate
limit, the applied-input anti-windup rule and the one-sample delay, in ``step()``, the
compiled engine and the exported C."""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from test_arm_export import _readings, needs_cc, run_exported

import flexjoint
from flexjoint._io import parse_toml
from flexjoint.cli import main
from flexjoint.control.arm_digital import ArmDigitalController
from flexjoint.control.arm_eid import arm_eid_controller
from flexjoint.control.digital import AntiWindup
from flexjoint.design.arm_eid import ArmEIDDesign
from flexjoint.errors import ParameterError
from flexjoint.scenario_files import read_scenario_text
from flexjoint.sim.arm_sampled import simulate_arm_sampled
from flexjoint.sim.parts import RunOptions

FOH = flexjoint.Discretization.FOH
TS = 1e-3


def _one_link_pair(
    rule: AntiWindup, rate: float, delay: bool
) -> tuple[flexjoint.SimulationResult, flexjoint.SimulationResult]:
    """paper-position at 1 kHz under a 22 N·m limit (the perturbed link needs 23.7 N·m at
    rest: the saturation lasts), run by the single link's DigitalController and by the
    one-link arm's ArmDigitalController of the same EID chain."""
    link = flexjoint.load_scenario("paper-position")
    loop = flexjoint.DigitalSettings(TS, discretization=FOH, anti_windup=rule,
                                     computation_delay=delay)  # fmt: skip
    scenario = dataclasses.replace(link, digital=loop, torque_limit=22.0,
                                   actuator=dataclasses.replace(link.actuator, rate_limit=rate))
    single = flexjoint.simulate(scenario)
    design = ArmEIDDesign.from_settings(scenario.arm, (scenario.controller,))
    digital = ArmDigitalController(arm_eid_controller(design), scenario.references, TS, FOH,
                                   delay, 22.0, rate_limit=rate, anti_windup=rule)  # fmt: skip
    arm = simulate_arm_sampled(scenario.true_arm, digital, scenario.joint_disturbances,
                               scenario.initial_states, RunOptions(scenario.duration, TS))
    return single, arm


@pytest.mark.parametrize(
    ("rule", "rate", "delay"),
    [(AntiWindup.NONE, math.inf, False), (AntiWindup.APPLIED_INPUT, math.inf, False),
     (AntiWindup.APPLIED_INPUT, 500.0, True)],
)
def test_the_one_link_arm_limits_as_the_single_link_does(
    rule: AntiWindup, rate: float, delay: bool
) -> None:
    """The arm's deficit ``(diag(I/K) M(q))⁻¹ (τ_demanded − τ)`` is, for one link, the
    single link's ``(τ_demanded − τ)·K/(IJ)``, and its limiter the link's: the two
    implementations agree to what their plant integrators differ by (measured 5e-10 rad
    and 6e-9 N·m; the arm's RK4 sub-steps keep (hω)⁵ ≤ 3e-7 of the motion per step)."""
    single, arm = _one_link_pair(rule, rate, delay)
    assert single.ok and arm.ok and single.t.size == arm.t.size
    np.testing.assert_allclose(arm.q[:, 0], single.q, rtol=0.0, atol=1e-7)
    np.testing.assert_allclose(arm.tau[:, 0], single.tau, rtol=0.0, atol=1e-6)
    assert single.events["limited"] > 1000  # the limits act: the comparison means something
    if math.isfinite(rate):
        assert np.max(np.abs(np.diff(single.tau))) > 0.9 * rate * TS  # the rate limit acts


def test_the_rule_changes_a_saturated_run() -> None:
    # without the rule δ̃ integrates the deficit (the link's peak 758 rad/s⁴, 23 with it),
    # so the runs part by far more than the two implementations differ
    none, _ = _one_link_pair(AntiWindup.NONE, math.inf, False)
    applied, _ = _one_link_pair(AntiWindup.APPLIED_INPUT, math.inf, False)
    assert np.max(np.abs(none.q - applied.q)) > 1e-2


def test_an_arm_limits_the_rate_of_every_joint() -> None:
    scenario = flexjoint.load_scenario("two-link-position")
    rate = 200.0  # N·m/s: 0.2 N·m a sample, below the preset's 0.69
    loop = flexjoint.DigitalSettings(TS, discretization=None)
    limited = dataclasses.replace(scenario, digital=loop, duration=4.0,
                                  actuator=dataclasses.replace(scenario.actuator, rate_limit=rate))
    run = flexjoint.simulate(limited)
    assert run.ok
    steps = np.abs(np.diff(run.tau, axis=0))
    # command − last ≤ step exactly up to the rounding of last ± step (a few ulps of |τ|)
    bound = rate * TS + 8 * np.finfo(float).eps * np.max(np.abs(run.tau))
    assert np.max(steps) <= bound
    assert np.all(np.max(steps, axis=0) > 0.95 * rate * TS)  # both joints are limited


def test_a_one_link_arm_counts_its_replaced_readings() -> None:
    # the counters have rows of their own: one joint has no second column to count θ in
    scenario = flexjoint.load_scenario("paper-position")
    design = ArmEIDDesign.from_settings(scenario.arm, (scenario.controller,))
    digital = ArmDigitalController(arm_eid_controller(design), scenario.references, TS)
    digital.reset([0.0], [0.0])
    digital.step([0.0], [math.nan])
    digital.step([math.inf], [0.0])
    digital.step([math.nan], [math.nan])
    assert digital.events == {"held_q": 2, "held_theta": 2}
    assert digital.replaced_readings == 4


def test_the_conditional_rule_is_refused_on_an_arm_with_its_reason() -> None:
    scenario = flexjoint.load_scenario("two-link-position")
    with pytest.raises(ParameterError, match="mixes every joint's estimate"):
        ArmDigitalController(arm_eid_controller(scenario.arm_design), scenario.references, TS,
                             anti_windup=AntiWindup.CONDITIONAL)  # fmt: skip


def _limited_file(tmp_path: Path) -> Path:
    data = copy.deepcopy(parse_toml(*read_scenario_text("two-link-position")))
    data["controller"].update(sample_time=TS, computation_delay=True,
                              anti_windup="applied-input", allow_uncertified=True)
    data.setdefault("actuator", {}).update(torque_limit=15.0, rate_limit=200.0)
    path = tmp_path / "limited.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


@needs_cc
def test_the_exported_arm_limits_as_step_does(tmp_path: Path) -> None:
    """two-link-position at 1 kHz with a delay, a 15 N·m limit that joint 1's gravity load
    (18.6 N·m) saturates, a 200 N·m/s rate limit and the applied-input rule: the C
    torques are ``step``'s bit for bit over the 10 s of the loop's own readings with bad ones
    spliced in (the same IEEE operations in the same order, no contraction)."""
    path = _limited_file(tmp_path)
    scenario = flexjoint.load_scenario(path)
    run = flexjoint.simulate(scenario)
    assert run.ok
    digital = flexjoint.digital_controller(scenario, allow_uncertified=True)
    assert isinstance(digital, ArmDigitalController)
    assert digital.anti_windup is AntiWindup.APPLIED_INPUT and digital.rate_limit == 200.0
    q, theta = _readings(scenario, run)
    digital.reset(q[0], theta[0])
    python = np.array([digital.step(a, b) for a, b in zip(q, theta, strict=True)])
    assert np.any(np.abs(python) == 15.0)  # saturated: the deficit is not zero
    out = tmp_path / "c"
    assert main(["export", str(path), "--out", str(out)]) == 0
    np.testing.assert_array_equal(run_exported(out, q, theta), python)
