"""EID with the Kalman estimator (``estimator = "observer"``): design, certificate,
engines and the 4096-count presets."""

from __future__ import annotations

import dataclasses
import json
import math

import control
import numpy as np
import pytest
import scipy.linalg
from independent_observer import solve as independent_solve
from independent_solver import trajectory

import flexjoint
from flexjoint.cli import main
from flexjoint.design.kalman import ObserverModel
from flexjoint.design.observer_eid import ObserverEIDDesign, linearized_plant
from flexjoint.design.sampled_loop import sampled_loop
from flexjoint.sim.dispatch import simulate_batch

LSB = 2 * math.pi / 4096


@pytest.fixture(scope="module")
def position4096() -> flexjoint.Scenario:
    return flexjoint.load_scenario("position-4096")


@pytest.fixture(scope="module")
def tracking4096() -> flexjoint.Scenario:
    return flexjoint.load_scenario("tracking-4096")


@pytest.fixture(scope="module")
def tracking_observer() -> flexjoint.Scenario:
    return flexjoint.load_scenario("tracking-observer")


def _design(scenario: flexjoint.Scenario) -> ObserverEIDDesign:
    design = scenario.design
    assert isinstance(design, ObserverEIDDesign)
    return design


def test_kalman_gain_matches_an_independent_riccati_solution(
    position4096: flexjoint.Scenario,
) -> None:
    """The Kalman gain equals the stabilising Riccati solution reached independently:
    python-control's ``lqe`` (SLICOT) on the unscaled equation, refined by 8 Newton–
    Kleinman steps (Lyapunov solves, quadratic convergence). ``lqe`` alone is off by
    up to 38 % in the small cross terms (its residual is 1e-8 relative where R ~ 2e-10
    sits beside W ~ 1e2); the refined gain and flexjoint's scaled solve agree to
    about 1e-9, bound 1e-7 relative to the gain's largest entry per column."""
    design = _design(position4096)
    model = ObserverModel.from_nominal(position4096.nominal)
    k = position4096.controller.kalman  # type: ignore[union-attr]
    r = k.measurement_noise**2 * 1e-3
    Q = model.G @ np.diag([k.link_disturbance, k.motor_disturbance]) @ model.G.T
    L, _, _ = control.lqe(
        model.A, model.G, model.C, np.diag([k.link_disturbance, k.motor_disturbance]), r * np.eye(2)
    )
    L = np.asarray(L)
    for _ in range(8):
        P = scipy.linalg.solve_continuous_lyapunov(model.A - L @ model.C, -(Q + r * L @ L.T))
        L = P @ model.C.T / r
    scale = np.abs(L).max(axis=0)
    assert np.max(np.abs(design.L - L) / scale) < 1e-7
    assert np.all(design.estimator_poles.real < 0.0)


def test_controller_never_differentiates_a_reading(position4096: flexjoint.Scenario) -> None:
    """The readings reach the torque only through the Kalman filter: no feed-through,
    and from either angle to τ a strictly proper transfer whose gain falls at high
    frequency (the paper's tracker differentiates q three times: gain ∝ ω³)."""
    controller = flexjoint.digital_controller(position4096).controller
    linear = controller.linear
    assert controller.n_meas == 2 and controller.n_features == 1
    assert np.all(linear.D[:, : controller.n_inputs] == 0.0)
    A, B, C = linear.A, linear.B[:, :2], linear.C[:1]
    gains = [
        np.abs(C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B)).max()
        for w in (1e3, 1e4, 1e5)
    ]
    assert gains[0] > gains[1] > gains[2]
    assert gains[2] < 0.2 * gains[1]  # at least first-order roll-off


