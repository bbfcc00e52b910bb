"""Sampled-data simulation of an arm under its digital controller.

The controller (:class:`~flexjoint.control.arm_digital.ArmDigitalController`)
runs once per sample, its compiled update exactly as its ``step`` runs it;
between samples the plant alone is integrated by compiled RK4 under the held
torques (:func:`~flexjoint.sim.arm_kernel.plant_held`), with
``PLANT_RESOLUTION`` steps per radian of the arm's fastest joint mode. The
whole loop is compiled (:func:`~flexjoint.sim.arm_sampled_kernel.run_arm_sampled`):
about 2 µs a sample on two joints (two-link-4096's 20 s at 1 kHz: 42–45 ms on this
project's machines, with its set-up).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from .._validation import positive
from ..control.arm_digital import ArmDigitalController
from ..control.arm_kernel_records import ArmStepArguments
from ..control.arm_law_kernel import MATRICES, WORK_ROWS
from ..errors import ParameterError
from ..model.arm import ArmParameters
from ..model.disturbance import Disturbances
from ..model.plant import InitialState
from ..model.sensors import SensorModel
from .arm_kernel import (
    ArmDisturbanceTables,
    disturbance_tables,
    friction_rate,
    plant_of,
    stacked_plants,
)
from .arm_sampled_kernel import ArmEncoders, HeldPlant, run_arm_sampled, run_arm_sampled_batch
from .budget import check_memory
from .common import cached_table, divergence_message, frozen_value, kernel_threads, motor_vector
from .compilation import announce
from .integrator import STATUS_OK
from .parts import RunOptions
from .result import BatchResult, SimulationResult, Status

Array = NDArray[np.float64]
PLANT_RESOLUTION = 0.05
"""Plant sub-step ``h ≤ 0.05/ω`` with ω the fastest joint mode (RK4 error ~ (hω)⁵)."""
PROGRESS_EVERY = 1000
"""Samples between two calls of a run's ``progress`` (the compiled loop returns then)."""
MAX_SAMPLES = 2_000_000
"""Most samples of one run: at about 2 µs a sample on two joints, several seconds (more
joints take longer)."""
Progress = Callable[[int, int], None]
"""``progress(done, total)``: samples run so far and in all."""


def simulate_arm_sampled(
    true_arm: ArmParameters,
    digital: ArmDigitalController,
    disturbances: Sequence[Disturbances],
    initial: Sequence[InitialState],
    options: RunOptions,
    sensor: SensorModel | None = None,
    progress: Progress | None = None,
) -> SimulationResult:
    """Run ``digital`` on ``true_arm`` for ``options.duration`` s; outputs at the samples.

    ``tau`` is the torque that acts from each sample on; ``delta_tilde`` is NaN
    (the digital controller's states are not recorded). Of ``options`` the
    ``duration``, ``solver.state_bound`` and ``name`` are used: the controller holds
    its own torque limit, the samples are its grid and the plant's step follows the
    arm's fastest mode (:data:`PLANT_RESOLUTION`). ``sensor`` models every
    joint's two encoders (joint i's random parts seeded ``sensor.seed + i``); the
    controller reads its readings, the result holds the true angles. ``progress``,
    if given, is called every :data:`PROGRESS_EVERY` samples and once at the end:
    the loop between two calls is compiled.
    """
    setup = _setup(true_arm.n, digital, disturbances, initial, options, sensor,
                   _substeps(true_arm, digital.sample_time, disturbances))
    n, samples, x = true_arm.n, setup.samples, setup.x0.copy()
    work = (np.zeros((5, 4 * n)), np.zeros((WORK_ROWS, n)), np.zeros((MATRICES, n, n)))
    states = np.zeros((samples + 1, 4 * n))
    torques = np.zeros((samples + 1, n))
    plant = plant_of(true_arm)
    seen = np.zeros((4, n))
    status, rows = STATUS_OK, 0
    for first in range(0, samples + 1, PROGRESS_EVERY):
        if progress is not None and first < samples:
            progress(first, samples)
        last = min(first + PROGRESS_EVERY - 1, samples)
        status, rows = run_arm_sampled(x, first, last, setup.held_plant, plant, setup.dist,
                                       setup.encoders, setup.step, work, states, torques, seen)
        if status != STATUS_OK:
            break
    digital.advanced(rows)
    if progress is not None:
        progress(rows - 1 if status != STATUS_OK else samples, samples)
    Ts = digital.sample_time
    times = np.arange(rows, dtype=np.float64) * Ts
    reference = setup.step.ref[:, :, :rows]  # what the controller read: no second evaluation
    bound = options.solver.state_bound
    return SimulationResult(
        t=times,
        q=states[:rows, :n],
        theta=states[:rows, n : 2 * n],
        q_dot=states[:rows, 2 * n : 3 * n],
        theta_dot=states[:rows, 3 * n :],
        tau=torques[:rows],
        reference=np.moveaxis(reference, 0, -1),
        controller_states=np.zeros((rows, 0)),
        controller_labels=(),
        delta_tilde=np.full((rows, n), np.nan),
        status=Status.OK if status == STATUS_OK else Status.DIVERGED,
        message="" if status == STATUS_OK else divergence_message(status, rows * Ts, bound),
        failure_time=None if status == STATUS_OK else float(rows * Ts),
        name=options.name,
        sample_times=times,
        events=digital.events,
    )


