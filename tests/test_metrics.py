"""Metrics against closed forms on synthetic signals."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flexjoint import SimulationResult, compute_metrics


def _result(t: np.ndarray, q: np.ndarray, q_ref: float, tau: np.ndarray) -> SimulationResult:
    reference = np.zeros((5, t.size))
    reference[0] = q_ref
    return SimulationResult(
        t=t,
        q=q,
        theta=q - 0.1,
        q_dot=np.gradient(q, t),
        theta_dot=np.gradient(q, t),
        tau=tau,
        reference=reference,
        controller_states=np.zeros((t.size, 0)),
        controller_labels=(),
        delta_tilde=np.zeros(t.size),
    )


def test_first_order_step_response() -> None:
    """q = 1 − e^{−t} towards 1: e = −e^{−t}. Closed forms: 2 % settling at ln 50,
    IAE → 1, ISE → 1/2, ITAE → 1, no overshoot."""
    t = np.linspace(0.0, 30.0, 300_001)
    run = _result(t, 1.0 - np.exp(-t), 1.0, 2.0 * np.cos(t))
    m = compute_metrics(run, after=5.0, band=0.02)
    assert m.settling_time == pytest.approx(math.log(50.0), abs=1e-4)
    assert m.overshoot == 0.0
    assert m.iae == pytest.approx(1.0, rel=1e-6)
    assert m.ise == pytest.approx(0.5, rel=1e-6)
    assert m.itae == pytest.approx(1.0, rel=1e-5)
    assert m.max_error_after == pytest.approx(math.exp(-5.0), rel=1e-6)
    assert m.peak_torque == pytest.approx(2.0)
    # mean of 4cos²t over [0, 30] is 2 + sin(60)/30
    assert m.rms_torque == pytest.approx(math.sqrt(2.0 + math.sin(60.0) / 30.0), rel=1e-6)
    assert m.peak_deflection == pytest.approx(0.1)


def test_overshoot_of_an_underdamped_response() -> None:
    """q = 1 − e^{−ζωt}(cos ω_d t + ...) has overshoot exp(−πζ/√(1−ζ²))."""
    zeta, wn = 0.3, 2.0
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.linspace(0.0, 20.0, 200_001)
    q = 1 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)
    )
    m = compute_metrics(_result(t, q, 1.0, np.zeros_like(t)))
    assert m.overshoot == pytest.approx(
        100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-6
    )


def test_never_settling_signal_reports_inf_and_json_null() -> None:
    t = np.linspace(0.0, 10.0, 1001)
    m = compute_metrics(_result(t, 0.5 * np.sin(t), 1.0, np.zeros_like(t)))
    assert m.settling_time == math.inf
    assert m.as_dict()["settling_time"] is None


def test_metrics_of_rows_equal_the_one_run_definition() -> None:
    """Rows computed together equal each row computed alone (metrics_from_series), on
    rows that settle, one that never does, one that does not move, and a shortened
    (diverged) one; equal to 1e-12 relative (only the order of the sums may differ).
    The definitions themselves are checked against closed forms above."""
    from flexjoint.analysis.metrics import metrics_from_series, metrics_of_rows

    t = np.linspace(0.0, 8.0, 801)
    target = np.full(t.size, 1.5)
    rng = np.random.default_rng(7)
    Q = np.stack(
        [
            1.5 * (1 - np.exp(-t * rate)) + 0.01 * np.sin(7 * t) * np.exp(-t)
            for rate in (0.5, 1.0, 2.0)
        ]
        + [1.5 + 0.1 * np.sin(t), np.full(t.size, 1.5), 1.5 * (1 - np.exp(-t))]
    )
    TH = Q + 0.01 * rng.standard_normal(Q.shape)
    TAU = rng.standard_normal(Q.shape)
    valid = np.full(Q.shape[0], t.size)
    valid[-1] = 300
    rows = metrics_of_rows(t, Q, TH, TAU, target, valid, after=5.0, band=0.02)
    for i, got in enumerate(rows):
        n = int(valid[i])
        want = metrics_from_series(t[:n], Q[i, :n], TH[i, :n], TAU[i, :n], target[:n], 5.0, 0.02)
        for field in dataclasses.fields(want):
            value = getattr(want, field.name)
            np.testing.assert_allclose(getattr(got, field.name), value, rtol=1e-12, atol=1e-15)


def test_metric_columns_hold_each_runs_metrics_and_nan_for_a_run_too_short() -> None:
    """The columns a study reads are the per-run Metrics, field by field and in run
    order, whether every run completed (the rows are read in place) or some did not;
    a run with fewer than two valid samples has NaN everywhere, as
    metrics_from_series gives it."""
    from flexjoint.analysis.metrics import (
        METRIC_FIELDS,
        metric_columns_of_rows,
        metrics_from_series,
    )

    t = np.linspace(0.0, 6.0, 601)
    target = np.full(t.size, 1.0)
    rng = np.random.default_rng(11)
    Q = np.stack([1.0 - np.exp(-t * rate) for rate in (0.7, 1.5, 3.0, 6.0)])
    TH = Q + 0.01 * rng.standard_normal(Q.shape)
    TAU = rng.standard_normal(Q.shape)
    for valid in (np.full(4, t.size), np.array([t.size, 1, 250, t.size])):
        columns = metric_columns_of_rows(t, Q, TH, TAU, target, valid, after=2.0, band=0.02)
        assert list(columns) == list(METRIC_FIELDS)
        for i in range(4):
            n = int(valid[i])
            want = metrics_from_series(t[:n], Q[i, :n], TH[i, :n], TAU[i, :n], target[:n], 2.0)
            for name in METRIC_FIELDS:
                got, value = columns[name][i], getattr(want, name)
                if n < 2:
                    assert math.isnan(got)
                else:
                    np.testing.assert_allclose(got, value, rtol=1e-12, atol=1e-15)
    assert columns["max_error_after"] is not columns["rms_error"]


def test_specification_met_by_applies_the_documented_rule_elementwise() -> None:
    """The vectorised check a study uses (and ``met``, built on it) against the rule as
    documented, written out here: every given limit holds, a value meets a limit when
    it is finite and at most the limit. Every combination of within, beyond, exactly
    at, NaN and infinite values, with and without limits."""
    import itertools

    from flexjoint.specification import Specification

    values = (0.5, 1.0, 1.5, math.nan, math.inf)
    triples = list(itertools.product(values, repeat=3))
    columns = [np.array(c) for c in zip(*triples, strict=True)]
    for spec in (
        Specification(1.0, 1.0, 1.0),
        Specification(settling_time=1.0),
        Specification(max_error_after=1.0, peak_torque=1.0),
        Specification(),
    ):
        limits = (spec.settling_time, spec.max_error_after, spec.peak_torque)
        rule = [
            all(
                lim is None or (math.isfinite(v) and v <= lim)
                for lim, v in zip(limits, triple, strict=True)
            )
            for triple in triples
        ]
        assert spec.met_by(*columns).tolist() == rule
        assert [spec.met(*triple) for triple in triples] == rule


def test_trapezoid_weights_integrate_as_scipy_does_on_an_uneven_grid() -> None:
    """The metrics' integrals are one product with trapezoid weights; the reference is
    scipy.integrate.trapezoid on rows over an uneven, increasing grid (to rounding)."""
    from scipy.integrate import trapezoid

    from flexjoint.analysis.metrics import _trapezoid_weights

    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(1e-3, 5e-2, 400))
    y = rng.normal(size=(7, t.size))
    np.testing.assert_allclose(y @ _trapezoid_weights(t), trapezoid(y, t, axis=1), rtol=1e-12)


def test_times_that_do_not_increase_are_refused_by_name() -> None:
    from flexjoint.analysis.metrics import metrics_from_series
    from flexjoint.errors import ParameterError

    t = np.array([0.0, 1.0, 1.0, 2.0])
    with pytest.raises(ParameterError, match="t must be a 1-D array of increasing times"):
        metrics_from_series(t, t, t, t, t)


def test_torque_noise_is_the_sample_rate_part_of_the_torque() -> None:
    """τ = 10 sin t + (±1 alternating at the 1 kHz sample rate): the 50-sample moving
    average cancels the alternation exactly (an even width) and passes the sine but for
    A(ωW)²/24 ≈ 1e-4 N·m and its half-sample offset (an even window is not centred),
    A·ω·Δt/2 = 5e-3 N·m in amplitude, 3.5e-3 RMS; the truncated window at the start
    touches 25 of 20,001 samples by at most 1/50 each. So the noise is 1 N·m to 1e-4,
    and the sine alone leaves less than 5e-3 N·m."""
    from flexjoint.analysis.metrics import torque_noise

    t = np.arange(20001) * 1e-3
    tau = 10.0 * np.sin(t) + np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)
    assert torque_noise(t, tau, 0.0) == pytest.approx(1.0, rel=1e-4)
    assert torque_noise(t, 10.0 * np.sin(t), 0.0) < 5e-3  # the task's torque is not noise
