"""Continuous-time engine: accuracy against an independent solve, the paper's
claims about Fig. 4 and Fig. 5, tracker start, divergence handling."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

import flexjoint
from flexjoint import SolverOptions
from flexjoint.design import TrackerStart
from flexjoint.model.disturbance import Disturbances, Velocity, Viscous

UNIT_ROUNDOFF = np.finfo(float).eps / 2
"""u: the largest relative rounding error of one float64 operation."""


def test_position_matches_an_independent_tight_solve(
    position_run: flexjoint.SimulationResult, position_reference: tuple
) -> None:
    """Independent code (tests/independent_solver.py), DOP853 at rtol 1e-10.

    Agreement seen at the preset's 40 ms step: 1.5e-8 rad (q), 2.5e-7 rad (θ); the
    engines' accuracy bar is 1e-6 rad.
    """
    t, y = position_reference
    np.testing.assert_allclose(position_run.t, t, atol=1e-12)
    assert np.max(np.abs(position_run.q - y[0])) <= 1e-6
    assert np.max(np.abs(position_run.theta - y[1])) <= 1e-6


def test_tracking_matches_an_independent_tight_solve(
    tracking_run: flexjoint.SimulationResult, tracking_reference: tuple
) -> None:
    """Same on the first 3 s of the tracking preset (γ = 1000 makes the
    reference solve slow; the transient, where errors would show, is inside).
    Seen at the preset's 10 ms step: 5e-8 rad (q), 4.3e-7 rad (θ)."""
    t, y = tracking_reference
    n = t.size
    assert np.max(np.abs(tracking_run.q[:n] - y[0])) <= 1e-6
    assert np.max(np.abs(tracking_run.theta[:n] - y[1])) <= 1e-6
    assert np.max(np.abs(tracking_run.q_dot[:n] - y[2])) <= 1e-5


def test_position_reaches_pi_over_2_by_about_6_s(
    position: flexjoint.Scenario, position_run: flexjoint.SimulationResult
) -> None:
    """Section IV-A: 'reaches the desired position in approximately 6 s'."""
    m = position_run.metrics(band=0.02)
    assert position_run.ok
    assert 4.5 <= m.settling_time <= 6.5
    assert m.overshoot < 2.0
    assert abs(position_run.q[-1] - np.pi / 2) < 0.02 * np.pi / 2


def test_tracking_error_enters_a_small_neighbourhood_by_about_5_s(
    tracking_run: flexjoint.SimulationResult,
) -> None:
    """Section IV-B: 'follow the trajectory in approximately 5 s, and trajectory
    errors are converging to a small neighborhood of zero'. The initial error
    is 0.3 rad (53); after 5 s it stays below a quarter of that."""
    assert tracking_run.ok
    m = tracking_run.metrics(after=5.0)
    assert abs(tracking_run.error[0]) == pytest.approx(0.3)
    assert m.max_error_after < 0.075
    assert m.rms_error < 0.04


def test_tracker_start_sets_the_torque_peak(tracking: flexjoint.Scenario) -> None:
    """DESIGN notes: z(0) = [q(0), 0, 0, 0] peaks near 70 N·m; z(0) = 0 with
    q(0) = 0.2 makes the converter ask for about 1e6 N·m in the first 10 ms."""
    short = dataclasses.replace(tracking, duration=0.5)
    measured = flexjoint.simulate(short)
    zero = flexjoint.simulate(
        dataclasses.replace(
            short,
            controller=dataclasses.replace(tracking.controller, tracker_start=TrackerStart.ZERO),
        )
    )
    assert 60 < np.max(np.abs(measured.tau)) < 80
    peak = np.max(np.abs(zero.tau[zero.t <= 0.01]))
    assert 3e5 < peak < 3e6


def test_saturation_bounds_the_applied_torque(tracking: flexjoint.Scenario) -> None:
    run = flexjoint.simulate(dataclasses.replace(tracking, duration=2.0, torque_limit=30.0))
    assert np.max(np.abs(run.tau)) <= 30.0


def test_divergence_stops_with_a_reason_and_no_nan(position: flexjoint.Scenario) -> None:
    """A link 'damper' pumping 50 N·m·s/rad of energy in makes the loop unstable: the
    engine stops at once and returns only finite samples."""
    pump = Disturbances(link=Viscous(coefficient=50.0, velocity=Velocity.LINK))
    unstable = dataclasses.replace(position, disturbances=pump, duration=5.0)
    run = flexjoint.simulate(unstable)
    assert run.status is flexjoint.Status.DIVERGED
    assert run.failure_time is not None and 0 < run.failure_time < 5.0
    assert "diverged" in run.message
    assert np.all(np.isfinite(run.q)) and np.all(np.isfinite(run.tau))
    assert run.t.size < 5001


