"""Each controller's own checks on the nominal plant: it reaches the set-point, and the
set-point is locally asymptotically stable (closed-loop eigenvalues, Lyapunov's
indirect method). Also the controller contract: position-only controllers ignore
the velocities, and every design rule reproduces its closed form."""

from __future__ import annotations

import dataclasses
from math import comb

import numpy as np
import pytest

import flexjoint
from flexjoint.analysis.compare import nominal_plant, run_one
from flexjoint.analysis.linearize import final_state_poles
from flexjoint.control.baselines import ESOSettings, PDSettings, eso_controller, pd_controller
from flexjoint.control.registry import CONTROLLER_NAMES, settings_for
from flexjoint.sim.assembly import controller_of


@pytest.fixture(scope="module")
def nominal() -> flexjoint.Scenario:
    """The position preset on its design model, run for 30 s so every loop settles."""
    return dataclasses.replace(
        nominal_plant(flexjoint.load_scenario("paper-position")), duration=30.0
    )


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_reaches_the_set_point_and_is_locally_stable(
    nominal: flexjoint.Scenario, name: str
) -> None:
    run = run_one(nominal, name)
    assert run.ok, run.message
    # 2 % band of the π/2 move, held to the end
    assert run.metrics().settling_time < 20.0
    assert abs(run.error[-1]) < 1e-4
    variant = dataclasses.replace(nominal, controller=settings_for(name, nominal.controller))
    poles = final_state_poles(run, variant.true_plant, controller_of(variant))
    # margin: the slowest loops (EID, FL) have poles near −0.7 rad/s; −0.05 leaves room
    # for the finite-difference Jacobian's error (~1e-6) and is far from 0
    assert poles.real.max() < -0.05, sorted(poles.real)[-3:]


@pytest.mark.parametrize("name", [n for n in CONTROLLER_NAMES if n != "fl-oracle"])
def test_position_only_controllers_ignore_velocities(name: str) -> None:
    scenario = flexjoint.load_scenario("paper-tracking")
    controller = controller_of(
        dataclasses.replace(scenario, controller=settings_for(name, scenario.controller))
    )
    assert not controller.measures_velocity
    rng = np.random.default_rng(11)
    state = rng.normal(size=controller.state_size)
    reference = rng.normal(size=5)
    still = np.array([0.3, 0.2, 0.0, 0.0])
    moving = np.array([0.3, 0.2, 4.0, -3.0])
    assert controller.torque(state, still, reference) == controller.torque(state, moving, reference)
    np.testing.assert_array_equal(
        controller.derivative(state, still, 1.5, reference),
        controller.derivative(state, moving, 1.5, reference),
    )


def test_oracle_measures_the_full_state() -> None:
    scenario = flexjoint.load_scenario("paper-position")
    controller = controller_of(
        dataclasses.replace(scenario, controller=settings_for("fl-oracle", scenario.controller))
    )
    assert controller.measures_velocity


def test_pd_holds_tomei_gravity_compensation_at_rest() -> None:
    """At a set-point q_d with θ = θ_d = q_d + mgL sin(q_d)/K and θ̇ = 0 the PD torque is
    mgL sin q_d (Tomei 1991), which with the spring balances gravity."""
    p = flexjoint.load_scenario("paper-position").nominal
    controller = pd_controller(p, PDSettings())
    q_d = 0.7
    theta_d = q_d + p.mgL * np.sin(q_d) / p.K
    reference = np.array([q_d, 0.0, 0.0, 0.0, 0.0])
    tau = controller.torque(np.array([theta_d]), np.array([q_d, theta_d, 0, 0]), reference)
    assert tau == pytest.approx(p.mgL * np.sin(q_d), rel=1e-12)


def test_eso_poles_follow_the_bandwidth_parametrisation() -> None:
    """Gao (2003): the ESO's error dynamics A − L e1ᵀ have all 5 poles at −ω_o, i.e. the
    characteristic polynomial is (s + ω_o)⁵ (coefficients C(5, i) ω_o^i)."""
    p = flexjoint.load_scenario("paper-position").nominal
    settings = ESOSettings(observer_bandwidth=30.0, controller_bandwidth=3.0)
    A = eso_controller(p, settings).linear.A
    expected = [comb(5, i) * 30.0**i for i in range(6)]
    np.testing.assert_allclose(np.poly(A), expected, rtol=1e-9)
