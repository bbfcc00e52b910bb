"""The design reproduces the numbers printed in (51) and (56).

Printed values are copied here from the paper (Section IV). The paper rounds
to 4 decimals but prints -11.7790 for -11.77907 (truncated), so poles are
compared to within one unit of the last printed digit, 1e-4.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import flexjoint
from flexjoint.design import ObserverWeighting, ObserverWeights
from flexjoint.design.certificate import gf_system, sort_poles

PRINTED = {
    # (51)
    "paper-position": dict(
        observer=[-9.1324 + 0.4278j, -9.1324 - 0.4278j, -9.1849 + 2.8473j, -9.1849 - 2.8473j],
        feedback=[-11.7790, -1.0688, -0.7171 + 0.6772j, -0.7171 - 0.6772j],
        gf=0.7708,
    ),
    # (56)
    "paper-tracking": dict(
        observer=[-6.4602 + 0.4277j, -6.4602 - 0.4277j, -6.5322 + 2.8335j, -6.5322 - 2.8335j],
        feedback=[-16.9964, -1.0321, -0.7126 + 0.6926j, -0.7126 - 0.6926j],
        gf=0.8729,
    ),
}


@pytest.mark.parametrize("name", sorted(PRINTED))
def test_printed_eigenvalues_are_reproduced(name: str) -> None:
    cert = flexjoint.load_scenario(name).design.certificate
    printed = PRINTED[name]
    np.testing.assert_allclose(
        cert.observer_poles, sort_poles(np.array(printed["observer"])), atol=1e-4, rtol=0
    )
    np.testing.assert_allclose(
        cert.feedback_poles, sort_poles(np.array(printed["feedback"])), atol=1e-4, rtol=0
    )


@pytest.mark.parametrize("name", sorted(PRINTED))
def test_gf_norm_matches_the_paper_and_is_certified(name: str) -> None:
    cert = flexjoint.load_scenario(name).design.certificate
    # measured 1.8e-4 (51) and 1.1e-4 (56) off the printed 4 digits; 5e-4 allows for the
    # paper's own computation of the norm, whose method it does not state
    assert abs(cert.gf_hinf - PRINTED[name]["gf"]) < 5e-4
    assert cert.certified and cert.observer_stable and cert.feedback_stable and cert.small_gain


@pytest.mark.parametrize("name", sorted(PRINTED))
def test_hinf_norm_agrees_with_a_dense_frequency_grid(name: str) -> None:
    """Cross-check of SLICOT AB13DD: the grid maximum is a lower bound within 1e-6."""
    design = flexjoint.load_scenario(name).design
    A, B, C, D = gf_system(design.system, design.Kl, design.settings.lowpass)
    w = np.linspace(0.0, 200.0, 400_001)
    resolvent = np.linalg.solve(1j * w[:, None, None] * np.eye(A.shape[0]) - A, B[None])
    gains = np.abs((C @ resolvent)[:, 0, 0] + D[0, 0])
    cert = design.certificate
    assert gains.max() <= cert.gf_hinf + 1e-9
    assert gains.max() == pytest.approx(cert.gf_hinf, abs=1e-6)
    assert w[gains.argmax()] == pytest.approx(cert.gf_peak_frequency, abs=1e-2)


@pytest.mark.parametrize("name", sorted(PRINTED))
def test_hinf_norm_is_certified_by_the_hamiltonian(name: str) -> None:
    """Boyd–Balakrishnan: γ > ‖G‖∞ iff H(γ) has no imaginary eigenvalue (D = 0 here)."""
    design = flexjoint.load_scenario(name).design
    A, B, C, D = gf_system(design.system, design.Kl, design.settings.lowpass)
    assert np.all(D == 0)
    norm = design.certificate.gf_hinf

    def imaginary_eigs(gamma: float) -> bool:
        H = np.block([[A, B @ B.T / gamma], [-C.T @ C / gamma, -A.T]])
        eigs = np.linalg.eigvals(H)
        return bool(np.any(np.abs(eigs.real) < 1e-7 * max(1.0, np.abs(eigs).max())))

    assert not imaginary_eigs(norm * (1 + 1e-6))
    assert imaginary_eigs(norm * (1 - 1e-4))


def test_gf_is_one_minus_the_observer_loop() -> None:
    """(45)-(46) realised as G = 1 − B⁺K_l(sI − A + K_lC)⁻¹B: check at a few s."""
    design = flexjoint.load_scenario("paper-position").design
    A, B, C = design.system.A, design.system.B, design.system.C
    Kl = design.Kl
    T = design.settings.lowpass.time_constant
    GA, GB, GC, GD = gf_system(design.system, Kl, design.settings.lowpass)
    for s in (0.3j, 2.0 + 5.0j, 40.0j):
        N = np.linalg.solve(s * np.eye(4) - (A - Kl @ C), B)
        literal = (np.linalg.pinv(B) @ (s * np.eye(4) - A) @ N)[0, 0] / (T * s + 1)
        realised = (GC @ np.linalg.solve(s * np.eye(GA.shape[0]) - GA, GB) + GD)[0, 0]
        assert realised == pytest.approx(literal, rel=1e-10)


def test_literal_observer_reading_is_much_faster() -> None:
    """DESIGN notes: (21)-(23) as typeset put the observer poles near -27386."""
    scenario = flexjoint.load_scenario("paper-position")
    literal = dataclasses.replace(
        scenario.controller,
        observer=ObserverWeights(rho=1e6, q1=3000.0, r1=1.0, weighting=ObserverWeighting.LITERAL),
    )
    design = flexjoint.EIDDesign.from_settings(scenario.nominal, literal)
    poles = design.certificate.observer_poles
    assert np.all(poles.real < -27000) and np.all(poles.real > -28000)


def test_error_system_is_controllable_and_observable(position: flexjoint.Scenario) -> None:
    system = position.design.system
    assert system.is_controllable() and system.is_observable()
    # Section III: the transfer function of (A, B, e1) is 1/(s^4 + s^2 K/J)
    K_over_J = position.nominal.K / position.nominal.J
    np.testing.assert_allclose(np.poly(system.A), [1, 0, K_over_J, 0, 0], atol=1e-12)


def test_uncertified_design_is_refused_unless_overridden(position: flexjoint.Scenario) -> None:
    # rho = 1 makes the observer slow: ||GF||inf > 1 (condition 2 fails)
    weak = dataclasses.replace(
        position.controller, observer=ObserverWeights(rho=1.0, weighting=ObserverWeighting.SWAPPED)
    )
    scenario = dataclasses.replace(position, controller=weak, duration=2.0)
    cert = scenario.design.certificate
    assert not cert.certified and cert.failures()
    refused = flexjoint.simulate(scenario)
    assert refused.status is flexjoint.Status.REFUSED and "condition" in refused.message
    assert refused.t.size == 0
    forced = flexjoint.simulate(scenario, allow_uncertified=True)
    assert forced.status is not flexjoint.Status.REFUSED and forced.t.size > 0
