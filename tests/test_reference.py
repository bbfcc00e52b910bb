"""Reference signals: closed forms checked against their defining equations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from independent_solver import trajectory

from flexjoint.reference import FilteredSinusoid, RestToRest, SetPoint, paper_trajectory

T = np.linspace(0.0, 20.0, 2001)


def test_paper_trajectory_satisfies_52_and_53() -> None:
    r = paper_trajectory().evaluate(T)
    assert r[0, 0] == pytest.approx(0.5) and r[1, 0] == pytest.approx(0.2)  # (53)
    np.testing.assert_allclose(r[2], 2 * np.sin(1.5 * T) - 0.5 * r[0] - 1.5 * r[1], atol=1e-12)
    # differentiating (52): q_d^(k+2) = 2 d^k sin(1.5t) - 0.5 q_d^(k) - 1.5 q_d^(k+1)
    for k in (1, 2):
        forcing = 2 * 1.5**k * np.sin(1.5 * T + k * np.pi / 2)
        np.testing.assert_allclose(r[k + 2], forcing - 0.5 * r[k] - 1.5 * r[k + 1], atol=1e-11)


def test_paper_trajectory_matches_the_hand_derived_closed_form() -> None:
    """tests/independent_solver.py solves (52) by undetermined coefficients."""
    r = paper_trajectory().evaluate(T)
    expected = np.stack([trajectory(t) for t in T], axis=1)
    np.testing.assert_allclose(r, expected, atol=1e-12)


def test_critically_damped_filter_uses_the_exact_exponential() -> None:
    """a1² = 4 a0 makes the modal basis defective; the fallback must still solve the ODE."""
    ref = FilteredSinusoid(a0=1.0, a1=2.0, amplitude=1.0, frequency=0.5, q0=0.3, q_dot0=-0.1)
    r = ref.evaluate(T)
    np.testing.assert_allclose(r[2], np.sin(0.5 * T) - r[0] - 2 * r[1], atol=1e-10)
    assert r[0, 0] == pytest.approx(0.3) and r[1, 0] == pytest.approx(-0.1)


def test_set_point_has_zero_derivatives() -> None:
    r = SetPoint(np.pi / 2).evaluate(T)
    assert np.all(r[0] == np.pi / 2) and np.all(r[1:] == 0.0)


@given(
    start=st.floats(-3, 3),
    end=st.floats(-3, 3),
    duration=st.floats(0.1, 10),
    t_start=st.floats(0, 5),
)
def test_rest_to_rest_boundary_conditions(
    start: float, end: float, duration: float, t_start: float
) -> None:
    ref = RestToRest(start, end, duration, t_start)
    r = ref.evaluate([t_start, t_start + duration])
    np.testing.assert_allclose(r[0], [start, end], atol=1e-12)
    np.testing.assert_allclose(r[1:], 0.0, atol=1e-9 * max(1.0, abs(end - start)) / duration**4)


def test_rest_to_rest_derivatives_integrate_back() -> None:
    """Each row is the derivative of the previous (trapezoid integration, h = 1e-4 s)."""
    ref = RestToRest(0.0, 1.2, 2.0, 0.5)
    t = np.linspace(0.0, 3.0, 30001)
    r = ref.evaluate(t)
    from scipy.integrate import cumulative_trapezoid

    for k in range(4):
        integral = r[k, 0] + cumulative_trapezoid(r[k + 1], t, initial=0.0)
        np.testing.assert_allclose(integral, r[k], atol=1e-6)
    assert np.max(np.abs(r[1])) == pytest.approx(ref.peak_velocity, rel=1e-6)


@pytest.mark.parametrize(
    ("a0", "a1", "w"),
    [(4.0, 0.4, 1.5), (0.5, 1.5, 1.5), (1.0, 2.0, 0.5), (100.0, 30.0, 3.0), (2.25, 0.0, 1.5)],
    ids=["complex roots", "paper", "repeated root", "stiff real roots", "resonance"],
)
def test_filtered_sinusoid_solves_its_ode_in_every_root_case(
    a0: float, a1: float, w: float
) -> None:
    ref = FilteredSinusoid(a0=a0, a1=a1, amplitude=1.3, frequency=w, q0=0.4, q_dot0=-0.2, phase=0.3)
    r = ref.evaluate(T)
    forcing = 1.3 * np.sin(w * T + 0.3)
    scale = max(1.0, float(np.max(np.abs(r))))
    np.testing.assert_allclose(r[2], forcing - a0 * r[0] - a1 * r[1], atol=1e-10 * scale)
    assert r[0, 0] == pytest.approx(0.4) and r[1, 0] == pytest.approx(-0.2)
    # the 4th derivative from the closed form equals the twice-differentiated ODE
    d2_forcing = -1.3 * w**2 * np.sin(w * T + 0.3)
    np.testing.assert_allclose(r[4], d2_forcing - a0 * r[2] - a1 * r[3], atol=1e-9 * scale)