def test_sampled_certificate_matches_python_control_loop(position4096: flexjoint.Scenario) -> None:
    """Spectral radius of the one-step map equals the largest |pole| of the same loop
    built by python-control (``c2d`` zoh of plant and controller, a unit delay,
    ``feedback``), an independent construction, to 1e-9."""
    design = _design(position4096)
    angle = math.pi / 2
    Ts = 1e-3
    A_p, b_p = linearized_plant(position4096.nominal, angle)
    y_map = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [math.cos(angle), 0, 0, 0]])
    # the plant with the acting torque u passed on: outputs [q, θ, sin q (linearised), u]
    plant = control.ss(A_p, b_p[:, None], np.vstack([y_map, np.zeros(4)]), [[0], [0], [0], [1]])
    ctrl = design.linear_controller
    c_sys = control.ss(ctrl.A, np.column_stack([ctrl.B_y, ctrl.b_tau]), ctrl.c[None, :], 0)
    open_loop = control.series(control.c2d(plant, Ts, "zoh"), control.c2d(c_sys, Ts, "zoh"))
    delay = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], Ts)  # u = z⁻¹ τ_cmd
    loop = control.feedback(control.series(open_loop, delay), 1, sign=+1)
    reference = float(np.max(np.abs(control.poles(loop))))
    mine = sampled_loop((A_p, b_p), ctrl, angle, Ts, delay=True).spectral_radius
    assert abs(mine - reference) < 1e-9
    assert position4096.certificate.certified


def test_noise_gain_matches_simulated_linear_loop(position4096: flexjoint.Scenario) -> None:
    """The Lyapunov RMS torque equals the sample RMS of the same linear loop driven by
    seeded white reading errors (200 000 samples after a 20 000-sample burn-in;
    the loop's slowest mode ρ = 0.9965 correlates samples over ~300 steps, so the
    sample variance has a few % standard error: bound 10 %)."""
    design = _design(position4096)
    loop = sampled_loop(
        linearized_plant(position4096.nominal, math.pi / 2),
        design.linear_controller,
        math.pi / 2,
        1e-3,
        delay=True,
    )
    rng = np.random.default_rng(7)
    n = rng.standard_normal((220_000, 2))
    z = np.zeros(loop.A.shape[0])
    taus = np.empty(n.shape[0])
    for k in range(n.shape[0]):
        taus[k] = loop.c @ z + loop.d @ n[k]
        z = loop.A @ z + loop.B @ n[k]
    measured = float(np.sqrt(np.mean(taus[20_000:] ** 2)))
    assert measured == pytest.approx(loop.torque_rms(1.0), rel=0.10)
    # the certificate's gain against scipy's discrete Lyapunov solver: each reading
    # error uniform over one LSB (variance 1/12 LSB²), P = A P Aᵀ + B Bᵀ
    import scipy.linalg

    P = scipy.linalg.solve_discrete_lyapunov(loop.A, loop.B @ loop.B.T)
    variance = (loop.c @ P @ loop.c + loop.d @ loop.d) / 12.0
    # two solvers of one equation whose condition is about 1/(1 − ρ²) = 140 (ρ = 0.9965):
    # rounding of order 1e-14; bound 1e-9
    cert = position4096.certificate
    assert cert.noise_gain == pytest.approx(math.sqrt(variance), rel=1e-9)


def test_continuous_engine_matches_independent_closed_loop(
    tracking_observer: flexjoint.Scenario,
) -> None:
    """flexjoint's continuous engine against ``independent_observer`` (python-control
    gains refined by Newton–Kleinman, DOP853 at rtol 1e-10) on the tracking-observer
    preset for 6 s. Measured max |Δq| 8.5e-8 rad over the first 2 s at the automatic
    RK4 step (10 ms), 3e-11 rad at 1 ms; bound 1e-6 rad, the accuracy flexjoint
    promises. θ follows the fast motor-side modes (|s| ≈ 100 rad/s, h·λ = 1 at that
    step): measured 9.0e-6 rad, bound 2e-5 rad."""
    s = tracking_observer
    settings = s.controller
    design = _design(s)
    nominal = dataclasses.asdict(s.nominal)
    true = dataclasses.asdict(s.true_plant)
    k = settings.kalman  # type: ignore[union-attr]
    fb = settings.feedback  # type: ignore[union-attr]

    def disturbance(t: float, x: np.ndarray) -> tuple[float, float]:
        return 0.4 * x[2] + 0.2 * math.sin(t), 0.6 * x[3] + 0.1 * math.sin(2 * t)

    _, y = independent_solve(
        nominal,
        true,
        (k.measurement_noise, k.link_disturbance, k.motor_disturbance, k.sample_time),
        (fb.q2, fb.bandwidth),
        design.linearization_angle,
        settings.lowpass.time_constant,  # type: ignore[union-attr]
        trajectory,
        disturbance,
        np.array([0.2, 0.2, 0.0, 0.0]),
        6.0,
    )
    run = flexjoint.simulate(dataclasses.replace(s, duration=6.0))
    assert run.status is flexjoint.Status.OK
    assert np.max(np.abs(run.q - y[0])) < 1e-6
    assert np.max(np.abs(run.theta - y[1])) < 2e-5


