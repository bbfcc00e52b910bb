"""Sensors, actuators, anti-windup and the scenario keys of the digital loop."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flexjoint
from flexjoint import AntiWindup, DigitalSettings, SensorModel
from flexjoint.errors import ScenarioError
from flexjoint.model.sensors import READING_CORRUPT, READING_DROPPED
from flexjoint.reference import SetPoint

LIMIT = 50.0

readings = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e6]),
    st.floats(-3.0, 3.0),
)


@pytest.fixture(scope="module")
def limited_controller(position: flexjoint.Scenario) -> flexjoint.DigitalController:
    scenario = dataclasses.replace(position, torque_limit=LIMIT)
    return flexjoint.digital_controller(scenario, 1e-3)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(readings, readings), min_size=1, max_size=300))
def test_torque_is_finite_and_limited_whatever_the_readings(
    limited_controller: flexjoint.DigitalController, sequence: list[tuple[float, float]]
) -> None:
    ctrl = limited_controller
    ctrl.reset(0.0, 0.0)
    bad = 0
    for q, theta in sequence:
        tau = ctrl.step(q, theta)
        assert math.isfinite(tau) and abs(tau) <= LIMIT
        bad += not (abs(q) <= 1e3)
    assert ctrl.events["held_q"] == bad  # every replaced reading is counted


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(readings, readings), min_size=1, max_size=200))
def test_torque_is_finite_without_a_limit(
    position: flexjoint.Scenario, sequence: list[tuple[float, float]]
) -> None:
    ctrl = flexjoint.digital_controller(position, 1e-3)
    ctrl.reset(0.0, 0.0)
    for q, theta in sequence:
        assert math.isfinite(ctrl.step(q, theta))


def test_dropouts_and_corrupt_readings_are_held_and_counted(position: flexjoint.Scenario) -> None:
    sensor = SensorModel(dropout_probability=0.05, corrupt_probability=0.05, seed=3)
    scenario = dataclasses.replace(position, digital=DigitalSettings(1e-3), sensor=sensor)
    run = flexjoint.simulate(scenario)
    _, kind, corrupt = sensor.draws(20001)
    bad = (kind == READING_DROPPED) | (kind == READING_CORRUPT) & ~(np.abs(corrupt) <= 1e3)
    assert run.ok
    assert run.events["held_q"] == int(bad[:, 0].sum()) > 0
    assert run.events["held_theta"] == int(bad[:, 1].sum()) > 0
    assert np.all(np.isfinite(run.tau))
    # 10 % of readings lost costs little: settling 5.613 s against 5.614 s with none
    assert run.metrics().settling_time <= 6.0


def test_same_seed_same_run_other_seed_other_run(position: flexjoint.Scenario) -> None:
    def run(seed: int) -> np.ndarray:
        sensor = SensorModel(counts_per_revolution=2**14, noise_std=1e-4, seed=seed)
        scenario = dataclasses.replace(
            position, digital=DigitalSettings(1e-3), sensor=sensor, duration=2.0
        )
        return flexjoint.simulate(scenario).tau

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_quantisation_matches_the_sensor_model(position: flexjoint.Scenario) -> None:
    """The readings the compiled loop used are the Python model's on the same angles."""
    sensor = SensorModel(counts_per_revolution=4096, bias_q=1e-3, noise_std=2e-4, seed=5)
    scenario = dataclasses.replace(
        position, digital=DigitalSettings(1e-3), sensor=sensor, duration=1.0
    )
    run = flexjoint.simulate(scenario)
    expected = sensor.read(run.q, run.theta)
    np.testing.assert_array_equal(run.extra["q_measured"], expected[:, 0])
    np.testing.assert_array_equal(run.extra["theta_measured"], expected[:, 1])


def test_rate_limit_holds_between_samples(position: flexjoint.Scenario) -> None:
    scenario = dataclasses.replace(
        position,
        digital=DigitalSettings(1e-3),
        actuator=flexjoint.ActuatorDynamics(rate_limit=200.0),
        duration=3.0,
    )
    run = flexjoint.simulate(scenario)
    steps = np.abs(np.diff(run.extra["tau_command"]))
    assert np.max(steps) <= 200.0 * 1e-3 * (1 + 1e-12)
    assert run.events["limited"] > 0


def test_motor_lag_is_exact_first_order(position: flexjoint.Scenario) -> None:
    """Between samples τ_m follows the closed form τ_c + (τ_m − τ_c)e^{−Ts/T_m}."""
    lag = 0.02
    scenario = dataclasses.replace(
        position,
        digital=DigitalSettings(1e-3),
        actuator=flexjoint.ActuatorDynamics(time_constant=lag),
        duration=2.0,
    )
    run = flexjoint.simulate(scenario)
    command = run.extra["tau_command"]
    decay = math.exp(-1e-3 / lag)
    predicted = command[:-1] + (run.tau[:-1] - command[:-1]) * decay
    np.testing.assert_allclose(run.tau[1:], predicted, rtol=1e-12, atol=1e-12)


def test_delay_applies_the_previous_command(position: flexjoint.Scenario) -> None:
    scenario = dataclasses.replace(
        position, digital=DigitalSettings(1e-3, computation_delay=True), duration=1.0
    )
    run = flexjoint.simulate(scenario)
    assert run.tau[0] == 0.0
    np.testing.assert_array_equal(run.tau[1:], run.extra["tau_command"][:-1])


