"""The continuous-time engine: a true plant under any controller, compiled RK4."""

from __future__ import annotations

import numpy as np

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
    closed_loop_start,
    divergence_message,
    estimate_series,
    kernel_controller,
    warn_unresolved,
)
from .parts import RunOptions
from .result import SimulationResult, Status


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
    Fixed-step RK4 (compiled) on the 4 plant + n_c controller states; the
    outputs between RK4 nodes are cubic Hermite interpolants, of the same
    order as the method, and the torque is re-evaluated from the interpolated
    state. The step resolves the controller's fastest mode and the plant's
    spring (:class:`~flexjoint.solver.SolverOptions`).
    """
    fastest = max(controller.fastest_mode, plant.spring_frequency)
    grid = options.solver.grid(options.output_step, fastest, options.duration)
    warn_unresolved(disturbances, reference, grid.step)
    outputs = max(len(controller.linear.outputs), 4)
    check_memory(
        (2 * grid.n_steps + 1) * (7 + controller.state_size + outputs)
        + (grid.n_out + 1) * (4 + controller.state_size + 6 + 2 * outputs),
        f"a {options.duration:g} s run on a {grid.step:.3g} s RK4 step with outputs every "
        f"{options.output_step:.3g} s",
        "duration, output_step or [solver] step",
    )
    half_times, out_times = grid.half_step_times(), grid.output_times()
    reference_half = reference.evaluate(half_times)
    reference_out = reference.evaluate(out_times)
    tables = ContinuousTables(
        np.array([plant.mgL, plant.I, plant.J, plant.K]),
        disturbances.velocity_matrix(),
        np.ascontiguousarray(disturbances.time_signals(half_times)),
        np.ascontiguousarray(reference_half.T),
        controller.state_drive(reference_half),
        controller.output_drive(reference_half),
        np.ascontiguousarray(reference_out.T),
        controller.output_drive(reference_out),
    )
    parts = kernel_controller(controller, options.torque_limit)
    bound = options.solver.state_bound
    steps = ContinuousGrid(grid.step, grid.n_steps, grid.up, grid.down, grid.n_out, bound)
    states, tau, outputs, status, emitted = kernel.KERNELS[controller.law](
        closed_loop_start(initial_state, reference, controller), steps, tables, parts
    )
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
        tau=tau[:emitted],
        reference=reference_out[:, :emitted],
        controller_states=states[:emitted, 4:],
        controller_labels=controller.linear.states,
        delta_tilde=estimate_series(controller, outputs[:emitted]),
        status=Status.OK if failure_time is None else Status.DIVERGED,
        message=message,
        failure_time=failure_time,
        name=options.name,
    )
