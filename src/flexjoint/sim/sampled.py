"""Sampled-data engine: the continuous plant under a digital controller.

The plant (4)-(5) is integrated accurately between samples (compiled RK4,
``h·ω_spring ≤ 0.05``, at least :data:`MIN_SUBSTEPS` steps a sample) with the
torque held; the controller runs at Ts on encoder readings
(:class:`~flexjoint.model.sensors.SensorModel`), optionally one sample late,
and its command passes the actuator (:class:`~flexjoint.model.actuator.ActuatorDynamics`).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..control.digital import DigitalController
from ..model.actuator import ActuatorDynamics
from ..model.disturbance import Disturbances
from ..model.params import PlantParameters
from ..model.plant import InitialState
from ..model.sensors import READING_OK, SensorModel
from . import kernel
from .budget import check_memory
from .common import (
    batch_result,
    coulomb_or_none,
    divergence_message,
    fastest_plant_rate,
    kernel_threads,
    motor_vector,
    plant_rate,
    plant_tables,
    warn_unresolved,
)
from .compilation import announce, superword_vectorisation
from .parts import RunOptions
from .result import BatchResult, SimulationResult, Status
from .sampled_kernel import run_sampled
from .sampled_lanes_kernel import run_sampled_lane_batch

MIN_SUBSTEPS = 1
"""Fewest RK4 plant steps per sample without Coulomb friction: ``h·ω ≤``
:data:`SPRING_STEP` alone decides. On the digital presets one step a sample (h = 1 ms)
is within 1.9e-10 rad (position) and 1.3e-8 rad (tracking) of sixteen: the continuous
engine's accuracy (5e-8 rad against DOP853), 1e5 below one 4096-count step."""
COULOMB_SUBSTEPS = 4
"""Fewest with Coulomb friction: its smoothed sign bends sharply at each velocity
reversal, which the slope criterion does not see; measured against DOP853
(``tests/test_friction_motor.py``), 1.1e-6 rad at one step a sample, 4e-9 at four."""
SPRING_STEP = 0.05
"""Plant step bound ``h · ω_spring``: RK4's local error is then ~3e-9 of a swing."""


def run_digital(
    plant: PlantParameters,
    disturbances: Disturbances,
    ctrl: DigitalController,
    initial_state: InitialState,
    options: RunOptions,
    sensor: SensorModel,
    actuator: ActuatorDynamics,
) -> SimulationResult:
    """Simulate ``plant`` (the true one) under the digital controller ``ctrl``.

    ``ctrl`` (which holds the reference) is reset from the first readings; its
    sample time sets the grid. ``sensor`` reads the angles, ``actuator`` lags
    the held command; ``options.output_step`` is not used (samples at Ts).
    Returns the samples at the sample instants (``sample_times``), with the
    readings and commands in ``extra`` and the event counts in ``events``.
    """
    inputs = sampled_inputs(
        ctrl, initial_state, options, sensor, actuator, plant_rate(plant, disturbances),
        has_coulomb([disturbances]),
    )
    warn_unresolved(disturbances, ctrl.reference, inputs.grid[2])
    model = (
        np.array([plant.mgL, plant.I, plant.J, plant.K]),
        with_back_emf(disturbances.velocity_matrix(), options),
        coulomb_or_none(disturbances),
        np.ascontiguousarray(disturbances.time_signals(inputs.half_times)),
    )
    announce(run_sampled, "sampled-data")
    records = run_sampled(
        inputs.x0, inputs.grid, model, inputs.sensor, inputs.lag, ctrl.kernel_arguments()
    )
    return _result(options, ctrl, records)


def run_digital_batch(
    plants: Sequence[PlantParameters],
    disturbances: Disturbances | Sequence[Disturbances],
    ctrl: DigitalController,
    initial_state: InitialState,
    options: RunOptions,
    sensor: SensorModel,
    actuator: ActuatorDynamics,
    *,
    record_step: float,
    threads: int | None = None,
) -> BatchResult:
    """:func:`run_digital` on every plant (one sensor realisation for all), samples
    recorded every ``record_step`` s (a whole number of samples, at least one).

    The plants run eight at a time in vector lanes, a group per thread
    (:mod:`~flexjoint.sim.sampled_lanes_kernel`). Every plant takes the plant substeps
    of the fastest one; where that is its own number, its row equals its single run
    bit for bit."""
    arguments, every = digital_batch_arguments(
        plants, disturbances, ctrl, initial_state, options, sensor, actuator, record_step
    )
    compiling = announce(run_sampled_lane_batch, "sampled-data batch")
    vectorised = superword_vectorisation() if compiling else contextlib.nullcontext()
    with kernel_threads(threads), vectorised:
        records = run_sampled_lane_batch(*arguments)
    q_ref = ctrl.tables[2][::every, 0]
    return batch_result(
        records, every * ctrl.sample_time, q_ref, options.duration, options.solver.state_bound
    )


