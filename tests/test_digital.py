"""The digital controller: exact discretisation, convergence to the continuous
loop, its real-time interface and the sampled-data engine's accuracy."""

from __future__ import annotations

import dataclasses
import tracemalloc

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flexjoint
from flexjoint import AntiWindup, DigitalSettings, Discretization
from flexjoint.errors import ParameterError


def _digital(scenario: flexjoint.Scenario, **settings: object) -> flexjoint.Scenario:
    return dataclasses.replace(scenario, digital=DigitalSettings(**settings))  # type: ignore[arg-type]


def _distance(a: flexjoint.SimulationResult, b: flexjoint.SimulationResult, every: float) -> float:
    """max |q_a − q_b| at the common instants ``k · every``."""
    t = np.arange(0.0, min(a.t[-1], b.t[-1]) + 1e-9, every)
    ia = np.round(t / (a.t[1] - a.t[0])).astype(int)
    ib = np.round(t / (b.t[1] - b.t[0])).astype(int)
    return float(np.max(np.abs(a.q[ia] - b.q[ib])))


@pytest.mark.parametrize("method", [Discretization.ZOH, Discretization.FOH])
def test_discrete_state_matches_continuous_solution_at_samples(
    position: flexjoint.Scenario, method: Discretization
) -> None:
    """Invariance: with each input as the method assumes it (q held for zoh,
    linear between samples for foh; torque held for both), the discrete state
    equals the continuous linear part's at every sample. Reference: scipy's
    Radau at rtol 1e-11 on the continuous matrices, sample by sample. Measured
    worst relative deviation 7.8e-10 (zoh), 6.8e-10 (foh); the 1e-7 bound leaves
    room for Radau's tolerance on states scaled up to γ³ = 2.7e7."""
    scenario = _digital(position, sample_time=2e-3, discretization=method)
    ctrl = flexjoint.digital_controller(scenario)
    c = ctrl.controller
    rng = np.random.default_rng(1)
    readings = 0.05 + 0.02 * rng.standard_normal(26)
    ctrl.reset(readings[0], 0.0)
    r = position.reference.evaluate(0.0)[:, 0]  # a set-point: constant
    x = ctrl.state
    worst = 0.0
    for k in range(25):
        tau = ctrl.step(readings[k], 0.0)
        q0, q1 = readings[k], readings[k + 1]

        def rhs(
            t: float, x: np.ndarray, q0: float = q0, q1: float = q1, tau: float = tau
        ) -> np.ndarray:
            q = q0 if method is Discretization.ZOH else q0 + (q1 - q0) * t / 2e-3
            return c.linear.A @ x + c.B_meas[:, 0] * q + c.b_tau * tau + c.B_ref @ r

        sol = solve_ivp(
            rhs, (0.0, 2e-3), x, method="Radau", rtol=1e-11, atol=1e-12 * (1 + np.abs(x))
        )
        x = sol.y[:, -1]
        got = ctrl.state_with(q1, 0.0)  # foh: the state at k+1 depends on reading k+1
        worst = max(worst, float(np.max(np.abs(got - x) / (1.0 + np.abs(x)))))
    assert worst < 1e-7


def test_digital_loop_converges_at_first_order(position: flexjoint.Scenario) -> None:
    """Held torque makes the sampled loop first-order in Ts: halving Ts halves
    the distance to the continuous loop (foh; measured ratios 2.20, 2.02)."""
    continuous = flexjoint.simulate(position)
    distances = [
        _distance(
            flexjoint.simulate(
                _digital(position, sample_time=Ts, discretization=Discretization.FOH)
            ),
            continuous,
            4e-3,
        )
        for Ts in (2e-3, 1e-3, 5e-4)
    ]
    ratios = np.array(distances[:-1]) / np.array(distances[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.4)), ratios