def test_constant_disturbances_are_estimated_and_cancelled(
    position4096: flexjoint.Scenario,
) -> None:
    """On the nominal plant with constant ε1 = 0.5, ε2 = −0.3 N·m (ideal sensors,
    continuous), the estimate d̃ = d̃1 + d̃2 tends to ε1 + ε2 = 0.2 N·m and q to q_d
    exactly: the closed form of the equilibrium of (4) with the law of
    ``docs/estimation.md``. Bound 1e-6 after 20 s (slowest loop pole −3.4 rad/s)."""
    from flexjoint.model.disturbance import Constant, Disturbances, Sum
    from flexjoint.model.params import Perturbation

    s = dataclasses.replace(
        position4096,
        perturbation=Perturbation(),
        disturbances=Disturbances(link=Sum((Constant(0.5),)), motor=Sum((Constant(-0.3),))),
        digital=None,
        sensor=flexjoint.SensorModel(),
        torque_limit=math.inf,
        controller=dataclasses.replace(
            position4096.controller,
            kalman=dataclasses.replace(position4096.controller.kalman, sample_time=1e-3),  # type: ignore[union-attr]
        ),
    )
    run = flexjoint.simulate(s)
    assert run.status is flexjoint.Status.OK
    assert abs(run.delta_tilde[-1] - 0.2) < 1e-6
    assert abs(run.q[-1] - math.pi / 2) < 1e-6


def test_one_definition_runs_in_every_engine(position4096: flexjoint.Scenario) -> None:
    """The batch engine's row equals the single sampled-data run (same compiled
    loop: bit-for-bit, bound 1e-12 rad), and ``DigitalController.step`` fed the
    sampled run's readings returns its commands (same compiled update)."""
    s = dataclasses.replace(position4096, duration=3.0)
    run = flexjoint.simulate(s)
    batch = simulate_batch(s, [s.true_plant])
    rows = np.round(batch.t / (run.t[1] - run.t[0])).astype(int)
    assert rows.size > 10
    assert np.max(np.abs(batch.q[0] - run.q[rows])) < 1e-12
    ctrl = flexjoint.digital_controller(s)
    reads = run.extra["q_measured"], run.extra["theta_measured"]
    ctrl.reset(reads[0][0], reads[1][0])
    commands = np.array([ctrl.step(q, th) for q, th in zip(*reads, strict=True)])
    np.testing.assert_array_equal(commands, run.extra["tau_command"])


def test_position_4096_meets_the_specification(position4096: flexjoint.Scenario) -> None:
    """Targets of docs/estimation.md on the preset's own perturbed plant: 2 % settling ≤ 2.5 s,
    max |e| after 6 s ≤ 0.005 rad, torque std over the last 10 s ≤ 3 N·m, |τ| ≤ 50
    (measured 2.17 s, 0.0030 rad, 1.48 N·m)."""
    run = flexjoint.simulate(position4096)
    assert run.status is flexjoint.Status.OK
    e = np.abs(run.q - math.pi / 2)
    assert run.metrics().settling_time <= 2.5
    assert e[run.t >= 6.0].max() <= 0.005
    assert run.tau[run.t >= 10.0].std() <= 3.0
    assert np.abs(run.tau).max() <= 50.0


def test_tracking_presets_meet_their_targets(
    tracking4096: flexjoint.Scenario, tracking_observer: flexjoint.Scenario
) -> None:
    """tracking-4096: max |e| after 3 s ≤ 0.01 rad (measured 0.0029); tracking-observer
    (continuous, ideal sensors): ≤ 0.005 rad with peak |τ| ≤ 74 N·m (measured
    0.0035 rad, 71.3 N·m), against the paper design's 0.14 rad after 3 s."""
    for scenario, bound in ((tracking4096, 0.01), (tracking_observer, 0.005)):
        run = flexjoint.simulate(scenario)
        assert run.status is flexjoint.Status.OK
        e = np.abs(run.q - run.reference[0])
        assert e[run.t >= 3.0].max() <= bound
    assert np.abs(run.tau).max() <= 74.0


