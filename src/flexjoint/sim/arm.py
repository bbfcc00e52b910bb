"""Continuous-time simulation of an n-link arm under its controller.

The engine takes parts (true arm, controller, per-joint references,
disturbances and initial states) and :class:`~flexjoint.sim.parts.RunOptions`,
as the single-link engines do; RK4 on the whole loop in
:mod:`flexjoint.sim.arm_kernel`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validation import positive
from ..control.arm_base import CHAIN_OUTPUTS, ArmController
from ..control.arm_kernel_records import ArmLawParts
from ..errors import ParameterError
from ..model.arm import ArmParameters
from ..model.disturbance import Disturbances
from ..model.plant import InitialState
from ..reference import Reference
from .arm_kernel import (
    ArmDisturbanceTables,
    ArmGrid,
    ArmPlant,
    ArmReferenceTables,
    disturbance_tables,
    friction_rate,
    integrate_arm,
    integrate_arm_batch,
    plant_of,
    stacked_plants,
)
from .budget import check_memory
from .common import cached_table, divergence_message, frozen_value, kernel_threads, motor_vector
from .integrator import STATUS_OK
from .parts import RunOptions
from .result import BatchResult, SimulationResult, Status

Array = NDArray[np.float64]
STABILITY_MARGIN = 1.0
"""Automatic step: ``h·|λ|max ≤ 1`` on the controller's fastest mode (RK4 is
stable to 2.8). Measured on the two-link presets (1 ms): q within 4e-10 rad of
a 0.1 ms step; the torque within 0.008 N·m (position) and 0.23 N·m (tracking,
in the first 50 ms, where the tracker peaks)."""
MAX_STEPS = 2_000_000
"""Most RK4 steps of one arm run: 20 s or more on two joints (measured 7-10 µs a step
on the presets' loops, 22 µs at 3e6 steps, whose tables leave the caches). A design
with a mode of 1e6 rad/s would otherwise take a minute per simulated second."""


def simulate_arm(
    true_arm: ArmParameters,
    controller: ArmController,
    references: Sequence[Reference],
    disturbances: Sequence[Disturbances],
    initial: Sequence[InitialState],
    options: RunOptions,
) -> SimulationResult:
    """Simulate the arm's closed loop, RK4 with a fixed step.

    Parameters
    ----------
    true_arm : ArmParameters
        The plant integrated (perturbed parameters).
    controller : ArmController
        Designed on the nominal arm.
    references, disturbances, initial : sequence
        One per joint: q_d,i (with four derivatives), (ε1,i, ε2,i), and the
        joint's initial state.
    options : RunOptions
        ``duration`` and ``output_step`` (s; outputs at ``0, output_step, …``),
        the per-joint ``torque_limit`` (N·m), ``solver.step`` (s; default
        ``output_step / ⌈output_step·|λ|max⌉``), ``solver.state_bound`` (a run stops
        as diverged beyond it) and ``name``; ``model`` is not used (the arm's RK4 has
        no linear part to build).
    """
    loop = _loop(true_arm.n, controller, references, disturbances, initial, options,
                 friction_rate([true_arm], disturbances))
    n = true_arm.n
    states, torques, status, failed = integrate_arm(
        loop.x0, loop.grid, loop.ctrl, loop.conv, plant_of(true_arm), loop.dist, loop.refs
    )
    rows = states.shape[0]
    xc = states[:, 4 * n :]
    estimate = controller.estimate_output
    delta = (
        (xc @ controller.C.T)[:, estimate::CHAIN_OUTPUTS]  # δ̃ is a filter state: no D part
        if estimate is not None
        else np.full((rows, n), np.nan)
    )
    bound = options.solver.state_bound
    return SimulationResult(
        t=np.arange(rows) * options.output_step,
        q=states[:, :n],
        theta=states[:, n : 2 * n],
        q_dot=states[:, 2 * n : 3 * n],
        theta_dot=states[:, 3 * n : 4 * n],
        tau=torques,
        reference=np.moveaxis(loop.output_reference(rows), 0, -1),
        controller_states=xc,
        controller_labels=state_labels(controller),
        delta_tilde=np.ascontiguousarray(delta),
        status=Status.OK if status == STATUS_OK else Status.DIVERGED,
        message=(
            "" if status == STATUS_OK
            else divergence_message(status, failed * loop.grid.h, bound)
        ),
        failure_time=None if status == STATUS_OK else float(failed * loop.grid.h),
        name=options.name,
    )


def state_labels(controller: ArmController) -> tuple[str, ...]:
    """The stacked controller's state labels: each joint's, ``_i`` appended (1-based)."""
    return tuple(
        f"{label}_{i + 1}"
        for i, chain in enumerate(controller.chains)
        for label in chain.linear.states
    )


def simulate_arm_batch(
    true_arms: Sequence[ArmParameters],
    controller: ArmController,
    references: Sequence[Reference],
    disturbances: Sequence[Disturbances],
    initial: Sequence[InitialState],
    options: RunOptions,
    threads: int | None = None,
) -> BatchResult:
    """:func:`simulate_arm` for many true arms at once, on numba's threads.

    Every row is the single run of its arm (the same compiled step); only q, θ
    and τ are kept. ``threads`` caps the threads (default: numba's).
    """
    if not true_arms:
        raise ParameterError("true_arms must hold at least one arm")
    n = true_arms[0].n
    if any(arm.n != n for arm in true_arms):
        raise ParameterError("every arm of a batch must have the same number of links")
    g = true_arms[0].g
    if any(arm.g != g for arm in true_arms):
        raise ParameterError("every arm of a batch must have the same g")
    loop = _loop(n, controller, references, disturbances, initial, options,
                 friction_rate(true_arms, disturbances))
    runs = len(true_arms)
    plants = stacked_plants(true_arms)
    grid = loop.grid
    outputs = grid.steps // grid.every + 1
    check_memory(float(runs) * outputs * 3 * n, f"a batch of {runs} arm runs",
                 "the runs per batch, duration or output_step")
    angles = np.zeros((runs, outputs, 2 * n))
    torques = np.zeros((runs, outputs, n))
    rows = np.zeros(runs, dtype=np.int64)
    status = np.zeros(runs, dtype=np.int64)
    failed = np.zeros(runs, dtype=np.int64)
    with kernel_threads(threads):
        integrate_arm_batch(loop.x0, grid, loop.ctrl, loop.conv, plants, loop.dist, loop.refs,
                            angles, torques, rows, status, failed)  # fmt: skip
    bound = options.solver.state_bound
    return BatchResult(
        t=np.arange(outputs, dtype=np.float64) * options.output_step,
        q=angles[:, :, :n],
        theta=angles[:, :, n:],
        tau=torques,
        q_ref=loop.output_reference(outputs)[:, 0, :].T,
        status=status,
        n_valid=rows,
        messages=tuple(
            "" if code == STATUS_OK else divergence_message(int(code), k * grid.h, bound)
            for code, k in zip(status, failed, strict=True)
        ),
    )


@dataclass(frozen=True, eq=False)
class _Loop:
    """What a run needs besides the true arm: grid, tables, start and controller."""

    grid: ArmGrid
    x0: Array
    ctrl: ArmLawParts
    conv: ArmPlant
    dist: ArmDisturbanceTables
    refs: ArmReferenceTables

    def output_reference(self, rows: int) -> Array:
        """The reference at the output samples, shape (n, 5, rows)."""
        every = self.grid.every
        return np.ascontiguousarray(self.refs.ref[:, :, : 2 * (rows - 1) * every + 1 : 2 * every])


def _loop(
    n: int,
    controller: ArmController,
    references: Sequence[Reference],
    disturbances: Sequence[Disturbances],
    initial: Sequence[InitialState],
    options: RunOptions,
    friction: float = 0.0,
) -> _Loop:
    """Validate the parts and tabulate the signals at half steps; ``friction`` (1/s) is
    the fastest Coulomb friction rate the RK4 step must also keep stable."""
    if controller.n != n:
        raise ParameterError(
            f"the controller is designed for {controller.n} joints, the arm has {n}"
        )
    for what, items in (("references", references), ("disturbances", disturbances),
                        ("initial", initial)):
        if len(items) != n:
            raise ParameterError(f"{what} must hold one entry per joint ({n}), got {len(items)}")
    duration = positive("duration", options.duration)
    output_step = positive("output_step", options.output_step)
    if output_step > duration:
        raise ParameterError(
            f"output_step must be <= duration ({duration:g} s), got {output_step!r}"
        )
    torque_limit = options.torque_limit
    limit = positive("torque_limit", torque_limit) if math.isfinite(torque_limit) else math.inf
    step = options.solver.step
    every = _substeps(max(controller.fastest_mode, friction), output_step, step)
    h = output_step / every
    outputs = duration / output_step
    steps = round(outputs) * every
    if steps > MAX_STEPS:
        cause, fix = (
            ("[solver] step", "raise [solver] step or shorten duration")
            if step is not None
            else (
                f"the controller's fastest mode ({controller.fastest_mode:.3g} rad/s)",
                "shorten duration or choose a slower design",
            )
        )
        raise ParameterError(
            f"{cause} sets the arm engine's RK4 step to {h:.3g} s: {steps:.3g} steps for "
            f"{duration:g} s (at least {steps * 1e-5:.3g} s of computing), more than "
            f"{MAX_STEPS:.0e}; {fix}"
        )
    # tables at half steps: the references (5 per joint), two disturbances; and the outputs
    check_memory(2.0 * outputs * every * 7 * n + outputs * (5 * n + controller.state_size),
                 "the arm run's tables", "duration, output_step or [solver] step")
    half_times: Array = 0.5 * h * np.arange(2 * steps + 1, dtype=np.float64)
    ref = np.ascontiguousarray(np.stack([_reference_table(r, h, half_times) for r in references]))
    plant0 = np.array([s.as_array() for s in initial])  # (n, 4): q, θ, q̇, θ̇
    xc0 = controller.initial_state(plant0[:, 0], plant0[:, 1], ref[:, :, 0])
    x0 = np.concatenate([plant0[:, 0], plant0[:, 1], plant0[:, 2], plant0[:, 3], xc0])
    return _Loop(
        grid=ArmGrid(h, steps, every, limit, options.solver.state_bound,
                     motor_vector(options.motor)),
        x0=x0,
        ctrl=controller.kernel_parts(),
        conv=controller.converter_constants(),
        dist=disturbance_tables(disturbances, half_times,  # the drive sees the true θ̇
                                key=("arm half steps", h, half_times.size)),
        refs=ArmReferenceTables(ref, np.ascontiguousarray(controller.feedforward_table(ref))),
    )


def _substeps(fastest: float, output_step: float, step: float | None) -> int:
    """RK4 steps per output step: ``[solver] step``'s, else ``h·fastest ≤ STABILITY_MARGIN``
    (``fastest`` in rad/s: the controller's fastest mode or the friction's rate)."""
    if step is not None:
        return max(1, math.ceil(output_step / step - 1e-9))
    return max(1, math.ceil(output_step * fastest / STABILITY_MARGIN - 1e-9))


def _reference_table(reference: Reference, h: float, times: Array) -> Array:
    """``reference.evaluate(times)`` (``times`` the half steps of ``h``), kept between runs
    for a frozen dataclass (:func:`~flexjoint.sim.common.cached_table`), as a single
    link's reference is."""
    if not frozen_value(reference):
        return reference.evaluate(times)
    return cached_table(("arm reference", reference, h, times.size),
                        lambda: reference.evaluate(times))  # fmt: skip
