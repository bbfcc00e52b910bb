"""fl and smc on the derivatives of EID's Kalman filter (``measurement = "kalman"``).

The reference is an independent closed loop written from the equations of
``flexjoint.control.baselines.kalman_derivatives`` and the converter (15): the plant
(4)-(5), the Kalman filter with the gain of ``independent_observer.gains``
(python-control's ``lqe``, refined), the flat chain from the estimate, the law and
the converter, integrated by scipy's DOP853 at rtol 1e-11. Only the LQR gain and the
sliding constants are read from the controller (the design is tested elsewhere).
The engine's local error is about ``(h·ω)⁵/120`` of a swing per step
(``test_friction_motor``); the filter's fastest rate ω ~ 300 rad/s is resolved by
the engine's step choice, and 1e-6 rad over the run is the tolerance.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
from independent_observer import gains
from scipy.integrate import solve_ivp

import flexjoint
from flexjoint.analysis.compare import nominal_plant
from flexjoint.control.baselines import FLMeasurement, FLSettings, SMCSettings
from flexjoint.control.loop_check import check_loop
from flexjoint.control.registry import settings_for
from flexjoint.design.kalman import KalmanWeights
from flexjoint.errors import ParameterError
from flexjoint.sim.assembly import controller_of

NOISE = (4.43e-4, 100.0, 50.0, 1e-3)  # σ (rad), link and motor intensities, Ts (s)
KALMAN = KalmanWeights(*NOISE)


def _scenario(settings: object, duration: float = 8.0) -> flexjoint.Scenario:
    """paper-position's task on its nominal plant at a 1 ms step: where sat's boundary
    layer is crossed the method's order drops (measured 2.8e-6 rad at compare's 5 ms,
    2.6e-9 rad at 1 ms), and 1 ms keeps that well inside the tolerance."""
    base = nominal_plant(flexjoint.load_scenario("paper-position"))
    variant = dataclasses.replace(base, controller=settings, duration=duration)
    return dataclasses.replace(variant, solver=flexjoint.SolverOptions(step=1e-3))


def _independent(scenario: flexjoint.Scenario, params: np.ndarray) -> tuple[np.ndarray, ...]:
    """q, θ at the run's output times from the loop of the module docstring."""
    p = scenario.nominal
    nominal = {"m": p.m, "L": p.L, "I": p.I, "J": p.J, "K": p.K, "g": p.g}
    L, _ = gains(nominal, NOISE, (1.0, 1.0), 0.0)
    I, J, K, mgl = p.I, p.J, p.K, p.mgL  # noqa: E741
    Kf, k, phi, c = params[4:8], params[10], params[11], params[12:16]
    qd = float(scenario.reference.evaluate(np.array([0.0]))[0, 0])

    def f(t: float, x: np.ndarray) -> np.ndarray:
        q, th, dq, dth = x[:4]
        qh, thh, dqh, dthh, d1, dd1, d2 = x[4:]
        z3 = (-K * (qh - thh) - mgl * math.sin(q) + d1) / J
        z4 = (-K * (dqh - dthh) - mgl * math.cos(qh) * dqh + dd1) / J
        e = np.array([qh - qd, dqh, z3, z4])
        u = Kf @ e - k * min(max((c @ e) / phi, -1.0), 1.0)
        xi = mgl / J * (dqh**2 * math.sin(q) - z3 * math.cos(q))
        tau = I * J / K * (u - xi) - K * (q - th)  # the converter (15) at rest in q_d
        innov = L @ (np.array([q, th]) - np.array([qh, thh]))
        filt = np.array([dqh, dthh, (-K * (qh - thh) - mgl * math.sin(q) + d1) / J,
                         (K * (qh - thh) + tau + d2) / I, dd1, 0.0, 0.0]) + innov  # fmt: skip
        plant = [dq, dth, (-K * (q - th) - mgl * math.sin(q)) / J, (K * (q - th) + tau) / I]
        return np.concatenate((plant, filt))

    s0 = scenario.initial_state
    start = np.array([s0.q, s0.theta, s0.q_dot, s0.theta_dot, s0.q, s0.theta, 0, 0, 0, 0, 0])
    t = np.arange(round(scenario.duration / scenario.output_step) + 1) * scenario.output_step
    sol = solve_ivp(f, (0.0, t[-1]), start, method="DOP853", rtol=1e-11, atol=1e-12, t_eval=t)
    assert sol.success, sol.message
    return sol.y[0], sol.y[1]


@pytest.mark.parametrize(
    "settings",
    [
        FLSettings(measurement=FLMeasurement.KALMAN, kalman=KALMAN),
        SMCSettings(measurement=FLMeasurement.KALMAN, kalman=KALMAN),
    ],
    ids=["fl", "smc"],
)
def test_the_kalman_derivative_loop_is_the_independent_one(settings: object) -> None:
    """The set-point π/2 from rest at 0 on the nominal plant, continuous loop."""
    scenario = _scenario(settings)
    run = flexjoint.simulate(scenario)
    q, theta = _independent(scenario, controller_of(scenario).law_params)
    np.testing.assert_allclose(run.q, q, rtol=0, atol=1e-6)
    np.testing.assert_allclose(run.theta, theta, rtol=0, atol=1e-6)
    assert abs(run.q[-1] - math.pi / 2) < 0.05  # it moves to the set-point (not a trivial run)