def digital_batch_arguments(
    plants: Sequence[PlantParameters],
    disturbances: Disturbances | Sequence[Disturbances],
    ctrl: DigitalController,
    initial_state: InitialState,
    options: RunOptions,
    sensor: SensorModel,
    actuator: ActuatorDynamics,
    record_step: float,
) -> tuple[tuple, int]:
    """The arguments of :func:`~flexjoint.sim.sampled_lanes_kernel.run_sampled_lane_batch`
    for :func:`run_digital_batch`'s inputs (resets ``ctrl``), and the samples between
    records; ``benchmarks/bench_lanes.py`` times the kernel on them."""
    inputs = sampled_inputs(
        ctrl, initial_state, options, sensor, actuator, fastest_plant_rate(plants, disturbances),
        has_coulomb([disturbances] if isinstance(disturbances, Disturbances) else disturbances),
    )
    warn_unresolved(
        disturbances if isinstance(disturbances, Disturbances) else disturbances[0],
        ctrl.reference,
        inputs.grid[2],
    )
    every = max(1, round(record_step / ctrl.sample_time))
    arguments = (
        inputs.x0,
        inputs.grid,
        _with_back_emf_rows(plant_tables(plants, disturbances, inputs.half_times), options),
        inputs.sensor,
        inputs.lag,
        ctrl.kernel_arguments(),
        every,
    )
    return arguments, every


def has_coulomb(disturbances: Sequence[Disturbances]) -> bool:
    """Whether any of ``disturbances`` has Coulomb friction on either side."""
    return any(bool(np.any(d.coulomb_vector()[:2] != 0.0)) for d in disturbances)


def with_back_emf(visc: np.ndarray, options: RunOptions) -> np.ndarray:
    """The viscous gains ``visc`` (…, 2, 2) with a DC motor's back-EMF ``−b·θ̇`` added to
    ε2 (the drive holds the voltage over a sample; the back-EMF follows θ̇)."""
    if options.motor is None:
        return visc
    out = np.array(visc, dtype=float)
    out[..., 1, 1] -= options.motor.back_emf_damping
    return out


def _with_back_emf_rows(tables: tuple, options: RunOptions) -> tuple:
    plants, visc, coulomb, dist = tables
    return plants, with_back_emf(visc, options), coulomb, dist


@dataclass(frozen=True, eq=False)
class SampledInputs:
    """What the compiled loop needs besides the plant: see :func:`run_sampled`."""

    x0: np.ndarray
    grid: tuple[int, int, float, float]
    half_times: np.ndarray
    sensor: tuple
    lag: tuple[float, np.ndarray, np.ndarray]


def sampled_inputs(
    ctrl: DigitalController,
    initial_state: InitialState,
    options: RunOptions,
    sensor: SensorModel,
    actuator: ActuatorDynamics,
    spring: float,
    coulomb: bool = False,
) -> SampledInputs:
    """Grid, encoder tables and lag factors of a run; resets ``ctrl`` for it.

    ``spring`` (1/s) is the fastest plant rate the substeps must resolve (the spring's
    frequency, or Coulomb friction's slope, :func:`~flexjoint.sim.common.plant_rate`);
    ``coulomb``: a run has Coulomb friction (at least :data:`COULOMB_SUBSTEPS` a sample).
    """
    Ts = ctrl.sample_time
    n_samples = max(1, round(options.duration / Ts))
    least = COULOMB_SUBSTEPS if coulomb else MIN_SUBSTEPS
    n_sub = max(least, math.ceil(Ts * spring / SPRING_STEP))
    n_c = ctrl.controller.state_size
    check_memory(
        (n_samples + 1) * (20 + 2 * n_c) + 3 * (2 * n_sub * n_samples + 1),
        f"a {options.duration:g} s digital loop at Ts = {Ts:.3g} s ({n_sub} plant steps a sample)",
        "duration or [controller] sample_time (--sample-time)",
    )
    h = Ts / n_sub
    noise, kind, corrupt = sensor.draws(n_samples + 1)
    x0 = initial_state.as_array()
    # reset from the first readings, or the true angles where a first reading is bad
    first = sensor.apply(x0[None, :2], noise[:1], kind[:1], corrupt[:1])[0]
    first = np.where(kind[0] == READING_OK, first, x0[:2])
    ctrl.reset(float(first[0]), float(first[1]), table_samples=n_samples + 1)
    lag = actuator.time_constant
    factors = (
        np.exp(-np.arange(2 * n_sub + 1) * (0.5 * h) / lag) if lag > 0 else np.zeros(2 * n_sub + 1)
    )
    return SampledInputs(
        x0=x0,
        grid=(n_samples, n_sub, h, options.solver.state_bound),
        half_times=np.arange(2 * n_sub * n_samples + 1, dtype=np.float64) * (0.5 * h),
        sensor=(np.array([sensor.bias_q, sensor.bias_theta]), noise, kind, corrupt, sensor.quantum),
        lag=(0.0, factors, motor_vector(options.motor)),
    )


def _result(options: RunOptions, ctrl: DigitalController, records: tuple) -> SimulationResult:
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
        message = divergence_message(status, failure_time, options.solver.state_bound)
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
        name=options.name,
        sample_times=t,
        extra={
            "q_measured": READ[:n_valid, 0].copy(),
            "theta_measured": READ[:n_valid, 1].copy(),
            "tau_command": COMMAND[:n_valid].copy(),
        },
        events=ctrl.events,
    )
