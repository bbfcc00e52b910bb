"""The continuous-time engine: a true plant under any controller, compiled exponential RK."""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from ..control.base import Controller
from ..model.disturbance import Disturbances
from ..model.params import PlantParameters
from ..model.plant import InitialState
from ..reference import Reference
from . import kernel
from .budget import check_memory
from .common import (
    ContinuousGrid,
    ContinuousTables,
    KernelController,
    cached_table,
    closed_loop_start,
    coulomb_or_none,
    disturbance_table,
    divergence_message,
    estimate_series,
    kernel_controller,
    reference_table,
    signal_frequency,
    warn_unresolved,
)
from .compilation import announce
from .deferred import Deferred
from .exponential import KernelSplit, kernel_split, reference_weights
from .integrator import PLANT_STATES
from .parts import RunOptions
from .result import SimulationResult, Status

Array = NDArray[np.float64]


def continuous_outputs(
    steps_data: Array, first: Array, dense: Array, up: int, down: int, out: Array
) -> Array:
    """The output samples into ``out`` (its rows, every ``down/up`` of a step) from the
    kernel's step data, by one matrix product with the continuous output's
    coefficients ``dense`` (:attr:`~flexjoint.sim.exponential.KernelSplit.dense`,
    ``[x, v_lin]``, or its ``dense_plant`` columns); row 0 is ``first``, the start."""
    emitted, width = out.shape
    out[0] = first
    done = steps_data.shape[0]
    if down == 1 and emitted - 1 == done * up:  # every sub-step point: straight into out
        np.dot(steps_data, dense, out=out[1:].reshape(done, up * width))
    else:
        every_point = np.dot(steps_data, dense).reshape(done * up, width)
        out[1:] = every_point[down - 1 :: down][: emitted - 1]
    return out