@pytest.mark.parametrize(
    ("name", "steps", "duration"),
    [("paper-position", (0.064, 0.032, 0.016), 5.0), ("paper-tracking", (0.02, 0.01, 0.005), 3.0)],
)
def test_step_size_convergence(
    request: pytest.FixtureRequest, name: str, steps: tuple, duration: float
) -> None:
    """Order 4 in the plant's time scale, far beyond the controller's fast modes
    (h·γ up to 20): each halving cuts the motor angle's error against the
    independent DOP853 solve by at least 8 (2⁴ = 16 ideal; measured 11-16), until
    the rounding floor. The tracker's z4 carries rounding of order u·γ³ (u the unit
    roundoff; γ⁴ multiplies z1 − q in (13)), which reaches θ through the torque:
    on paper-tracking (γ = 1000) the error stops at 1.04e-7 rad = 0.94 u·γ³ at both
    5 and 2.5 ms, where the reference itself is good to 1.4e-12 rad (DOP853 at rtol
    1e-10 against 1e-11). The floor allowed is 4 u·γ³ (1.2e-8 rad at γ = 300)."""
    _, y = request.getfixturevalue(name.split("-")[1] + "_reference")
    scenario = dataclasses.replace(flexjoint.load_scenario(name), duration=duration)
    floor = 4 * UNIT_ROUNDOFF * scenario.controller.gamma**3
    errors = []
    for h in steps:
        run = flexjoint.simulate(dataclasses.replace(scenario, solver=SolverOptions(step=h)))
        errors.append(float(np.max(np.abs(run.theta - y[1, : run.t.size]))))
    for coarse, finer in itertools.pairwise(errors):
        assert finer < coarse / 8 or finer < floor, errors


def test_same_scenario_same_result_bit_for_bit(position: flexjoint.Scenario) -> None:
    a = flexjoint.simulate(position)
    b = flexjoint.simulate(position)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau)


def _recorded_outputs(scenario: flexjoint.Scenario) -> dict:
    """Run ``scenario``, read its derived series, and keep what the output product and
    the torque loop were given: the steps' data, coefficients and active weights, and
    the torque loop's inputs. The functions are wrapped for this run only (restored as
    they were found); the product recorded is the one of every state and linear output
    (``split.dense``), which the run computes when its torque is first read."""
    from flexjoint.sim import continuous, kernel

    seen: dict = {}
    product, torques, split_of = (continuous.continuous_outputs, kernel.output_torques,
                                  continuous.kernel_split)  # fmt: skip

    def record_split(*args, **kwargs):  # type: ignore[no-untyped-def]
        split = split_of(*args, **kwargs)
        seen.update(active=split.active.copy(), dense=split.dense.copy())
        return split

    def record_product(steps_data, first, dense, up, down, out):  # type: ignore[no-untyped-def]
        out = product(steps_data, first, dense, up, down, out)
        if dense.shape == seen["dense"].shape:
            seen.update(steps=steps_data.copy(), up=up, down=down)
        return out

    def record_torques(law, out, n, feature, ref_out, drive_out, parts, tau):  # type: ignore[no-untyped-def]
        seen.update(samples=out.copy(), n=n,
                    torque_args=(law, n, feature, ref_out, drive_out, parts))  # fmt: skip
        torques(law, out, n, feature, ref_out, drive_out, parts, tau)

    continuous.continuous_outputs, kernel.output_torques = record_product, record_torques
    continuous.kernel_split = record_split
    try:
        seen["run"] = flexjoint.simulate(scenario)
        seen["run"].tau  # noqa: B018 - reading it runs the recorded product and loop
    finally:
        continuous.continuous_outputs, kernel.output_torques = product, torques
        continuous.kernel_split = split_of
    return seen


def _product_bound(seen: dict) -> np.ndarray:
    """Higham's bound on the rounding of each emitted sample of the output product,
    γ_k · (|steps| @ |coefficients|) with k the inner dimension (row 0 is copied)."""
    k = seen["steps"].shape[1]
    gamma_k = k * UNIT_ROUNDOFF / (1 - k * UNIT_ROUNDOFF)
    every = (np.abs(seen["steps"]) @ np.abs(seen["dense"])).reshape(-1, seen["samples"].shape[1])
    rows = every[seen["down"] - 1 :: seen["down"]][: seen["samples"].shape[0] - 1]
    return np.vstack([np.zeros(rows.shape[1]), gamma_k * rows])


def _torques(seen: dict, samples: np.ndarray) -> np.ndarray:
    from flexjoint.sim import kernel

    law, n, feature, ref_out, drive_out, parts = seen["torque_args"]
    tau = np.empty(samples.shape[0])
    kernel.output_torques(law, samples.copy(), n, feature, ref_out, drive_out, parts, tau)
    return tau