def _substeps(
    arm: ArmParameters, sample_time: float, disturbances: Sequence[Disturbances] = ()
) -> int:
    """Plant RK4 steps per sample: ``h ≤ PLANT_RESOLUTION/ω`` on the arm's fastest mode
    (or its Coulomb friction's rate)."""
    fastest = max(arm.spring_frequency(), friction_rate([arm], disturbances))
    return max(1, math.ceil(sample_time * fastest / PLANT_RESOLUTION))


@dataclasses.dataclass(frozen=True, eq=False)
class _Setup:
    """A sampled run's grid, tables, start and the controller reset for it."""

    samples: int
    held_plant: HeldPlant
    dist: ArmDisturbanceTables
    encoders: ArmEncoders
    x0: Array
    step: ArmStepArguments


def _setup(
    n: int,
    digital: ArmDigitalController,
    disturbances: Sequence[Disturbances],
    initial: Sequence[InitialState],
    options: RunOptions,
    sensor: SensorModel | None,
    m: int,
) -> _Setup:
    """Validate the parts, tabulate the disturbances for ``m`` plant steps a sample and
    reset ``digital`` from the first readings."""
    if digital.controller.n != n:
        raise ParameterError(
            f"the controller is designed for {digital.controller.n} joints, the arm has {n}"
        )
    for what, items in (("disturbances", disturbances), ("initial", initial)):
        if len(items) != n:
            raise ParameterError(f"{what} must hold one entry per joint ({n}), got {len(items)}")
    duration = positive("duration", options.duration)
    Ts = digital.sample_time
    check_memory(duration / Ts * (2 * m * 2 * n + 5 * n + 6 * n), "the sampled arm run's tables",
                 "duration or the sample time")
    samples = round(duration / Ts)
    if samples > MAX_SAMPLES:
        raise ParameterError(
            f"an arm's digital run: duration {duration:g} s at sample_time {Ts:.3g} s is "
            f"{samples:.3g} samples, more than {MAX_SAMPLES:.0e}, the most a run may take "
            "(about 2 µs a sample on two joints, more with more joints); raise "
            "[controller] sample_time or lower duration"
        )
    h = Ts / m
    motor = options.motor
    columns = 2 * m * samples + 1
    dist = disturbance_tables(disturbances, 0.5 * h * np.arange(columns, dtype=np.float64),
                              0.0 if motor is None else motor.back_emf_damping,
                              key=("arm half steps", h, columns))  # fmt: skip
    x0 = np.concatenate([[s.q for s in initial], [s.theta for s in initial],
                         [s.q_dot for s in initial], [s.theta_dot for s in initial]])
    readings = _Readings(sensor, n, samples + 1)
    digital.reset(*readings.first(x0[:n], x0[n : 2 * n]))
    reference = _reference_samples(digital, samples + 1)
    return _Setup(samples=samples,
                  held_plant=HeldPlant(m, h, options.solver.state_bound, motor_vector(motor)),
                  dist=dist, encoders=readings.arrays(), x0=x0,
                  step=digital.kernel_arguments(samples + 1, reference))  # fmt: skip


def _reference_samples(digital: ArmDigitalController, samples: int) -> Array:
    """The controller's reference tables, kept between runs of the same references (frozen
    dataclasses, as the package's are) and Ts, as a single link's are
    (:func:`~flexjoint.sim.common.cached_table`); any other reference is tabulated each run."""
    references = tuple(digital.references)
    if not all(frozen_value(r) for r in references):
        return digital.reference_samples(samples)
    key = ("arm digital reference", references, digital.sample_time, samples)
    return cached_table(key, lambda: digital.reference_samples(samples))


