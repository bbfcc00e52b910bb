"""Friction and the DC-motor drive in every engine.

The reference is an independent integration (scipy's DOP853 at rtol 1e-11, the
plant (4)-(5) written out here with friction and back-EMF) of the torques each run
held over its samples: the engine's plant between samples is then checked, whatever
its controller did. The engines' RK4 keeps ``h·ω ≤ 0.05`` on the fastest plant rate
(the spring, or Coulomb friction's slope ``level/(width·inertia)``): a local error of
about ``(h·ω)⁵/120 ≈ 3e-9`` of a swing per step, ~1e-6 rad over the 4,000 steps of
a 1 s run, which is the tolerance used.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import shutil
import subprocess
import tomllib
from importlib import resources
from typing import Any

import numpy as np
import pytest
import scipy.integrate

from flexjoint import load_scenario, simulate
from flexjoint.arm_scenario_toml import arm_scenario_from_mapping
from flexjoint.errors import ParameterError, ScenarioError
from flexjoint.model.actuator import DCMotor
from flexjoint.scenario_toml import scenario_from_mapping

FRICTION = {"b_link": 0.3, "b_motor": 0.2, "coulomb_link": 0.4, "coulomb_motor": 0.6,
            "width": 0.05}
# Quanser SRV02 (issue 29's figures): a = η_g η_m K_g k_t / R_m, b = a K_g k_m
QUANSER = {"resistance": 2.6, "torque_constant": 0.00767, "back_emf_constant": 0.00767,
           "gear_ratio": 70.0, "gear_efficiency": 0.9, "motor_efficiency": 0.69,
           "voltage_limit": 10.0}


def _preset(name: str) -> dict[str, Any]:
    text = resources.files("flexjoint.scenarios").joinpath(f"{name}.toml").read_text("utf-8")
    return tomllib.loads(text)


def _scenario(name: str = "position-4096", duration: float = 1.0, **tables: dict[str, Any]):
    data = _preset(name)
    data["duration"] = duration
    for key, table in tables.items():
        data[key] = {**data.get(key, {}), **table}
    return scenario_from_mapping(data, source=name)


def _replay(
    scenario, result, back_emf: float = 0.0, friction: dict[str, float] = FRICTION
) -> np.ndarray:
    """The true plant under the run's held torques, integrated independently."""
    p = scenario.true_plant
    mgL, I, J, K = p.m * p.g * p.L, p.I, p.J, p.K  # noqa: E741 - the paper's symbol
    f = friction
    t = result.t
    held = result.tau + back_emf * result.theta_dot  # the drive's torque, before its back-EMF

    def rate(time: float, x: np.ndarray, torque: float) -> list[float]:
        q, th, q1, th1 = x
        spring = K * (q - th)
        e1 = 0.2 * math.sin(time) - f["b_link"] * q1 - f["coulomb_link"] * math.tanh(q1 / 0.05)
        e2 = (0.1 * math.sin(2 * time) - f["b_motor"] * th1
              - f["coulomb_motor"] * math.tanh(th1 / 0.05))  # fmt: skip
        q2 = (e1 - spring - mgL * math.sin(q)) / J
        th2 = (spring + torque - back_emf * th1 + e2) / I
        return [q1, th1, q2, th2]

    x = np.array([result.q[0], result.theta[0], result.q_dot[0], result.theta_dot[0]])
    out = [x]
    for k in range(len(t) - 1):
        sol = scipy.integrate.solve_ivp(rate, (t[k], t[k + 1]), x, args=(held[k],),
                                        method="DOP853", rtol=1e-11, atol=1e-12)
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