def _assert_same_output_within_rounding(a: dict, b: dict, k: int, b_rows: slice) -> None:
    """The first ``k`` samples of recording ``a`` equal rows ``b_rows`` of ``b`` to the
    rounding of their output products (:func:`_product_bound`, each), and so do their
    torques: the law's sensitivity to each sample column (central differences) times
    that bound, plus the law's own rounding, first order in u over about 40 operations."""
    sa, sb = a["samples"][:k], b["samples"][b_rows][:k]
    bound = _product_bound(a)[:k] + _product_bound(b)[b_rows][:k]
    assert np.all(np.abs(sa - sb) <= bound)
    h = 1e-6 * np.maximum(np.abs(sa), 1e-3)
    sensitivity = np.zeros_like(sa)
    for j in range(sa.shape[1]):
        up, down = sa.copy(), sa.copy()
        up[:, j] += h[:, j]
        down[:, j] -= h[:, j]
        sensitivity[:, j] = (_torques(a, up) - _torques(a, down)) / (2 * h[:, j])
    propagated = (np.abs(sensitivity) * bound).sum(axis=1)
    own_rounding = 40 * UNIT_ROUNDOFF * (np.abs(sensitivity) * np.abs(sa)).sum(axis=1)
    tau_a, tau_b = a["run"].tau[:k], b["run"].tau[b_rows][:k]
    assert np.all(np.abs(tau_a - tau_b) <= 1.01 * propagated + 2 * own_rounding)


def test_an_output_grid_off_the_sub_steps_samples_the_same_continuous_output(
    position: flexjoint.Scenario,
) -> None:
    """3 ms outputs on the preset's 40 ms step (40/3 a step: every third point of the
    1 ms grid) take the strided path. The steps are the same (the same compiled kernel
    on the same inputs: bit for bit); the samples then differ only by the rounding of
    the output product, whose shapes differ (the 3 ms grid runs on to 20.001 s, one
    step more), so BLAS may sum in another order: each is within Higham's bound
    γ_k·(|S|·|D|) of the exact product, and the torques follow."""
    fine = _recorded_outputs(position)
    coarse = _recorded_outputs(dataclasses.replace(position, output_step=3e-3))
    n_fine = fine["steps"].shape[0]
    np.testing.assert_array_equal(coarse["steps"][:n_fine], fine["steps"])
    k = fine["run"].t[::3].size  # the coarse grid runs on to 20.001 s
    assert coarse["run"].t.size == k + 1
    np.testing.assert_allclose(coarse["run"].t[:k], fine["run"].t[::3], rtol=0, atol=1e-12)
    _assert_same_output_within_rounding(coarse, fine, k, slice(None, None, 3))
    # the result's angles are those samples' columns, to the rounding of the products
    # (they come from the product's plant columns alone, computed before any is read)
    for run, column in ((coarse, 0), (fine, 1)):
        angle = (run["run"].q, run["run"].theta)[column]
        bound = 2 * _product_bound(run)[:, column]
        assert np.all(np.abs(angle - run["samples"][:, column]) <= bound)


def test_output_grid_is_1_ms_and_labelled(position_run: flexjoint.SimulationResult) -> None:
    assert np.allclose(np.diff(position_run.t), 1e-3)
    assert position_run.t[-1] == pytest.approx(20.0)
    frame = position_run.to_pandas()
    for column in (
        "t",
        "q",
        "theta",
        "q_dot",
        "theta_dot",
        "tau",
        "q_ref",
        "z1",
        "e_hat1",
        "delta_tilde",
    ):
        assert column in frame.columns
    assert len(frame) == position_run.t.size