@pytest.mark.parametrize(
    ("preset", "method", "bound"),
    [
        # measured: 7.1e-3 (zoh: a half-sample lag on q inside a γ = 300 loop),
        # 1.2e-4 (foh), 1.1e-4 (tustin); tracking at γ·Ts = 1: zoh diverges, tustin 2.1e-4
        ("paper-position", Discretization.ZOH, 1e-2),
        ("paper-position", Discretization.FOH, 2e-4),
        ("paper-position", Discretization.TUSTIN, 2e-4),
        ("paper-tracking", Discretization.TUSTIN, 4e-4),
    ],
)
def test_distance_to_continuous_loop_at_1_ms(
    preset: str, method: Discretization, bound: float
) -> None:
    """Regression bounds on the measured distances (docs/digital.md), about 1.5× each."""
    scenario = flexjoint.load_scenario(preset)
    digital = flexjoint.simulate(_digital(scenario, sample_time=1e-3, discretization=method))
    assert digital.ok
    assert _distance(digital, flexjoint.simulate(scenario), 1e-3) < bound


def test_zoh_of_the_tracking_preset_at_1_ms_is_refused_naming_what_works(
    tracking: flexjoint.Scenario,
) -> None:
    """γ·Ts = 1 with a held q is past the stability limit. The controller is refused
    when it is built: the linearised sampled loop has spectral radius 1.0062 at every
    point along the reference (``flexjoint.control.loop_check``), and the message
    names foh and tustin, whose loops work. Forced with allow_uncertified, the run
    diverges with a clear status, not NaNs. Without a discretisation in the scenario,
    ``digital_controller(tracking, 1e-3)`` picks foh; the position preset keeps zoh."""
    scenario = _digital(tracking, sample_time=1e-3)
    with pytest.raises(flexjoint.DesignError, match="discretization = 'foh'"):
        flexjoint.digital_controller(scenario)
    refused = flexjoint.simulate(scenario)
    assert refused.status is flexjoint.Status.REFUSED and "tustin" in refused.message
    with pytest.warns(flexjoint.errors.FlexjointWarning, match="locally unstable at 100%"):
        run = flexjoint.simulate(scenario, allow_uncertified=True)
    assert run.status is flexjoint.Status.DIVERGED
    assert "diverged before t =" in run.message
    assert np.all(np.isfinite(run.q))
    chosen = flexjoint.digital_controller(tracking, 1e-3).settings.discretization
    assert chosen is Discretization.FOH
    position = flexjoint.load_scenario("paper-position")
    kept = flexjoint.digital_controller(position, 1e-3).settings.discretization
    assert kept is Discretization.ZOH


def test_position_meets_spec_with_a_16_bit_encoder_delay_and_50_nm(
    position: flexjoint.Scenario,
) -> None:
    """The deployment case of docs/digital.md: 2^16 counts, one-sample delay, |τ| ≤ 50 N·m,
    Ts = 1 ms on the perturbed plant: within 2 % of π/2 by 6 s (measured 5.67 s)."""
    scenario = dataclasses.replace(
        _digital(position, sample_time=1e-3, computation_delay=True),
        torque_limit=50.0,
        sensor=flexjoint.SensorModel(counts_per_revolution=2**16),
    )
    run = flexjoint.simulate(scenario)
    metrics = run.metrics()
    assert run.ok and metrics.settling_time <= 6.0
    assert np.max(np.abs(run.tau)) <= 50.0


def _allocates(compiled: object) -> bool:
    """Whether any compiled signature of ``compiled`` calls NRT's allocator in its body
    (``np.empty`` and friends); argument adaptors of the Python wrapper are not counted.

    A dispatcher loaded from numba's disk cache has no IR to show (numba returns a
    placeholder), so it is compiled afresh, uncached, for the same signatures."""
    import numba

    fresh = numba.njit(error_model="numpy")(compiled.py_func)  # type: ignore[attr-defined]
    for sig in compiled.signatures:  # type: ignore[attr-defined]
        fresh.compile(sig)
    found = False
    for sig in fresh.signatures:
        ir = fresh.inspect_llvm(sig)
        assert "define" in ir, "no LLVM IR to inspect"  # the check must be able to fail
        found = found or "NRT_MemInfo_alloc" in ir
    return found