class _DerivedOutputs:
    """The torque, the controller's states and δ̃ of a run's output samples, computed
    together when one is first read (:mod:`flexjoint.sim.deferred`): the output
    product over every state and linear output, then the torque loop."""

    def __init__(self, steps_data: Array, x0: Array, split: KernelSplit, controller: Controller,
                 up: int, down: int, emitted: int, reference_out: Array, drive_out: Array,
                 parts: KernelController) -> None:  # fmt: skip
        self._inputs = (steps_data, x0, split, controller, up, down, reference_out, drive_out,
                        parts)  # fmt: skip
        # allocated now, written when read: taken with the run's own arrays, the memory
        # is reused from run to run; taken at the first read, it was returned to the
        # system and faulted in again every run (770 page faults, 1.5 ms, measured)
        self._samples = np.empty((emitted, split.dense.shape[1] // up))
        self._tau = np.empty(emitted)

    @functools.cached_property
    def series(self) -> tuple[Array, Array, Array]:
        """``(tau, controller_states, delta_tilde)``."""
        steps_data, x0, split, controller, up, down, ref_out, drive_out, parts = self._inputs
        first = np.concatenate([x0, split.output_map @ x0])
        samples = continuous_outputs(steps_data, first, split.dense, up, down, self._samples)
        tau = self._tau
        n = x0.size
        kernel.output_torques(
            int(controller.law), samples, n, split.feature, ref_out, drive_out, parts, tau
        )
        return tau, samples[:, PLANT_STATES:n], estimate_series(controller, samples[:, n:])

    def deferred(self, k: int) -> Deferred[Array]:
        """Series ``k`` of :attr:`series`, when first read."""
        return Deferred(lambda: self.series[k])


def run_continuous(
    plant: PlantParameters,
    disturbances: Disturbances,
    reference: Reference,
    controller: Controller,
    initial_state: InitialState,
    options: RunOptions,
) -> SimulationResult:
    """Simulate ``plant`` (the true one) under ``controller``, with no certificate check.

    Parameters
    ----------
    plant : PlantParameters
        The true plant (4)-(5).
    disturbances : Disturbances
        ε1, ε2 of (4).
    reference : Reference
        q_d and its derivatives, which the controller reads.
    controller : Controller
        Any controller: an EID design's, a baseline's or one built by hand.
    initial_state : InitialState
        Plant state at t = 0; the controller starts from its own rule.
    options : RunOptions
        Duration, output grid, torque limit and solver.

    Returns
    -------
    SimulationResult
        Samples every ``options.output_step`` s; ``DIVERGED`` (samples up to the
        failure) if the plant state left ``solver.state_bound`` or became non-finite.

    Notes
    -----
    Exponential Runge–Kutta of stiff order 4 (compiled) on the 4 plant + n_c
    controller states, its linear part the closed loop linearised at the start
    on ``options.model`` with the true motor inertia
    (:mod:`flexjoint.sim.exponential`). The step resolves the plant and the
    signals, not the controller's fast modes
    (:class:`~flexjoint.solver.SolverOptions`); outputs between steps come from
    the method's continuous extension, and the torque is re-evaluated there.
    """
    frequency = signal_frequency(plant, disturbances, reference)
    grid = options.solver.grid(options.output_step, frequency, options.duration)
    warn_unresolved(disturbances, reference, grid.step)
    n_outputs = max(len(controller.linear.outputs), 4)
    width = 4 + controller.state_size + n_outputs  # an output sample: [x, v]
    check_memory(
        (2 * grid.n_steps + 1) * (7 + n_outputs)  # the half-step tables
        + grid.n_steps * (4 + controller.state_size + 27)  # the steps' data
        + (grid.n_out + 1) * (width + 6 + n_outputs)  # the samples, τ, the output tables
        + (grid.n_steps * grid.up * width if grid.down > 1 else 0),  # every sub-step point
        f"a {options.duration:g} s run on a {grid.step:.3g} s step with outputs every "
        f"{options.output_step:.3g} s",
        "duration, output_step or [solver] step",
    )
    half_key = ("half", grid.step, grid.n_steps)
    half_times = cached_table(half_key, grid.half_step_times)
    out_key = ("out", grid.output_step, grid.n_out)
    out_times = cached_table(out_key, grid.output_times)
    reference_half, drive_half, zero_signals = reference_table(
        controller, reference, half_key, half_times
    )
    reference_out, drive_out, _ = reference_table(controller, reference, out_key, out_times)
    tables = ContinuousTables(
        np.array([plant.mgL, plant.I, plant.J, plant.K]),
        disturbances.velocity_matrix(),
        coulomb_or_none(disturbances),
        disturbance_table(disturbances, half_key, half_times),
        reference_half,
        drive_half,
    )
    parts = kernel_controller(controller, options.torque_limit, options.motor)
    bound = options.solver.state_bound
    steps = ContinuousGrid(grid.n_steps, bound)
    x0 = closed_loop_start(initial_state, reference, controller)
    model = plant if options.model is None else options.model
    split = kernel_split(
        controller,
        model,
        plant.I,
        tables.visc,
        x0,
        reference_half[0],
        grid.step,
        grid.up,
        reference_weights(zero_signals),
    )
    announce(kernel.KERNELS[controller.law], "single-run")
    steps_data, status, done = kernel.KERNELS[controller.law](x0, steps, tables, parts, split)
    emitted = min(grid.n_out + 1, (done * grid.up) // grid.down + 1)
    data = steps_data[:done]
    states = continuous_outputs(data, x0[:PLANT_STATES], split.dense_plant, grid.up, grid.down,
                                np.empty((emitted, PLANT_STATES)))  # fmt: skip
    derived = _DerivedOutputs(data, x0, split, controller, grid.up, grid.down, emitted,
                              reference_out, drive_out, parts)  # fmt: skip
    message, failure_time = "", None
    if status != kernel.STATUS_OK:
        failure_time = float(emitted * options.output_step)
        message = divergence_message(status, failure_time, bound)
    return SimulationResult(
        t=out_times[:emitted],
        q=states[:emitted, 0],
        theta=states[:emitted, 1],
        q_dot=states[:emitted, 2],
        theta_dot=states[:emitted, 3],
        tau=derived.deferred(0),
        reference=reference_out[:emitted].T,
        controller_states=derived.deferred(1),
        controller_labels=controller.linear.states,
        delta_tilde=derived.deferred(2),
        status=Status.OK if failure_time is None else Status.DIVERGED,
        message=message,
        failure_time=failure_time,
        name=options.name,
    )
