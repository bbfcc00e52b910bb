"""Sampled-data simulation: the continuous plant under a digital controller.

The plant (4)-(5) is integrated accurately between samples (compiled RK4,
``h·ω_spring ≤ 0.05``, at least :data:`MIN_SUBSTEPS` steps a sample) with the
torque held; the controller runs at Ts on encoder readings
(:class:`~flexjoint.model.sensors.SensorModel`), optionally one sample late,
and its command passes the actuator (:class:`~flexjoint.model.actuator.ActuatorDynamics`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..control.base import Controller
from ..control.digital import DigitalController, DigitalSettings
from ..control.discretize import Discretization
from ..control.loop_check import LoopVerdict, check_loop
from ..errors import DesignError, FlexjointWarning, ParameterError, ScenarioError
from ..model.params import PlantParameters
from ..model.sensors import READING_OK
from . import kernel
from .assembly import (
    divergence_message,
    require_scenario,
    scenario_controller,
    warn_unresolved,
)
from .budget import check_memory
from .result import SimulationResult, Status
from .sampled_kernel import run_sampled

if TYPE_CHECKING:
    from ..scenario import Scenario

MIN_SUBSTEPS = 4
"""Fewest RK4 plant steps per sample."""
SPRING_STEP = 0.05
"""Plant step bound ``h · ω_spring``: RK4's local error is then ~3e-9 of a swing."""


def digital_controller(
    scenario: Scenario,
    sample_time: float | None = None,
    *,
    allow_uncertified: bool | None = None,
) -> DigitalController:
    """The controller of ``scenario`` as a digital loop at ``sample_time``.

    Use ``ctrl.reset(q0, theta0)``, then ``tau = ctrl.step(q, theta)`` once per
    sample; see :class:`~flexjoint.control.digital.DigitalController`.

    The sampled loop on the nominal plant is checked at Ts when the controller
    is built. Without a ``[controller] discretization`` (a scenario with no
    ``sampling``) the first of zoh, foh and tustin whose loop works is used.

    Parameters
    ----------
    scenario : Scenario
        Design, reference, actuator limits and (``scenario.sampling``) the
        discretisation, delay and anti-windup rule.
    sample_time : float, optional
        Ts, s; overrides ``scenario.sampling.sample_time``. Required if the
        scenario has no ``sampling``.
    allow_uncertified : bool, optional
        Build the controller even if its certificate fails or its sampled loop
        cannot work (:mod:`~flexjoint.control.loop_check`).

    Raises
    ------
    ParameterError
        For a missing or bad sample time, or a controller that reads velocities.
    DesignError
        For an EID design refused by its certificate, or a discretisation whose
        sampled loop is unstable (the message names those that work).
    """
    require_scenario(scenario, "digital_controller")
    settings = _settings(scenario, sample_time)
    controller, refusal = scenario_controller(scenario, allow_uncertified)
    if controller is None:
        raise DesignError(refusal)
    override = scenario.allow_uncertified if allow_uncertified is None else allow_uncertified
    # without a [controller] discretization: the first method whose loop works at Ts
    methods = (settings.discretization,) if scenario.sampling is not None else tuple(Discretization)
    verdicts: dict[Discretization, LoopVerdict] = {}
    for i, method in enumerate(methods):
        try:
            ctrl = _build(
                scenario, controller, dataclasses.replace(settings, discretization=method)
            )
        except ParameterError:
            if i == 0:  # zoh fails only for reasons no other method escapes
                raise
            continue  # tustin with held inputs
        verdicts[method] = check_loop(ctrl, scenario.nominal, scenario.duration)
        if not verdicts[method].unworkable or override:
            _warn_locally_unstable(verdicts[method], method, settings.sample_time)
            return ctrl
    raise DesignError(_unworkable(scenario, controller, settings, verdicts))


def _build(
    scenario: Scenario, controller: Controller, settings: DigitalSettings
) -> DigitalController:
    return DigitalController(
        controller,
        scenario.reference,
        settings,
        torque_limit=scenario.torque_limit,
        rate_limit=scenario.actuator.rate_limit,
    )


def _warn_locally_unstable(verdict: LoopVerdict, method: Discretization, Ts: float) -> None:
    if not verdict.stable:
        warnings.warn(
            f"the {method.value} loop at Ts = {Ts:g} s is locally unstable at "
            f"{verdict.unstable_fraction:.0%} of the points along the reference (spectral "
            f"radius up to {verdict.spectral_radius:.6f} near q = {verdict.angle:.3f} rad)",
            FlexjointWarning,
            stacklevel=3,
        )