def test_friction_in_the_digital_engine_matches_an_independent_integration() -> None:
    scenario = _scenario(friction=FRICTION)
    result = simulate(scenario)
    assert result.ok
    reference = _replay(scenario, result)
    np.testing.assert_allclose(result.q, reference[:, 0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.theta, reference[:, 1], rtol=0, atol=1e-6)
    # and the friction acts: without it the run differs by far more than the tolerance
    plain = simulate(_scenario())
    assert np.max(np.abs(plain.theta - result.theta)) > 1e-3


def test_one_plant_step_a_sample_without_coulomb_friction() -> None:
    # the spring criterion alone allows one RK4 step a sample (h = 1 ms, h·ω = 0.005): the
    # same 1e-6 rad bar against DOP853 (measured 3.5e-11 rad with viscous friction)
    from flexjoint.sim.sampled import COULOMB_SUBSTEPS, MIN_SUBSTEPS, has_coulomb

    scenario = _scenario()
    viscous = _scenario(friction={**FRICTION, "coulomb_link": 0.0, "coulomb_motor": 0.0})
    assert not has_coulomb([scenario.disturbances]) and not has_coulomb([viscous.disturbances])
    assert has_coulomb([_scenario(friction=FRICTION).disturbances])
    assert MIN_SUBSTEPS == 1 < COULOMB_SUBSTEPS
    result = simulate(viscous)
    assert result.ok
    no_coulomb = {**FRICTION, "coulomb_link": 0.0, "coulomb_motor": 0.0}
    reference = _replay(viscous, result, friction=no_coulomb)
    np.testing.assert_allclose(result.q, reference[:, 0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.theta, reference[:, 1], rtol=0, atol=1e-6)


def test_dc_motor_in_the_digital_engine_matches_an_independent_integration() -> None:
    motor = DCMotor(**{**QUANSER, "voltage_limit": 400.0, "gear_ratio": 700.0})
    scenario = _scenario(friction=FRICTION, actuator={"type": "dc-motor", **QUANSER,
                                                      "gear_ratio": 700.0, "voltage_limit": 400.0})
    assert scenario.actuator.motor == motor
    assert scenario.torque_limit == 50.0  # the file's own limit stays
    result = simulate(scenario)
    assert result.ok
    b = motor.back_emf_damping
    reference = _replay(scenario, result, back_emf=b)
    np.testing.assert_allclose(result.q, reference[:, 0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.theta, reference[:, 1], rtol=0, atol=1e-6)
    # the drive's torque never asks for more than the voltage limit gives
    assert np.all(np.abs(result.tau + b * result.theta_dot) <= motor.stall_torque * (1 + 1e-12))


@pytest.mark.parametrize("velocity_filter", [0.0, 0.002])
def test_the_digital_drive_holds_the_inverse_motor_model(velocity_filter: float) -> None:
    """The held drive torque is ``clip(τ_cmd + b·ω̂, ±a·V_max)``: ω̂ the motor readings'
    backward difference through the stated first-order low-pass, τ_cmd the command one
    sample late (the preset's computation delay); recomputed here from the run's own
    readings and commands."""
    actuator = {"type": "dc-motor", **QUANSER, "gear_ratio": 700.0, "voltage_limit": 60.0,
                "velocity_filter": velocity_filter}
    scenario = _scenario(friction=FRICTION, actuator=actuator)
    result = simulate(scenario)
    motor = scenario.actuator.motor
    b, Ts = motor.back_emf_damping, scenario.digital.sample_time
    theta_read, command = result.extra["theta_measured"], result.extra["tau_command"]
    alpha = Ts / (velocity_filter + Ts)
    omega, expected = 0.0, []
    for k in range(len(result.t)):
        if k:
            omega += alpha * ((theta_read[k] - theta_read[k - 1]) / Ts - omega)
        acting = command[k - 1] if k else 0.0
        expected.append(min(max(acting + b * omega, -motor.stall_torque), motor.stall_torque))
    held = result.tau + b * result.theta_dot
    # the held torque is rebuilt from τ − b·θ̇: equal to rounding of b·θ̇ (|bθ̇| ≲ 100 N·m)
    np.testing.assert_allclose(held, expected, rtol=0, atol=1e-12)
    assert np.any(np.abs(np.array(expected)) == motor.stall_torque)  # the limit acts


def test_dc_motor_constants_are_the_closed_form() -> None:
    motor = DCMotor(**QUANSER)
    a = 0.9 * 0.69 * 70 * 0.00767 / 2.6
    assert motor.torque_per_volt == pytest.approx(a, rel=1e-15)
    assert motor.back_emf_damping == pytest.approx(a * 70 * 0.00767, rel=1e-15)
    assert motor.stall_torque == pytest.approx(10 * a, rel=1e-15)
    assert motor.voltage(0.0, 0.0) == 0.0
    assert motor.voltage(1e9, 0.0) == 10.0


def test_continuous_engine_keeps_the_drive_within_its_voltage() -> None:
    """Continuous engine with a tight voltage limit: the applied torque is the command
    clipped to ``±a·V_max − b·θ̇`` (the drive knows θ̇ exactly there)."""
    data = _preset("paper-position")
    data["duration"] = 3.0
    data["controller"]["allow_uncertified"] = True
    data["actuator"] = {"type": "dc-motor", **QUANSER, "gear_ratio": 2000.0,
                        "voltage_limit": 24.0}
    data["friction"] = FRICTION
    scenario = scenario_from_mapping(data, source="paper-position")
    motor = scenario.actuator.motor
    assert motor is not None and scenario.torque_limit == pytest.approx(motor.stall_torque)
    result = simulate(scenario)
    assert result.ok
    drive = result.tau + motor.back_emf_damping * result.theta_dot
    assert np.max(np.abs(drive)) <= motor.stall_torque * (1 + 1e-9)
    assert np.max(np.abs(drive)) >= motor.stall_torque * (1 - 1e-9)  # it does saturate


def test_batch_rows_equal_single_runs_with_friction_and_motor() -> None:
    from flexjoint.sim.dispatch import simulate_batch, simulate_plant

    actuator = {"type": "dc-motor", **QUANSER, "gear_ratio": 700.0, "voltage_limit": 400.0}
    for name in ("position-4096", "paper-position"):
        scenario = _scenario(name, duration=1.0, friction=FRICTION, actuator=actuator)
        plants = [scenario.true_plant, dataclasses.replace(scenario.true_plant, K=11.5)]
        batch = simulate_batch(scenario, plants, record_step=scenario.output_step
                               if scenario.digital is None else 1e-3)
        for i, plant in enumerate(plants):
            single = simulate_plant(scenario, plant)
            rows = np.searchsorted(single.t, batch.t - 1e-9)
            np.testing.assert_allclose(batch.q[i], single.q[rows], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["paper-position", "position-4096"])
def test_no_coulomb_friction_compiles_none_and_computes_the_same(name, monkeypatch) -> None:
    """Without Coulomb terms the single-run kernels get ``None`` and compile no friction
    code; with the all-zero vector they branch past it. Both skip the same additions,
    so the samples agree to the bit."""
    from flexjoint.sim import common, continuous, sampled

    scenario = _scenario(name, duration=1.0, friction={"b_link": 0.3, "b_motor": 0.2})
    assert common.coulomb_or_none(scenario.disturbances) is None
    without = simulate(scenario)
    for module in (continuous, sampled):
        monkeypatch.setattr(module, "coulomb_or_none", lambda d: d.coulomb_vector())
    zeros = simulate(scenario)
    assert without.ok and zeros.ok
    for field in ("q", "theta", "tau"):
        np.testing.assert_array_equal(getattr(zeros, field), getattr(without, field))


@pytest.mark.parametrize("name", ["two-link-position", "two-link-4096"])
def test_an_arm_without_coulomb_friction_computes_the_same_as_with_zeros(
    name, monkeypatch
) -> None:
    """The arm kernels' ``None`` (no friction code) against the all-zero table (a branch
    per joint past it): the same samples, to the bit."""
    from flexjoint.sim import arm_kernel

    data = _preset(name)
    data["duration"] = 1.0
    scenario = arm_scenario_from_mapping(data, source=name)
    assert arm_kernel.coulomb_table(scenario.joint_disturbances) is None
    without = simulate(scenario)
    monkeypatch.setattr(arm_kernel, "coulomb_table",
                        lambda ds: np.array([d.coulomb_vector() for d in ds]))  # fmt: skip
    zeros = simulate(scenario)
    assert without.ok and zeros.ok
    for field in ("q", "theta", "tau"):
        np.testing.assert_array_equal(getattr(zeros, field), getattr(without, field))


def test_arm_engines_run_friction_and_a_dc_motor() -> None:
    """The arm's TOML reads [friction] and the drive for every joint, and its digital
    engine runs them: the run stays stable and differs from the frictionless one."""
    data = _preset("two-link-4096")
    data["duration"] = 1.0
    data["friction"] = FRICTION
    data["actuator"] = {**data.get("actuator", {}), "type": "dc-motor", **QUANSER,
                        "gear_ratio": 700.0, "voltage_limit": 400.0}
    scenario = arm_scenario_from_mapping(data, source="two-link-4096")
    assert scenario.actuator.motor is not None
    coulomb = scenario.disturbances[0].coulomb_vector()
    assert coulomb[1] == -0.6 and coulomb[3] == 1 / 0.05
    result = simulate(scenario)
    assert result.ok
    plain = simulate(dataclasses.replace(
        scenario, actuator=dataclasses.replace(scenario.actuator, motor=None),
        disturbances=load_scenario("two-link-4096").disturbances))
    assert np.max(np.abs(np.asarray(result.theta) - np.asarray(plain.theta))) > 1e-4


@pytest.mark.parametrize(
    ("table", "key", "message"),
    [
        ("friction", {"b_motor": -1.0}, "friction.b_motor must be a finite number >= 0"),
        ("friction", {"width": 0.0}, "friction.width must be a finite number > 0"),
        ("actuator", {"type": "stepper"}, "actuator.type' must be \"dc-motor\""),
        ("actuator", {"resistance": 2.0}, "needs 'actuator.type' = \"dc-motor\""),
        ("actuator", {"type": "dc-motor", "resistance": 2.0, "torque_constant": 0.1,
                      "back_emf_constant": 0.1, "gear_efficiency": 1.5},
         "actuator.gear_efficiency must lie in (0, 1]"),
    ],
)
def test_bad_friction_and_motor_tables_are_refused(table, key, message) -> None:
    with pytest.raises((ScenarioError, ParameterError), match=message.replace("(", r"\(")
                       .replace(")", r"\)").replace("]", r"\]").replace("[", r"\[")):
        _scenario(**{table: key})


def test_the_box_scales_friction() -> None:
    """``viscous_scale`` and ``coulomb_scale`` multiply every viscous term and Coulomb
    level of a drawn run's disturbances (the relative form centres them on 1)."""
    scenario = _scenario(friction=FRICTION, uncertainty={"viscous_scale": 0.5,
                                                         "coulomb_scale": 0.25})
    box = scenario.uncertainty
    assert box.viscous_scale == (0.5, 1.5) and box.coulomb_scale == (0.75, 1.25)
    drawn = box.disturbances(scenario.disturbances, {"viscous_scale": 1.5, "coulomb_scale": 0.8})
    base = scenario.disturbances
    np.testing.assert_allclose(drawn.velocity_matrix(), 1.5 * base.velocity_matrix(), rtol=1e-15)
    c, c0 = drawn.coulomb_vector(), base.coulomb_vector()
    np.testing.assert_allclose(c[:2], 0.8 * c0[:2], rtol=1e-15)
    np.testing.assert_array_equal(c[2:], c0[2:])


DRIVE_HARNESS = """
#include "flexjoint_drive.h"
void drive_run(const double *theta, const double *tau, long n, double *volts)
{
    fj_drive d;
    long k;
    fj_drive_reset(&d, theta[0]);
    for (k = 0; k < n; ++k) volts[k] = fj_drive_voltage(&d, tau[k], theta[k]);
}
"""


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_exported_drive_gives_the_voltage_the_engine_held(tmp_path) -> None:
    """``flexjoint_drive.h`` (C99, -Wall -Wextra -Werror) fed the run's kept motor
    readings and acting torques returns voltages whose ``a·V`` is the engine's held
    torque: the same operations, so equal to the rounding of ``a·(x/a)`` and of the
    rebuilt ``τ + b·θ̇`` (1e-12 of the stall torque)."""
    from flexjoint.export.c_export import export_c

    scenario = load_scenario("quanser-rotflex")
    export_c(scenario, tmp_path / "c")
    (tmp_path / "c" / "harness.c").write_text(DRIVE_HARNESS, encoding="utf-8")
    library = tmp_path / "c" / "drive.so"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-shared", "-fPIC",
                    "-I", str(tmp_path / "c"), str(tmp_path / "c" / "harness.c"),
                    "-o", str(library)], check=True, capture_output=True, text=True)
    lib = ctypes.CDLL(str(library))
    P = ctypes.POINTER(ctypes.c_double)
    lib.drive_run.argtypes = [P, P, ctypes.c_long, P]
    result = simulate(dataclasses.replace(scenario, duration=2.0))
    motor = scenario.actuator.motor
    theta = np.ascontiguousarray(result.extra["theta_measured"])
    command = result.extra["tau_command"]
    acting = np.ascontiguousarray(np.concatenate([[0.0], command[:-1]]))  # the delay
    volts = np.zeros(theta.size)
    lib.drive_run(theta.ctypes.data_as(P), acting.ctypes.data_as(P), theta.size,
                  volts.ctypes.data_as(P))
    held = result.tau + motor.back_emf_damping * result.theta_dot
    np.testing.assert_allclose(motor.torque_per_volt * volts, held, rtol=0,
                               atol=1e-12 * motor.stall_torque)
    assert np.max(np.abs(volts)) <= motor.voltage_limit


def test_an_arm_with_a_dc_motor_exports_its_drive(tmp_path) -> None:
    from flexjoint.export.c_export import export_digital_controller

    data = _preset("two-link-4096")
    data["actuator"] = {**data.get("actuator", {}), "type": "dc-motor", **QUANSER,
                        "gear_ratio": 700.0, "voltage_limit": 400.0}
    scenario = arm_scenario_from_mapping(data, source="two-link-4096")
    paths, _ = export_digital_controller(scenario, tmp_path / "c")
    assert {p.name for p in paths} >= {"flexjoint_drive.h", "DRIVE.md"}
    note = (tmp_path / "c" / "DRIVE.md").read_text(encoding="utf-8")
    assert "c.held[1][i]" in note and "d[FJ_JOINTS]" in note
    header = (tmp_path / "c" / "flexjoint_drive.h").read_text(encoding="utf-8")
    assert f"#define FJ_DRIVE_B {scenario.actuator.motor.back_emf_damping!r}" in header


def test_the_continuous_arm_keeps_each_drive_within_its_voltage() -> None:
    data = _preset("two-link-position")
    data["duration"] = 2.0
    # 12 V: a stall torque of 15.4 N·m, below the 19 N·m the move asks of joint 1
    data["actuator"] = {"type": "dc-motor", **QUANSER, "gear_ratio": 700.0,
                        "voltage_limit": 12.0}
    data["friction"] = FRICTION
    scenario = arm_scenario_from_mapping(data, source="two-link-position")
    motor = scenario.actuator.motor
    result = simulate(scenario, allow_uncertified=True)
    assert result.ok
    drive = np.asarray(result.tau) + motor.back_emf_damping * np.asarray(result.theta_dot)
    assert np.max(np.abs(drive)) <= motor.stall_torque * (1 + 1e-9)
    assert np.max(np.abs(drive)) >= motor.stall_torque * (1 - 1e-9)  # it does saturate
