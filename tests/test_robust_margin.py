"""The robustness certificate of a Kalman-estimator design over its uncertainty box.

Checked against the certificate itself (a box of one plant is the nominal's loop),
against the search's own claim (the worst found is at least the worst corner), and
against the nonlinear sampled-data engine: a box plant whose linearised loop has a
spectral radius above 1 drifts away in simulation, the box's worst plant below 1
settles."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import flexjoint
from flexjoint import cli
from flexjoint.design.robust_margin import robust_margin
from flexjoint.model.uncertainty import UncertaintySet
from flexjoint.sim.dispatch import simulate_plant


def test_a_box_of_one_plant_is_the_certificate() -> None:
    scenario = flexjoint.load_scenario("position-4096")
    p = scenario.nominal
    box = UncertaintySet(**{k: (getattr(p, k), getattr(p, k)) for k in ("m", "L", "I", "J", "K")})
    margin = robust_margin(scenario.design, scenario.loop_check, box)
    # the same loop on the same plant: equal to rounding (the plant rebuilt from m, L, …)
    assert margin.worst == pytest.approx(scenario.certificate.loop_margin, rel=1e-12)
    assert margin.corners == pytest.approx(margin.worst, rel=1e-12)


def test_the_margin_separates_plants_that_settle_from_plants_that_drift() -> None:
    scenario = dataclasses.replace(flexjoint.load_scenario("position-4096"), duration=20.0)
    inside = robust_margin(scenario.design, scenario.loop_check, scenario.uncertainty)
    assert inside.stable and inside.worst >= inside.corners
    wide = UncertaintySet.relative(scenario.nominal, 0.3)
    outside = robust_margin(scenario.design, scenario.loop_check, wide)
    assert not outside.stable and outside.worst >= outside.corners > 1.0
    settles = simulate_plant(scenario, scenario.uncertainty.plant(scenario.nominal,
                                                                  inside.worst_plant))
    drifts = simulate_plant(scenario, wide.plant(scenario.nominal, outside.worst_plant))
    error = {name: np.abs(run.q - np.pi / 2) for name, run in (("in", settles),
                                                                ("out", drifts))}
    late = settles.t >= 15.0
    assert np.max(error["in"][late]) < 0.02  # within the settling band of a π/2 move
    # the link runs away, ever further (measured: 15 rad by 10 s, 37 rad by 20 s)
    assert np.max(error["out"][late]) > 1.5 * np.max(error["out"][(drifts.t >= 5) &
                                                                (drifts.t < 10)]) > 1.0


def test_design_prints_and_writes_the_robust_margin(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["design", "position-4096", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    margin = data["robust_margin"]
    assert set(margin) >= {"corners", "corner", "worst", "worst_plant", "worst_angle", "stable"}
    assert margin["stable"] and margin["worst"] < 1.0
    assert cli.main(["design", "position-4096"]) == 0
    assert "robust margin       spectral radius" in capsys.readouterr().out
    assert cli.main(["design", "paper-position", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["robust_margin"] is None and "(45)-(47)" in data["robust_margin_reason"]