def _unworkable(
    scenario: Scenario,
    controller: Controller,
    settings: DigitalSettings,
    verdicts: dict[Discretization, LoopVerdict],
) -> str:
    """The refusal: what fails, and which discretisations work at this sample time."""
    Ts = settings.sample_time
    failed = ", ".join(
        f"{m.value} (spectral radius {v.spectral_radius:.6f})" for m, v in verdicts.items()
    )
    working = []
    for method in Discretization:
        if method in verdicts:
            continue
        try:
            trial = _build(
                scenario, controller, dataclasses.replace(settings, discretization=method)
            )
        except ParameterError:
            continue
        if not check_loop(trial, scenario.nominal, scenario.duration).unworkable:
            working.append(method.value)
    hint = (
        f"set [controller] discretization = {working[0]!r} ({', '.join(working)} work at this Ts)"
        if working
        else "lower the sample time"
    )
    return (
        f"the sampled loop of {controller.name!r} at Ts = {Ts:g} s is unstable on the nominal "
        f"plant with {failed}; {hint}, or pass allow_uncertified to build it anyway"
    )


def simulate_sampled(
    scenario: Scenario,
    sample_time: float | None = None,
    *,
    allow_uncertified: bool | None = None,
) -> SimulationResult:
    """Simulate ``scenario`` with its controller as a digital loop.

    Parameters as :func:`digital_controller`. Returns the same result as the
    continuous engine, sampled at the sample instants (``sample_times``), with
    the readings and commands in ``extra`` and the event counts in ``events``.
    """
    require_scenario(scenario, "simulate_sampled")
    settings = _settings(scenario, sample_time)
    try:
        ctrl = digital_controller(
            scenario, settings.sample_time, allow_uncertified=allow_uncertified
        )
    except DesignError as exc:
        return SimulationResult.refused(str(exc), name=scenario.name)
    return run_digital(scenario, ctrl)


def run_digital(scenario: Scenario, ctrl: DigitalController) -> SimulationResult:
    """Simulate the true plant of ``scenario`` under the digital controller ``ctrl``.

    ``ctrl`` is reset from the first readings; its sample time sets the grid.
    """
    plant = scenario.true_plant
    inputs = sampled_inputs(scenario, ctrl, spring_frequency(plant))
    model = (
        np.array([plant.mgL, plant.I, plant.J, plant.K]),
        scenario.disturbances.velocity_matrix(),
        np.ascontiguousarray(scenario.disturbances.time_signals(inputs.half_times)),
    )
    records = run_sampled(
        inputs.x0, inputs.grid, model, inputs.sensor, inputs.lag, ctrl.kernel_arguments()
    )
    return _result(scenario, ctrl, records)


def spring_frequency(plant: PlantParameters) -> float:
    """``√(K/I + K/J)``, rad/s: the plant's fastest mode, which sets the substeps."""
    return math.sqrt(plant.K / plant.I + plant.K / plant.J)


@dataclass(frozen=True, eq=False)
class SampledInputs:
    """What the compiled loop needs besides the plant: see :func:`run_sampled`."""

    x0: np.ndarray
    grid: tuple[int, int, float, float]
    half_times: np.ndarray
    sensor: tuple
    lag: tuple[float, np.ndarray]