def test_step_allocates_nothing_per_call(position: flexjoint.Scenario) -> None:
    """The compiled step has no allocation in its code (read from its LLVM IR, which
    tracemalloc cannot see), and what the Python wrapper keeps after one table refill
    and after three (3·TABLE_BLOCK calls) is the same: nothing piles up per call."""
    import numba

    from flexjoint.control import digital_step
    from flexjoint.control.digital import TABLE_BLOCK

    @numba.njit
    def allocating(n: int) -> float:  # the check's own control: it must be seen
        return float(np.empty(n).sum())

    allocating(2)
    assert _allocates(allocating)
    ctrl = flexjoint.digital_controller(position, 1e-3)
    ctrl.reset(0.0, 0.0)
    ctrl.step(0.0, 0.0)
    assert not _allocates(digital_step.digital_step)

    def kept(calls: int) -> int:
        """Bytes allocated during ``calls`` steps and still alive after them."""
        tracemalloc.start()
        for k in range(calls):
            ctrl.step(1e-4 * (k % 100), 0.0)
        current, _ = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return current

    one, three = kept(TABLE_BLOCK + 10), kept(3 * TABLE_BLOCK + 10)
    assert one > 0  # the refill's new table is seen: the measurement works
    assert abs(three - one) < 4096  # bytes: the table is replaced, not added to


def test_step_k_is_sample_time_k_ts(tracking: flexjoint.Scenario) -> None:
    """The reference seen at call k is q_d(k·Ts), also past a table refill."""
    ctrl = flexjoint.digital_controller(
        _digital(tracking, sample_time=1e-3, discretization=Discretization.TUSTIN)
    )
    ctrl.reset(0.2, 0.2)
    for _ in range(5000):
        ctrl.step(0.2, 0.2)
    assert ctrl.sample_index == 5000
    start = ctrl.table_start
    row = 4999 - start
    np.testing.assert_allclose(
        ctrl.tables[2][row], tracking.reference.evaluate(4.999)[:, 0], rtol=1e-12
    )


def test_inspectable_state(position: flexjoint.Scenario) -> None:
    ctrl = flexjoint.digital_controller(position, 1e-3)
    ctrl.reset(0.3, 0.1)
    assert ctrl.signal("z1") == pytest.approx(0.3)  # tracker starts on the reading
    ctrl.step(0.3, 0.1)
    assert ctrl.labels[:4] == ("z1", "z2", "z3", "z4")
    assert np.isfinite(ctrl.estimate)
    assert ctrl.outputs[3] == pytest.approx(ctrl.estimate)


def test_velocity_reading_controller_has_no_digital_form(position: flexjoint.Scenario) -> None:
    from flexjoint.control.registry import settings_for

    oracle = dataclasses.replace(position,
                                 controller=settings_for("fl-oracle", position.controller))
    with pytest.raises(ParameterError, match="reads velocities"):
        flexjoint.digital_controller(oracle, 1e-3)


def test_tustin_refuses_held_inputs(position: flexjoint.Scenario) -> None:
    scenario = _digital(
        position,
        sample_time=1e-3,
        discretization=Discretization.TUSTIN,
        anti_windup=AntiWindup.APPLIED_INPUT,
    )
    with pytest.raises(ParameterError, match="tustin"):
        flexjoint.digital_controller(scenario)