def test_uncertified_loop_is_refused(tracking4096: flexjoint.Scenario) -> None:
    """A slow feedback that relies on the gravity stiffness of the mean angle leaves
    the sampled loop unstable near q = π/2 along the reference: refused, naming why."""
    settings = tracking4096.controller
    slow = dataclasses.replace(
        settings,
        feedback=dataclasses.replace(settings.feedback, q2=3.0, bandwidth=5.0),  # type: ignore[union-attr]
    )
    s = dataclasses.replace(tracking4096, controller=slow)
    assert not s.certificate.certified
    run = flexjoint.simulate(s)
    assert run.status is flexjoint.Status.REFUSED
    assert "spectral radius" in run.message


def _write(tmp_path, text: str):  # type: ignore[no-untyped-def]
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    return path


BASE = """
name = "x"
[plant]
m = 2.0
L = 1.0
I = 0.5
J = 2.0
K = 10.0
[reference]
type = "setpoint"
value = 1.0
[controller]
type = "eid"
estimator = "observer"
sample_time = 0.001
[controller.feedback]
q2 = 30.0
bandwidth = 5.0
[controller.filter]
time_constant = 0.1
"""
KALMAN = """[controller.kalman]
measurement_noise = 4.4e-4
link_disturbance = 100.0
motor_disturbance = 50.0
"""


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (BASE, "'controller.kalman' is required"),
        (
            BASE + KALMAN.replace("link_disturbance = 100.0\n", ""),
            "controller.kalman.link_disturbance' is required",
        ),
        (
            BASE + KALMAN.replace("4.4e-4", "0.0"),
            "kalman.measurement_noise must be a finite number > 0",
        ),
        (
            BASE + KALMAN.replace("50.0", "-1.0"),
            "kalman.motor_disturbance must be a finite number > 0",
        ),
        (
            BASE.replace('estimator = "observer"', 'estimator = "kalman"') + KALMAN,
            "must be one of tracker, observer",
        ),
        (BASE.replace("sample_time = 0.001\n", "") + KALMAN, "controller.kalman.sample_time"),
        (BASE + KALMAN + "[controller.observer]\nrho = 1.0\n", "'controller.observer' is unknown"),
    ],
)
def test_bad_observer_settings_are_refused_naming_the_key(tmp_path, text: str, needle: str) -> None:  # type: ignore[no-untyped-def]
    path = _write(tmp_path, text)
    with pytest.raises(flexjoint.ScenarioError, match=None) as info:
        s = flexjoint.load_scenario(path)
        _ = s.design
    assert needle in str(info.value)


