"""The continuous-time engine: the true plant under any controller, compiled RK4."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..control.base import Controller
from . import kernel
from .assembly import (
    divergence_message,
    estimate_series,
    initial_state,
    kernel_controller,
    warn_unresolved,
)
from .budget import check_memory
from .result import SimulationResult, Status

if TYPE_CHECKING:
    from ..scenario import Scenario


def run_controller(scenario: Scenario, controller: Controller) -> SimulationResult:
    """Simulate the true plant of ``scenario`` under any ``controller``.

    The engine of :func:`~flexjoint.sim.dispatch.simulate`, with no certificate check: use it for
    the baselines or a hand-built :class:`~flexjoint.control.base.Controller`.
    """
    plant = scenario.true_plant
    spring = float(np.sqrt(plant.K / plant.I + plant.K / plant.J))
    fastest = max(controller.fastest_mode, spring)
    grid = scenario.solver.grid(scenario.output_step, fastest, scenario.duration)
    warn_unresolved(scenario, grid.step)
    outputs = max(len(controller.linear.outputs), 4)
    check_memory(
        (2 * grid.n_steps + 1) * (7 + controller.state_size + outputs)
        + (grid.n_out + 1) * (4 + controller.state_size + 6 + 2 * outputs),
        f"a {scenario.duration:g} s run on a {grid.step:.3g} s RK4 step with outputs every "
        f"{scenario.output_step:.3g} s",
        "duration, output_step or [solver] step",
    )
    half_times, out_times = grid.half_step_times(), grid.output_times()
    reference_half = scenario.reference.evaluate(half_times)
    reference_out = scenario.reference.evaluate(out_times)
    tables = (
        np.array([plant.mgL, plant.I, plant.J, plant.K]),
        scenario.disturbances.velocity_matrix(),
        np.ascontiguousarray(scenario.disturbances.time_signals(half_times)),
        np.ascontiguousarray(reference_half.T),
        controller.state_drive(reference_half),
        controller.output_drive(reference_half),
        np.ascontiguousarray(reference_out.T),
        controller.output_drive(reference_out),
    )
    parts = kernel_controller(controller, scenario.torque_limit)
    steps = (grid.step, grid.n_steps, grid.up, grid.down, grid.n_out, scenario.solver.state_bound)
    states, tau, outputs, status, emitted = kernel.KERNELS[controller.law](
        initial_state(scenario, controller), steps, tables, parts
    )
    message, failure_time = "", None
    if status != kernel.STATUS_OK:
        failure_time = float(emitted * scenario.output_step)
        message = divergence_message(status, failure_time, scenario.solver.state_bound)
    xc = states[:emitted, 4:]
    return SimulationResult(
        t=out_times[:emitted],
        q=states[:emitted, 0],
        theta=states[:emitted, 1],
        q_dot=states[:emitted, 2],
        theta_dot=states[:emitted, 3],
        tau=tau[:emitted],
        reference=reference_out[:, :emitted],
        controller_states=xc,
        controller_labels=controller.linear.states,
        delta_tilde=estimate_series(controller, outputs[:emitted]),
        status=Status.OK if failure_time is None else Status.DIVERGED,
        message=message,
        failure_time=failure_time,
        name=scenario.name,
    )