@pytest.mark.parametrize("name", ["pd", "eso", "smc", "fl"])
def test_baselines_run_as_digital_loops(position: flexjoint.Scenario, name: str) -> None:
    """Each position-only baseline at 1 ms (foh) reaches π/2 on the nominal model
    (as its continuous form does in test_baselines.py), within 2 %. With zoh,
    fl and smc diverge even at 0.1-0.2 ms: see docs/digital.md."""
    from flexjoint.analysis.compare import nominal_plant
    from flexjoint.control.registry import settings_for

    nominal = nominal_plant(position)
    scenario = dataclasses.replace(
        nominal,
        controller=settings_for(name, nominal.controller),
        duration=30.0,
        digital=DigitalSettings(1e-3, discretization=Discretization.FOH),
    )
    run = flexjoint.simulate(scenario)
    assert run.ok
    assert abs(run.error[-1]) < 0.02 * np.pi / 2


def test_reference_input_refuses_what_it_cannot_use() -> None:
    """``step_reference`` takes q_d and four derivatives; ``set_target`` needs a reset
    first and a finite angle; both name what is wrong."""
    from flexjoint.errors import ParameterError

    ctrl = flexjoint.digital_controller(flexjoint.load_scenario("position-4096"))
    with pytest.raises(ParameterError, match="set_target before reset"):
        ctrl.set_target(1.0)
    ctrl.reset(0.0, 0.0)
    with pytest.raises(ParameterError, match=r"5 numbers\), got shape \(2,\)"):
        ctrl.step_reference(0.0, 0.0, [1.0, 0.0])
    with pytest.raises(ParameterError, match="real q_target"):
        ctrl.set_target("1.0")  # type: ignore[arg-type]
    ctrl.set_target(1.0)
    ctrl.step(0.0, 0.0)
    ctrl.reset(0.0, 0.0)  # the scenario's own reference again
    assert ctrl.tables[2][0, 0] == ctrl.reference.evaluate(0.0)[0, 0] == np.pi / 2


def test_sampled_engine_equals_the_digital_controller_driven_by_hand() -> None:
    """``simulate --sample-time 1e-3`` on paper-position against a loop written here:
    ``digital_controller`` stepped by hand on exact readings, its torque held over
    each sample on the paper's perturbed plant (4)-(5), (48) (+10 % on m, L, I, K,
    J = m L²), which DOP853 integrates at rtol 1e-12 from sample to sample. The engine
    steps the plant by RK4 at h ≤ 0.05/ω between samples, a relative error of order
    (hω)⁴ = 6e-6 per unit of the motion over a sample, which the loop damps; bound
    1e-9 rad on q over 3 s (measured 6.7e-12) and 1e-7 of the largest command."""
    from independent_solver import NOMINAL
    from scipy.integrate import solve_ivp as ivp

    from flexjoint.sim.dispatch import simulate_sampled

    scenario = dataclasses.replace(flexjoint.load_scenario("paper-position"), duration=3.0)
    run = simulate_sampled(scenario, 1e-3)
    m, L, I, K = (1.1 * NOMINAL[k] for k in ("m", "L", "I", "K"))  # noqa: E741
    g, J = NOMINAL["g"], m * L**2
    ctrl = flexjoint.digital_controller(scenario, 1e-3)
    ctrl.reset(0.0, 0.0)
    x, q, taus = np.zeros(4), [], []
    for k in range(3000):
        q.append(x[0])
        tau = ctrl.step(x[0], x[1])
        taus.append(tau)

        def plant(t: float, s: np.ndarray, tau: float = tau) -> list[float]:
            spring = K * (s[0] - s[1])
            return [s[2], s[3], (0.2 * np.sin(t) - spring - m * g * L * np.sin(s[0])) / J,
                    (spring + tau + 0.1 * np.sin(2 * t)) / I]  # fmt: skip

        x = ivp(plant, (k * 1e-3, (k + 1) * 1e-3), x, method="DOP853", rtol=1e-12,
                atol=1e-12).y[:, -1]  # fmt: skip
    assert np.max(np.abs(np.array(q) - run.q[:3000])) <= 1e-9
    commands = run.extra["tau_command"][:3000]
    assert np.max(np.abs(np.array(taus) - commands)) <= 1e-7 * np.max(np.abs(commands))
