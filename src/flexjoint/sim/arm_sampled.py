"""Sampled-data simulation of an arm under its digital controller.

The controller (:class:`~flexjoint.control.arm_digital.ArmDigitalController`)
runs once per sample, its compiled update exactly as its ``step`` runs it;
between samples the plant alone is integrated by compiled RK4 under the held
torques (:func:`~flexjoint.sim.arm_kernel.plant_held`), with
``PLANT_RESOLUTION`` steps per radian of the arm's fastest joint mode. The
whole loop is compiled (:func:`~flexjoint.sim.arm_sampled_kernel.run_arm_sampled`):
about 25 µs a sample on two joints.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from .._validation import positive
from ..control.arm_digital import ArmDigitalController
from ..control.arm_law_kernel import WORK_ROWS
from ..errors import ParameterError
from ..model.arm import ArmParameters
from ..model.disturbance import Disturbances
from ..model.plant import InitialState
from ..model.sensors import SensorModel
from .arm import disturbance_tables
from .arm_kernel import plant_of
from .arm_result import ArmBatch, ArmResult
from .arm_sampled_kernel import ArmEncoders, HeldPlant, run_arm_sampled
from .budget import check_memory
from .common import divergence_message
from .integrator import STATUS_OK
from .parts import RunOptions
from .result import Status

Array = NDArray[np.float64]
PLANT_RESOLUTION = 0.05
"""Plant sub-step ``h ≤ 0.05/ω`` with ω the fastest joint mode (RK4 error ~ (hω)⁵)."""
PROGRESS_EVERY = 1000
"""Samples between two calls of a run's ``progress`` (the compiled loop returns then)."""
MAX_SAMPLES = 2_000_000
"""Most samples of one run: at about 25 µs a sample on two joints, about a minute."""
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
) -> ArmResult:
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
    n = true_arm.n
    if digital.controller.n != n:
        raise ParameterError(
            f"the controller is designed for {digital.controller.n} joints, the arm has {n}"
        )
    for what, items in (("disturbances", disturbances), ("initial", initial)):
        if len(items) != n:
            raise ParameterError(f"{what} must hold one entry per joint ({n}), got {len(items)}")
    duration = positive("duration", options.duration)
    bound = options.solver.state_bound
    Ts = digital.sample_time
    m = max(1, math.ceil(Ts * true_arm.spring_frequency() / PLANT_RESOLUTION))
    check_memory(duration / Ts * (2 * m * 2 * n + 5 * n + 6 * n), "the sampled arm run's tables",
                 "duration or the sample time")
    samples = round(duration / Ts)
    if samples > MAX_SAMPLES:
        raise ParameterError(
            f"the arm's digital loop takes about 25 µs a sample on two joints: "
            f"duration {duration:g} s at sample_time {Ts:.3g} s is {samples:.3g} samples "
            f"(about {samples * 25e-6 / 60:.3g} min), more than {MAX_SAMPLES:.0e}; raise "
            "[controller] sample_time or lower duration"
        )
    h = Ts / m
    dist = disturbance_tables(disturbances, 0.5 * h * np.arange(2 * m * samples + 1,
                                                                dtype=np.float64))
    work = (np.zeros((5, 4 * n)), np.zeros((WORK_ROWS, n)), np.zeros((3, n, n)))
    x = np.concatenate([[s.q for s in initial], [s.theta for s in initial],
                        [s.q_dot for s in initial], [s.theta_dot for s in initial]])
    states = np.zeros((samples + 1, 4 * n))
    torques = np.zeros((samples + 1, n))
    readings = _Readings(sensor, n, samples + 1)
    digital.reset(*readings.first(x[:n], x[n : 2 * n]))
    step_args = digital.kernel_arguments(samples + 1)
    encoders = readings.arrays()
    plant, held_plant = plant_of(true_arm), HeldPlant(m, h, bound)
    seen = np.zeros((2, n))
    status, rows = STATUS_OK, 0
    for first in range(0, samples + 1, PROGRESS_EVERY):
        if progress is not None and first < samples:
            progress(first, samples)
        last = min(first + PROGRESS_EVERY - 1, samples)
        status, rows = run_arm_sampled(x, first, last, held_plant, plant, dist, encoders,
                                       step_args, work, states, torques, seen)  # fmt: skip
        if status != STATUS_OK:
            break
    digital.advanced(rows)
    if progress is not None:
        progress(rows - 1 if status != STATUS_OK else samples, samples)
    times = np.arange(rows, dtype=np.float64) * Ts
    reference = np.stack([r.evaluate(times) for r in digital.references])
    return ArmResult(
        t=times,
        q=states[:rows, :n],
        theta=states[:rows, n : 2 * n],
        q_dot=states[:rows, 2 * n : 3 * n],
        theta_dot=states[:rows, 3 * n :],
        tau=torques[:rows],
        reference=reference,
        delta_tilde=np.full((rows, n), np.nan),
        controller_states=np.zeros((rows, 0)),
        status=Status.OK if status == STATUS_OK else Status.DIVERGED,
        message="" if status == STATUS_OK else divergence_message(status, rows * Ts, bound),
        name=options.name,
    )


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
) -> ArmBatch:
    """:func:`simulate_arm_sampled` of ``digital`` on each of ``arms`` (one after the
    other), stacked on the sample grid as the continuous
    batch engine's :class:`~flexjoint.sim.arm_result.ArmBatch`; every run reads the same
    encoder realisation (``sensor``), as a single-link digital batch does. ``done()``
    follows the runs."""
    results = []
    for arm in arms:
        results.append(simulate_arm_sampled(arm, digital, disturbances, initial, options,
                                            sensor=sensor))  # fmt: skip
        if done is not None:
            done()
    n, N = digital.controller.n, round(options.duration / digital.sample_time) + 1
    q, theta, tau = (np.zeros((len(arms), N, n)) for _ in range(3))
    for r, result in enumerate(results):
        rows = result.t.size
        q[r, :rows], theta[r, :rows], tau[r, :rows] = result.q, result.theta, result.tau
    t = np.arange(N, dtype=np.float64) * digital.sample_time
    return ArmBatch(
        t=t, q=q, theta=theta, tau=tau,
        reference=np.stack([ref.evaluate(t) for ref in digital.references]),
        rows=np.array([result.t.size for result in results], dtype=np.int64),
        status=tuple(result.status for result in results),
        failure_time=np.array([result.t[-1] if result.status is not Status.OK and result.t.size
                               else 0.0 for result in results]),
    )  # fmt: skip