def test_the_loop_check_linearises_the_estimated_chain_where_it_runs() -> None:
    """The sampled loop's spectral radius at a short Ts tends to ``exp(Ts·max Re λ)`` of
    the continuous loop's linearisation at rest at π/2; λ from central differences of the
    independent loop's vector field (its slowest mode, −0.70 ± 0.56j here). The sampled
    loop differs from the continuous one by O(Ts·ω), ω ~ 300 rad/s the filter's fastest
    rate: 0.3 % at Ts = 1e-5 s, within the 2 % allowed."""
    settings = FLSettings(measurement=FLMeasurement.KALMAN, kalman=KALMAN)
    scenario = _scenario(settings)
    ctrl = flexjoint.digital_controller(scenario, 1e-5)
    radius = check_loop(ctrl, scenario.nominal, scenario.duration).spectral_radius
    rate = math.log(radius) / 1e-5
    assert rate == pytest.approx(_slowest_rate(scenario), rel=2e-2)


def _slowest_rate(scenario: flexjoint.Scenario) -> float:
    """max Re λ of the independent loop linearised at rest at q = π/2, 1/s."""
    p = scenario.nominal
    nominal = {"m": p.m, "L": p.L, "I": p.I, "J": p.J, "K": p.K, "g": p.g}
    L, _ = gains(nominal, NOISE, (1.0, 1.0), 0.0)
    params = controller_of(scenario).law_params
    Kf = params[4:8]
    I, J, K, mgl = p.I, p.J, p.K, p.mgL  # noqa: E741
    qd = math.pi / 2

    def f(x: np.ndarray) -> np.ndarray:
        q, th, dq, dth = x[:4]
        qh, thh, dqh, dthh, d1, dd1, d2 = x[4:]
        z3 = (-K * (qh - thh) - mgl * math.sin(q) + d1) / J
        z4 = (-K * (dqh - dthh) - mgl * math.cos(qh) * dqh + dd1) / J
        u = Kf @ np.array([qh - qd, dqh, z3, z4])
        tau = I * J / K * (u - mgl / J * (dqh**2 * math.sin(q) - z3 * math.cos(q))) - K * (q - th)
        innov = L @ (np.array([q, th]) - np.array([qh, thh]))
        filt = np.array([dqh, dthh, (-K * (qh - thh) - mgl * math.sin(q) + d1) / J,
                         (K * (qh - thh) + tau + d2) / I, dd1, 0.0, 0.0]) + innov  # fmt: skip
        plant = [dq, dth, (-K * (q - th) - mgl * math.sin(q)) / J, (K * (q - th) + tau) / I]
        return np.concatenate((plant, filt))

    th = qd + mgl / K
    x0 = np.array([qd, th, 0, 0, qd, th, 0, 0, 0, 0, 0])
    assert np.max(np.abs(f(x0))) < 1e-9  # an equilibrium
    jac = np.column_stack([(f(x0 + h) - f(x0 - h)) / 2e-6 for h in np.eye(11) * 1e-6])
    return float(np.max(np.linalg.eigvals(jac).real))


def test_on_an_encoder_preset_fl_and_smc_read_eids_filter() -> None:
    """Where the scenario's EID uses the Kalman estimator, compare's fl and smc use the
    same filter, and run on its digital loop rather than being refused."""
    scenario = flexjoint.load_scenario("position-4096")
    for name in ("fl", "smc"):
        settings = settings_for(name, scenario.controller)
        assert settings.measurement is FLMeasurement.KALMAN
        assert settings.kalman == scenario.controller.kalman
        variant = dataclasses.replace(scenario, controller=settings)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", flexjoint.FlexjointWarning)
            run = flexjoint.simulate(variant)
        assert run.status is flexjoint.Status.OK
    assert settings_for("fl", flexjoint.load_scenario("paper-position").controller).measurement \
        is FLMeasurement.TRACKER  # fmt: skip


def test_bad_kalman_derivative_settings_are_refused() -> None:
    with pytest.raises(ParameterError, match=r"controller\.kalman must be given"):
        FLSettings(measurement=FLMeasurement.KALMAN)
    with pytest.raises(ParameterError, match="measurement of smc must be one of tracker, kalman"):
        SMCSettings(measurement=FLMeasurement.ORACLE)
    untimed = dataclasses.replace(KALMAN, sample_time=None)
    continuous = _scenario(FLSettings(measurement=FLMeasurement.KALMAN, kalman=untimed))
    with pytest.raises(flexjoint.ScenarioError, match="period of the readings' noise"):
        flexjoint.simulate(continuous)


def test_an_arm_reads_the_tracker_and_says_so() -> None:
    from flexjoint.control.registry import entry_named

    arm = flexjoint.load_scenario("two-link-position").arm
    kalman = {"measurement": FLMeasurement.KALMAN, "kalman": KALMAN}
    for name, settings in (("fl", FLSettings(**kalman)), ("smc", SMCSettings(**kalman))):
        build = entry_named(name).build_arm
        assert build is not None
        with pytest.raises(flexjoint.ScenarioError, match=f"{name} on an arm reads each joint's"):
            build(arm, settings)