@pytest.mark.parametrize("rule", [AntiWindup.APPLIED_INPUT, AntiWindup.CONDITIONAL])
def test_anti_windup_keeps_the_estimate_bounded_under_sustained_saturation(
    position: flexjoint.Scenario, rule: AntiWindup
) -> None:
    """22 N·m cannot hold the link at π/2 (m̂ĝL̂ = 23.7 N·m on the perturbed plant):
    the saturation lasts. Without a rule δ̃ integrates the deficit (measured peak
    754 rad/s⁴); with either rule it stays near its unsaturated size (about 24)."""

    def peak(anti_windup: AntiWindup) -> float:
        scenario = dataclasses.replace(
            position, digital=DigitalSettings(1e-3, anti_windup=anti_windup), torque_limit=22.0
        )
        return float(np.max(np.abs(flexjoint.simulate(scenario).delta_tilde)))

    assert peak(AntiWindup.NONE) > 500.0
    assert peak(rule) < 60.0


def test_anti_windup_has_no_effect_without_saturation(position: flexjoint.Scenario) -> None:
    def tau(rule: AntiWindup) -> np.ndarray:
        scenario = dataclasses.replace(
            position,
            reference=SetPoint(1.0),
            digital=DigitalSettings(1e-3, anti_windup=rule),
            duration=3.0,
        )
        return flexjoint.simulate(scenario).tau

    np.testing.assert_array_equal(tau(AntiWindup.NONE), tau(AntiWindup.APPLIED_INPUT))
    np.testing.assert_array_equal(tau(AntiWindup.NONE), tau(AntiWindup.CONDITIONAL))


PRESET = Path(flexjoint.__file__).parent / "scenarios" / "paper-position.toml"


def _variant(tmp_path: Path, extra: str, controller_extra: str = "") -> Path:
    text = PRESET.read_text(encoding="utf-8")
    text = text.replace("[controller]           # (50)\n", "[controller]\n" + controller_extra)
    path = tmp_path / "variant.toml"
    path.write_text(text + "\n" + extra, encoding="utf-8")
    return path


def test_scenario_keys_of_the_digital_loop(tmp_path: Path) -> None:
    path = _variant(
        tmp_path,
        "[sensor]\ncounts_per_revolution = 65536\nseed = 4\n"
        "[actuator]\ntorque_limit = 50.0\nrate_limit = 5000.0\ntime_constant = 0.001\n",
        'sample_time = 0.001\ncomputation_delay = true\nanti_windup = "conditional"\n'
        'discretization = "foh"\n',
    )
    scenario = flexjoint.load_scenario(path)
    assert scenario.digital == DigitalSettings(
        1e-3,
        discretization=flexjoint.Discretization.FOH,
        computation_delay=True,
        anti_windup=AntiWindup.CONDITIONAL,
    )
    assert scenario.sensor.counts_per_revolution == 65536 and scenario.sensor.seed == 4
    assert scenario.actuator == flexjoint.ActuatorDynamics(rate_limit=5000.0, time_constant=1e-3)
    assert scenario.torque_limit == 50.0
    assert flexjoint.simulate(scenario).sample_times is not None


@pytest.mark.parametrize(
    ("extra", "controller_extra", "message"),
    [
        ("", "sample_time = -1.0\n", "controller.sample_time must be a finite number > 0"),
        ("", "sample_time = 0.5\n", r"controller.sample_time must lie in \(0, 0.1\]"),
        (
            "",
            'sample_time = 0.001\nanti_windup = "clamp"\n',
            "controller.anti_windup' must be one of",
        ),
        ("", "computation_delay = true\n", "needs 'controller.sample_time'"),
        (
            "[sensor]\ncounts_per_revolution = 2\n",
            "",
            "sensor.counts_per_revolution must be an integer >= 4",
        ),
        (
            "[sensor]\ndropout_probability = 1.5\n",
            "",
            r"sensor.dropout_probability must lie in \[0, 1\]",
        ),
        ("[sensor]\nresolution = 10\n", "", "allowed keys in \\[sensor\\]"),
        ("[actuator]\nrate_limit = 0.0\n", "", "actuator.rate_limit must be > 0"),
        (
            "[actuator]\ntime_constant = -1.0\n",
            "",
            "actuator.time_constant must be a finite number >= 0",
        ),
    ],
)
def test_bad_digital_keys_are_refused(
    tmp_path: Path, extra: str, controller_extra: str, message: str
) -> None:
    with pytest.raises(ScenarioError, match=message):
        flexjoint.load_scenario(_variant(tmp_path, extra, controller_extra))


def test_sensor_without_sample_time_is_refused_at_simulate(tmp_path: Path) -> None:
    scenario = flexjoint.load_scenario(
        _variant(tmp_path, "[sensor]\ncounts_per_revolution = 4096\n")
    )
    with pytest.raises(ScenarioError, match="sample_time"):
        flexjoint.simulate(scenario)


@pytest.mark.parametrize(
    "field, value",
    [
        ("counts_per_revolution", 4096),
        ("noise_std", 1e-9),
        ("bias_q", -1e-9),
        ("bias_theta", 1e-9),
        ("dropout_probability", 1e-9),
        ("corrupt_probability", 1e-9),
    ],
)
def test_a_sensor_is_ideal_only_with_every_imperfection_off(field: str, value: float) -> None:
    """Exact readings whatever the seed (it draws nothing then); any one imperfection,
    however small, makes the encoders a model the digital loop must run."""
    assert SensorModel().ideal and SensorModel(seed=7).ideal
    assert not SensorModel(**{field: value}).ideal