def sampled_inputs(scenario: Scenario, ctrl: DigitalController, spring: float) -> SampledInputs:
    """Grid, encoder tables and lag factors of ``scenario``; resets ``ctrl`` for the run.

    ``spring`` (rad/s) is the fastest plant mode the substeps must resolve.
    """
    Ts = ctrl.sample_time
    n_samples = max(1, round(scenario.duration / Ts))
    n_sub = max(MIN_SUBSTEPS, math.ceil(Ts * spring / SPRING_STEP))
    warn_unresolved(scenario, Ts / n_sub)
    n_c = ctrl.controller.state_size
    check_memory(
        (n_samples + 1) * (20 + 2 * n_c) + 3 * (2 * n_sub * n_samples + 1),
        f"a {scenario.duration:g} s digital loop at Ts = {Ts:.3g} s ({n_sub} plant steps a sample)",
        "duration or [controller] sample_time (--sample-time)",
    )
    h = Ts / n_sub
    sensor = scenario.sensor
    noise, kind, corrupt = sensor.draws(n_samples + 1)
    x0 = scenario.initial_state.as_array()
    # reset from the first readings, or the true angles where a first reading is bad
    first = sensor.apply(x0[None, :2], noise[:1], kind[:1], corrupt[:1])[0]
    first = np.where(kind[0] == READING_OK, first, x0[:2])
    ctrl.reset(float(first[0]), float(first[1]), table_samples=n_samples + 1)
    lag = scenario.actuator.time_constant
    factors = (
        np.exp(-np.arange(2 * n_sub + 1) * (0.5 * h) / lag) if lag > 0 else np.zeros(2 * n_sub + 1)
    )
    return SampledInputs(
        x0=x0,
        grid=(n_samples, n_sub, h, scenario.solver.state_bound),
        half_times=np.arange(2 * n_sub * n_samples + 1, dtype=np.float64) * (0.5 * h),
        sensor=(np.array([sensor.bias_q, sensor.bias_theta]), noise, kind, corrupt, sensor.quantum),
        lag=(0.0, factors),
    )


def _settings(scenario: Scenario, sample_time: float | None) -> DigitalSettings:
    settings = _requested(scenario, sample_time)
    if settings.sample_time > scenario.duration:
        raise ParameterError(
            f"controller.sample_time ({settings.sample_time:g} s) must not exceed the duration "
            f"({scenario.duration:g} s): the run would hold one sample"
        )
    return settings


def _requested(scenario: Scenario, sample_time: float | None) -> DigitalSettings:
    if sample_time is not None:
        base = scenario.sampling or DigitalSettings(sample_time)
        return dataclasses.replace(base, sample_time=sample_time)
    if scenario.sampling is None:
        raise ScenarioError(
            f"scenario {scenario.name!r} has no [controller] sample_time; pass a sample time"
        )
    return scenario.sampling


def _result(scenario: Scenario, ctrl: DigitalController, records: tuple) -> SimulationResult:
    X, TAU, XI, READ, COMMAND, status, n_valid = records
    Ts = ctrl.sample_time
    t = np.arange(n_valid) * Ts
    _, out_table, ref = ctrl.tables
    reference = np.ascontiguousarray(ref[:n_valid].T)
    m = ctrl.controller.n_inputs
    readings = READ[:n_valid, : ctrl.controller.n_meas]
    if ctrl.controller.n_features:
        readings = np.column_stack([readings, np.sin(READ[:n_valid, 0])])
    d = ctrl.discrete
    states = XI[:n_valid] @ d.M.T + np.hstack([readings, reference.T]) @ d.S.T
    estimate = np.full(n_valid, np.nan)
    if ctrl.controller.estimate_output is not None:
        row = ctrl.controller.linear.outputs.index(ctrl.controller.estimate_output)
        # v = C_d ξ + D_y y + (the reference's part, tabulated)
        estimate = XI[:n_valid] @ d.C_d[row] + readings @ d.D_d[row, :m] + out_table[:n_valid, row]
    message, failure_time = "", None
    final = Status.OK
    if status != kernel.STATUS_OK:
        failure_time = float(n_valid * Ts)
        message = divergence_message(status, failure_time, scenario.solver.state_bound)
        final = Status.DIVERGED
    else:
        replaced = {"q": ctrl.events["held_q"], "theta": ctrl.events["held_theta"]}
        worst = max(replaced, key=lambda k: replaced[k])
        if replaced[worst] > n_valid / 2:
            final = Status.DEGRADED
            message = (
                f"{replaced[worst]} of {n_valid} readings of {worst} were replaced by the last "
                "good one (dropouts or corrupt values): the run says little about the controller"
            )
    return SimulationResult(
        t=t,
        q=X[:n_valid, 0].copy(),
        theta=X[:n_valid, 1].copy(),
        q_dot=X[:n_valid, 2].copy(),
        theta_dot=X[:n_valid, 3].copy(),
        tau=TAU[:n_valid].copy(),
        reference=reference,
        controller_states=states,
        controller_labels=ctrl.labels,
        delta_tilde=estimate,
        status=final,
        message=message,
        failure_time=failure_time,
        name=scenario.name,
        sample_times=t,
        extra={
            "q_measured": READ[:n_valid, 0].copy(),
            "theta_measured": READ[:n_valid, 1].copy(),
            "tau_command": COMMAND[:n_valid].copy(),
        },
        events=ctrl.events,
    )