def test_csv_round_trip(tmp_path, position_run: flexjoint.SimulationResult) -> None:
    path = position_run.to_csv(tmp_path / "run.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[:7] == ["t", "q", "theta", "q_dot", "theta_dot", "tau", "q_ref"]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 1], position_run.q, rtol=1e-9, atol=1e-12)


def test_delta_tilde_is_the_integral_of_the_innovation(position: flexjoint.Scenario) -> None:
    """DESIGN notes: with (19), (32) and (40), T δ̃' = B⁺K_l(y − ê), y = [q − q_d,
    z2 − q̇_d, z3 − q̈_d, z4 − q_d⁽³⁾]. Checked on random controller states."""
    controller = flexjoint.eid_controller(position.design)
    design = position.design
    rng = np.random.default_rng(7)
    for _ in range(20):
        state = rng.normal(size=controller.state_size)
        q = float(rng.normal())
        reference = rng.normal(size=5)
        z, e_hat = state[:4], state[4:8]
        y = np.array([q - reference[0], *(z[1:4] - reference[1:4])])
        v = (np.linalg.pinv(design.system.B) @ design.Kl @ (y - e_hat))[0]
        d_state = controller.derivative(state, np.array([q, 0.0, 0.0, 0.0]), 0.0, reference)
        cf = controller.linear.C[3, 8:]
        assert cf @ d_state[8:] == pytest.approx(v / 0.03, rel=1e-10, abs=1e-10)
        # and the observer is driven by û_e = K_f ê as (19) writes it
        expected = (
            design.system.A @ e_hat
            + design.system.B[:, 0] * (design.Kf @ e_hat)[0]
            + design.Kl @ (y - e_hat)
        )
        np.testing.assert_allclose(d_state[4:8], expected, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize(
    ("name", "tau_tol", "theta_dot_tol"),
    # tolerances: the preset's own step (40 ms, 10 ms) against a 2.5 ms run over 20 s
    # (measured 3.4e-4 / 3.4e-3 N·m, 8.9e-6 / 2.6e-5 rad/s, 1.5e-8 / 1.2e-7 rad), well
    # below what a plot or the peak-torque metric can show; the outputs between steps
    # come from the method's continuous extension
    [("paper-position", 1e-2, 1e-4), ("paper-tracking", 5e-2, 1e-4)],
)
def test_preset_step_resolves_torque_and_velocities(
    name: str, tau_tol: float, theta_dot_tol: float
) -> None:
    scenario = flexjoint.load_scenario(name)
    run = flexjoint.simulate(scenario)
    fine = flexjoint.simulate(
        dataclasses.replace(scenario, solver=flexjoint.SolverOptions(step=2.5e-3))
    )
    assert np.max(np.abs(run.tau - fine.tau)) < tau_tol
    assert np.max(np.abs(run.theta_dot - fine.theta_dot)) < theta_dot_tol
    assert np.max(np.abs(run.q - fine.q)) < 3e-7


def test_a_set_points_zero_derivatives_are_the_weights_skipped() -> None:
    from flexjoint.sim.assembly import scenario_controller
    from flexjoint.sim.common import reference_table
    from flexjoint.sim.exponential import WEIGHTS, reference_weights

    t = np.linspace(0.0, 20.0, 1001)
    zero = {}
    for preset in ("paper-position", "paper-tracking"):
        scenario = flexjoint.load_scenario(preset)
        controller, _ = scenario_controller(scenario)
        assert controller is not None
        table = reference_table(controller, scenario.reference, ("test", preset), t)
        np.testing.assert_array_equal(table.samples, scenario.reference.evaluate(t).T)
        zero[preset] = table.zero_signals
    assert [WEIGHTS[i] for i in reference_weights(zero["paper-position"])] == [
        "q_ref_d1", "q_ref_d2", "q_ref_d3", "q_ref_d4"
    ]  # fmt: skip
    assert zero["paper-tracking"] == ()


@pytest.mark.parametrize("preset", ["paper-position", "paper-tracking"])
def test_skipping_zero_weights_changes_no_sample(
    preset: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The skipped products are exact zeros (x + 0·w = x): the kernels' sums are the same
    bit for bit. The output product has fewer columns without them, so BLAS may sum in
    another order: the samples agree to its rounding (Higham's bound)."""
    import flexjoint.sim.batch as batch
    import flexjoint.sim.continuous as continuous
    from flexjoint.sim.dispatch import simulate_batch

    actives: list[int] = []
    split_of = continuous.kernel_split

    def recording(*args, **kwargs):  # type: ignore[no-untyped-def]
        split = split_of(*args, **kwargs)
        actives.append(split.active.size)
        return split

    monkeypatch.setattr(continuous, "kernel_split", recording)
    scenario = flexjoint.load_scenario(preset)
    skipped = _recorded_outputs(scenario)
    batch_skipped = simulate_batch(scenario, [scenario.nominal])
    monkeypatch.setattr(continuous, "reference_weights", lambda signals: ())
    monkeypatch.setattr(batch, "reference_weights", lambda signals: ())
    full = _recorded_outputs(scenario)
    batch_full = simulate_batch(scenario, [scenario.nominal])
    # the set point's run skips its three derivative columns of R that are not zero
    assert actives == ([3, 6] if preset == "paper-position" else [6, 6])
    # the step data [x, w1, w4, w5] at the active weights: the skipped ones are zeros
    n, m = full["n"], full["active"].size
    at = np.searchsorted(full["active"], skipped["active"])
    kept = np.concatenate([np.arange(n), *(n + block * m + at for block in range(3))])
    np.testing.assert_array_equal(skipped["steps"], full["steps"][:, kept])
    assert not np.any(np.delete(full["steps"], kept, axis=1))
    _assert_same_output_within_rounding(skipped, full, full["run"].t.size, slice(None))
    np.testing.assert_array_equal(batch_skipped.q, batch_full.q)
    np.testing.assert_array_equal(batch_skipped.tau, batch_full.tau)

