"""The EID controller's structure: tracker (13), position-only interface."""

from __future__ import annotations

import numpy as np
import pytest

import flexjoint
from flexjoint.control import tracker_matrices


@pytest.mark.parametrize("gamma", [300.0, 1000.0])
def test_tracker_is_gamma4_over_s_plus_gamma_to_the_4(gamma: float) -> None:
    """(13): z1/q = γ⁴/(s + γ)⁴ and z_(k+1)/q = s^k z1/q, checked on the jω axis."""
    A, b = tracker_matrices(gamma)
    for w in (0.1, 3.0, gamma, 10 * gamma):
        s = 1j * w
        response = np.linalg.solve(s * np.eye(4) - A, b)
        expected = s ** np.arange(4) * gamma**4 / (s + gamma) ** 4
        np.testing.assert_allclose(response, expected, rtol=1e-10)
    np.testing.assert_allclose(np.linalg.eigvals(A), -gamma, rtol=1e-3)  # 4-fold: ~eps^(1/4)


def test_eid_controller_measures_q_only() -> None:
    """The EID linear part is driven by q alone (n_meas = 1); that its torque ignores the
    velocities is checked for every position-only controller in test_baselines.py."""
    controller = flexjoint.eid_controller(flexjoint.load_scenario("paper-position").design)
    assert controller.n_meas == 1 and not controller.measures_velocity
    assert controller.linear.inputs[:2] == ("q", "tau")
    assert not controller.b_tau.any()  # the observer is driven by û_e, as (19) writes it


def test_converter_inverts_the_nominal_model() -> None:
    """(11)/(15) with exact derivatives on the nominal plant yields (12):
    e1⁽⁴⁾ = −(K/J)ë1 + u_e. q⁽⁴⁾ comes from differentiating J q̈ = −K(q−θ) − mgL sin q
    twice by hand: J q⁽⁴⁾ = −K(q̈ − θ̈) − mgL(q̈ cos q − q̇² sin q)."""
    p = flexjoint.load_scenario("paper-position").nominal
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, th, qd, u_e, r2, r4 = rng.normal(size=6)
        qdd = (-p.K * (q - th) - p.mgL * np.sin(q)) / p.J
        tau = flexjoint.control.converter_torque(
            u_e, q, th, qd, qdd, r2, r4, p.I * p.J / p.K, p.K, p.I, p.mgL / p.J
        )
        theta_dd = (p.K * (q - th) + tau) / p.I
        q4 = (-p.K * (qdd - theta_dd) - p.mgL * (qdd * np.cos(q) - qd**2 * np.sin(q))) / p.J
        assert q4 - r4 == pytest.approx(-(p.K / p.J) * (qdd - r2) + u_e, rel=1e-9, abs=1e-9)
