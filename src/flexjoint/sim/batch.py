"""The batch engine: many true plants under one continuous controller, in one compiled call.

Each run is the continuous engine's exponential Runge–Kutta on its own plant
(same step, same scheme, same linear part: the given model with the run's
motor inertia), recorded at the nodes only; the controller and the
reference are shared. Its viscous gains in the linear part are the shared
disturbances' (the first run's, if each run has its own). The Monte Carlo
study's engine, through :func:`~flexjoint.sim.dispatch.simulate_batch`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence

import numpy as np

from ..control.base import Controller
from ..model.disturbance import Disturbances
from ..model.params import PlantParameters
from ..model.plant import InitialState
from ..reference import Reference
from .batch_kernel import BATCH_KERNELS
from .common import (
    BatchGrid,
    BatchTables,
    batch_result,
    closed_loop_start,
    fastest_plant_rate,
    kernel_controller,
    kernel_threads,
    plant_tables,
    reference_table,
    signal_frequency,
)
from .compilation import announce, superword_vectorisation
from .exponential import batch_split, reference_weights
from .parts import RunOptions
from .result import BatchResult

RECORD_STEP = 5e-3
"""Default spacing of the recorded nodes, s (rounded to a whole number of steps, at
least one: with the presets' steps the nodes themselves)."""


def run_batch(
    plants: Sequence[PlantParameters],
    disturbances: Disturbances | Sequence[Disturbances],
    reference: Reference,
    controller: Controller,
    initial_state: InitialState,
    options: RunOptions,
    *,
    record_step: float = RECORD_STEP,
    threads: int | None = None,
) -> BatchResult:
    """Simulate ``controller`` on each of ``plants`` (the true ones).

    Parameters
    ----------
    plants : sequence of PlantParameters
        The true plant of each run.
    disturbances : Disturbances or a sequence of them
        Shared by all runs, or one per run.
    reference, controller, initial_state, options
        As :func:`~flexjoint.sim.continuous.run_continuous`, shared by all runs.
    record_step : float
        Spacing of the recorded nodes, s (a whole number of steps, at least one).
    threads : int, optional
        Threads of the compiled kernel (default: numba's, one per core). The
        result does not depend on it.
    """
    shared = disturbances if isinstance(disturbances, Disturbances) else disturbances[0]
    stiffest = max(plants, key=lambda p: p.spring_frequency)
    frequency = max(
        signal_frequency(stiffest, shared, reference), fastest_plant_rate(plants, disturbances)
    )
    grid = options.solver.grid(options.output_step, frequency, options.duration)
    half_times = grid.half_step_times()
    samples, drive, zero_signals = reference_table(
        controller, reference, ("half", grid.step, grid.n_steps), half_times
    )
    tables = BatchTables(*plant_tables(plants, disturbances, half_times), samples, drive)
    parts = kernel_controller(controller, options.torque_limit, options.motor)
    every = max(1, round(record_step / grid.step))
    x0 = closed_loop_start(initial_state, reference, controller)
    model = plants[0] if options.model is None else options.model
    split = batch_split(
        controller,
        model,
        shared.velocity_matrix(),
        x0,
        samples[0],
        np.array([p.I for p in plants]),
        grid.step,
        reference_weights(zero_signals),
    )
    X0 = np.repeat(x0[np.newaxis, :], len(plants), axis=0)  # writeable: one signature
    bound = options.solver.state_bound
    compiling = announce(BATCH_KERNELS[controller.law], "batch")
    vectorised = superword_vectorisation() if compiling else contextlib.nullcontext()
    with kernel_threads(threads), vectorised:
        records = BATCH_KERNELS[controller.law](
            X0, BatchGrid(grid.step, grid.n_steps, every, bound), tables, parts, split
        )
    return batch_result(
        records, every * grid.step, samples[:: 2 * every, 0], options.duration, bound
    )