def test_design_command_prints_estimator_poles_and_noise_gain(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["design", "position-4096", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["estimator"] == "observer" and data["certified"] is True
    assert len(data["estimator_poles"]) == 7 and all(re < 0 for re, _ in data["estimator_poles"])
    assert data["loop_sampled"] and data["loop_margin"] < 1.0
    assert data["noise_rms_torque"] == pytest.approx(data["noise_gain"] * LSB)
    assert main(["design", "position-4096"]) == 0
    assert "noise gain" in capsys.readouterr().out


def test_compare_runs_every_controller_through_the_digital_loop(
    position4096: flexjoint.Scenario,
) -> None:
    """On a sampled scenario every controller reads the same encoders: the baselines
    run in the sampled-data engine (sample times on the result), and the velocity
    oracle is refused rather than silently run continuous."""
    from flexjoint.analysis.compare import compare

    short = dataclasses.replace(position4096, duration=2.0)
    runs = {(r.controller, r.plant): r for r in compare(short, ["eid", "pd", "fl-oracle"])}
    assert runs[("eid", "perturbed")].result.status is flexjoint.Status.OK
    assert runs[("pd", "perturbed")].result.sample_times is not None
    assert runs[("fl-oracle", "nominal")].result.status is flexjoint.Status.REFUSED


def test_tuner_searches_the_observer_weights(tmp_path, tracking4096: flexjoint.Scenario) -> None:  # type: ignore[no-untyped-def]
    """``flexjoint tune`` on an observer scenario: the same seed gives the same search,
    the reported best re-evaluates to its cost and is feasible, and ``tuned.toml``
    loads back as an observer design with the best candidate's weights."""
    from flexjoint.analysis.tuning import (
        OBSERVER_BOUNDS,
        TuneOptions,
        _peaks,
        evaluate,
        tune,
        tuning_plants,
    )
    from flexjoint.design.observer_eid import ObserverEIDSettings
    from flexjoint.report.tuning import tuned_toml
    from flexjoint.scenario_files import read_scenario_text

    short = dataclasses.replace(tracking4096, duration=6.0)
    options = TuneOptions(budget=2 * 8 * len(OBSERVER_BOUNDS), seed=3, plants=2)
    first = tune(short, options)
    again = tune(short, options)
    assert first.history == again.history
    plants = tuning_plants(short, options.plants, options.seed)
    peaks = _peaks(short, short.controller, plants, options)
    check = evaluate(short, first.best.settings, plants, options, peaks)
    assert check.feasible and check.cost == first.best.cost
    assert any(c != first.history[0] for c in first.history)  # candidates differ
    text, _ = read_scenario_text("tracking-4096")
    path = tmp_path / "tuned.toml"
    path.write_text(tuned_toml(text, short, first.best.settings), encoding="utf-8")
    tuned = flexjoint.load_scenario(path).controller
    assert isinstance(tuned, ObserverEIDSettings)
    assert tuned.kalman.link_disturbance == first.best.settings.kalman.link_disturbance  # type: ignore[union-attr]
    assert tuned.feedback.bandwidth == first.best.settings.feedback.bandwidth


def test_the_robust_preset_meets_its_targets_on_its_plant_and_box() -> None:
    """position-4096-robust against issue 31's targets on its own plant (overshoot
    ≤ 5 %, 2 % settling ≤ 2.5 s, max |e| after 6 s ≤ 0.005 rad, std τ over the last 10 s
    ≤ 3 N·m, |τ| ≤ 50 N·m), its sampled loop stable at every corner of its ±30 % box,
    and 100 Latin-hypercube plants of that box all stable and settled to 1 % by 6 s."""
    from flexjoint.analysis.montecarlo import Study, run_chunk
    from flexjoint.design.robust_margin import robust_margin
    from flexjoint.model.uncertainty import SamplingDesign

    scenario = flexjoint.load_scenario("position-4096-robust")
    run = flexjoint.simulate(scenario)
    m = run.metrics(after=6.0, band=0.02)
    assert m.overshoot <= 5.0 and m.settling_time <= 2.5 and m.max_error_after <= 0.005
    assert np.std(run.tau[run.t >= 10.0]) <= 3.0 and m.peak_torque <= 50.0
    margin = robust_margin(scenario.design, scenario.loop_check, scenario.uncertainty)
    assert margin.corners < 1.0 and margin.stable
    table, _ = run_chunk(Study(scenario, 100, seed=1, design=SamplingDesign.LHS, chunk_size=100), 0)
    assert table["stable"].all() and table["meets_spec"].all()


def test_the_robust_tracking_preset_on_its_plant_and_box() -> None:
    """tracking-4096-robust against issue 31's targets: max |e| after 3 s ≤ 0.005 rad on
    its own plant (measured 0.0019), and over 200 Latin-hypercube plants of its ±30 %
    box every run stable; the specification (max |e| after 5 s ≤ 0.01 rad) is met on
    92.3 % of 1,000 plants, short of the 99 % target (docs/estimation.md), so here at
    least 85 % of 200: 92.3 % less three standard errors of a 200-run fraction (1.9 %)."""
    from flexjoint.analysis.montecarlo import Study, run_chunk
    from flexjoint.model.uncertainty import SamplingDesign

    scenario = flexjoint.load_scenario("tracking-4096-robust")
    run = flexjoint.simulate(scenario)
    assert run.metrics(after=3.0).max_error_after <= 0.005
    table, _ = run_chunk(Study(scenario, 200, seed=1, design=SamplingDesign.LHS, chunk_size=200), 0)
    assert table["stable"].all()
    assert table["meets_spec"].mean() >= 0.85