class _Readings:
    """What the controller reads at each sample: the true angles through ``sensor``."""

    def __init__(self, sensor: SensorModel | None, n: int, samples: int) -> None:
        self.sensor = None if sensor is None or sensor.ideal else sensor
        self.n, self.samples = n, samples
        if self.sensor is not None:
            draws = [dataclasses.replace(self.sensor, seed=self.sensor.seed + i).draws(samples)
                     for i in range(n)]
            self.noise, self.kind, self.corrupt = (np.stack([d[j] for d in draws], axis=1)
                                                   for j in range(3))  # (samples, n, 2)

    def arrays(self) -> ArmEncoders:
        """The compiled loop's record; an exact sensor reads ``value + 0 + 0``: the value
        itself."""
        if self.sensor is None:
            shape = (self.samples, self.n, 2)
            return ArmEncoders(np.zeros(2), np.zeros(shape), np.zeros(shape, dtype=np.int8),
                               np.zeros(shape), 0.0)  # fmt: skip
        s = self.sensor
        return ArmEncoders(np.array([s.bias_q, s.bias_theta]), np.ascontiguousarray(self.noise),
                           np.ascontiguousarray(self.kind), np.ascontiguousarray(self.corrupt),
                           float(s.quantum))  # fmt: skip

    def first(self, q: Array, theta: Array) -> tuple[Array, Array]:
        """The readings ``reset`` starts from: bias and quantisation, never a lost one."""
        if self.sensor is None:
            return q, theta
        ok = np.zeros(self.kind.shape[1:], dtype=np.int8)
        out = self.sensor.apply(np.column_stack([q, theta]), self.noise[0], ok, self.corrupt[0])
        return out[:, 0], out[:, 1]



def simulate_arm_sampled_batch(
    arms: Sequence[ArmParameters],
    digital: ArmDigitalController,
    disturbances: Sequence[Disturbances],
    initial: Sequence[InitialState],
    options: RunOptions,
    sensor: SensorModel | None = None,
    done: Callable[[], None] | None = None,
    threads: int | None = None,
) -> BatchResult:
    """:func:`simulate_arm_sampled` of ``digital`` on each of ``arms``, compiled and
    threaded across the runs (``threads`` caps them), stacked on the sample grid as
    the continuous batch engine's :class:`~flexjoint.sim.result.BatchResult`.

    Every run reads the same encoder realisation (``sensor``), as a single-link digital
    batch does, and each row equals its arm's single run bit for bit: arms are run in
    groups of equal plant steps per sample, each at its own. ``done()`` is called once
    per run, as each group ends.
    """
    if not arms:
        raise ParameterError("arms must hold at least one arm")
    n = arms[0].n
    if any(arm.n != n for arm in arms) or any(arm.g != arms[0].g for arm in arms):
        raise ParameterError("every arm of a batch must have the same links and the same g")
    runs, Ts = len(arms), digital.sample_time
    N = round(positive("duration", options.duration) / Ts) + 1
    check_memory(float(runs) * N * 3 * n, f"a batch of {runs} sampled arm runs",
                 "the runs per chunk (--chunk-size) or duration")
    angles, tau = np.zeros((runs, N, 2 * n)), np.zeros((runs, N, n))
    rows = np.zeros(runs, dtype=np.int64)
    status = np.zeros(runs, dtype=np.int64)
    steps = np.array([_substeps(arm, Ts, disturbances) for arm in arms])
    for m in np.unique(steps):
        group = np.flatnonzero(steps == m)
        setup = _setup(n, digital, disturbances, initial, options, sensor, int(m))
        plants = stacked_plants([arms[int(i)] for i in group])
        whole = group.size == runs  # the usual case: write into the batch's own arrays
        g_angles = angles if whole else np.zeros((group.size, N, 2 * n))
        g_tau = tau if whole else np.zeros((group.size, N, n))
        grows = np.zeros(group.size, dtype=np.int64)
        gstatus = np.zeros(group.size, dtype=np.int64)
        with kernel_threads(threads):
            announce(run_arm_sampled_batch, "sampled-data arm batch")
            run_arm_sampled_batch(setup.x0, setup.held_plant, plants, setup.dist,
                                  setup.encoders, setup.step, g_angles, g_tau, grows, gstatus)
        if not whole:
            angles[group], tau[group] = g_angles, g_tau
        rows[group], status[group] = grows, gstatus
        if done is not None:
            for _ in group:
                done()
    t = np.arange(N, dtype=np.float64) * Ts
    bound = options.solver.state_bound
    return BatchResult(
        t=t, q=angles[:, :, :n], theta=angles[:, :, n:], tau=tau,
        q_ref=np.ascontiguousarray(setup.step.ref[:, 0, :N].T),  # what the controller read
        status=status, n_valid=rows,
        messages=tuple(
            "" if code == STATUS_OK else divergence_message(int(code), k * Ts, bound)
            for code, k in zip(status, rows, strict=True)
        ),
    )  # fmt: skip
