"""Continuous-time simulation of the uncertain plant under the EID controller."""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..control.eid import EIDController
from . import kernel
from .result import SimulationResult, Status

if TYPE_CHECKING:
    from ..design.eid import EIDDesign
    from ..scenario import Scenario


def simulate(scenario: Scenario, *, allow_uncertified: bool | None = None) -> SimulationResult:
    """Simulate ``scenario``: its true plant under the EID controller of its nominal design.

    Parameters
    ----------
    scenario : Scenario
        Plant, disturbances, reference, controller settings, duration and grid.
    allow_uncertified : bool, optional
        Override of ``scenario.allow_uncertified``: simulate a design whose
        stability certificate fails instead of refusing it.

    Returns
    -------
    SimulationResult
        Samples every ``scenario.output_step`` s. Status is ``REFUSED`` (no
        samples) for an uncertified design without override, ``DIVERGED`` (samples
        up to the failure) if the plant state left ``solver.state_bound`` or
        became non-finite.

    Notes
    -----
    Fixed-step RK4 (compiled) on the 4 plant + 8 + n_f controller states; the
    outputs between RK4 nodes are cubic Hermite interpolants, of the same
    order as the method, and the torque is re-evaluated from the interpolated
    state. See :class:`~flexjoint.sim.options.SolverOptions`.
    """
    design = scenario.design
    override = scenario.allow_uncertified if allow_uncertified is None else allow_uncertified
    certificate = design.certificate
    if not certificate.certified and not override:
        return SimulationResult.refused(
            "design refused: "
            + "; ".join(certificate.failures())
            + " (pass allow_uncertified to simulate anyway)",
            name=scenario.name,
        )
    controller = _controller(design)
    plant = scenario.true_plant
    spring = float(np.sqrt(plant.K / plant.I + plant.K / plant.J))
    fastest = max(controller.fastest_mode, spring)
    grid = scenario.solver.grid(scenario.output_step, fastest, scenario.duration)
    half_times, out_times = grid.half_step_times(), grid.output_times()
    reference_half = scenario.reference.evaluate(half_times)
    reference_out = scenario.reference.evaluate(out_times)
    # rows 0-3 of the reference drive the linear part; rows 2 and 4 the converter
    drive = (controller.linear.B[:, 1:] @ reference_half[:4]).T
    states, tau, delta_tilde, status, emitted = kernel.integrate(
        _initial_state(scenario, controller),
        grid.step,
        grid.n_steps,
        grid.up,
        grid.down,
        grid.n_out,
        np.array([plant.mgL, plant.I, plant.J, plant.K]),
        scenario.disturbances.velocity_matrix(),
        np.ascontiguousarray(scenario.disturbances.time_signals(half_times)),
        np.ascontiguousarray(reference_half[[2, 4]]),
        np.ascontiguousarray(drive),
        np.ascontiguousarray(reference_out[[2, 4]]),
        controller.block_transposed,
        controller.state_size,
        controller.converter_constants,
        float(scenario.torque_limit),
        scenario.solver.state_bound,
    )
    message, failure_time = "", None
    if status != kernel.STATUS_OK:
        failure_time = float(emitted * scenario.output_step)
        why = (
            "a state became non-finite"
            if status == kernel.STATUS_NONFINITE
            else f"|q|, |theta|, |q_dot| or |theta_dot| exceeded {scenario.solver.state_bound:g}"
        )
        message = f"diverged before t = {failure_time:.6g} s: {why}"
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
        delta_tilde=delta_tilde[:emitted],
        status=Status.OK if failure_time is None else Status.DIVERGED,
        message=message,
        failure_time=failure_time,
        name=scenario.name,
    )


_CONTROLLERS: weakref.WeakKeyDictionary[EIDDesign, EIDController] = weakref.WeakKeyDictionary()


def _controller(design: EIDDesign) -> EIDController:
    """The controller of ``design``, built once per design object."""
    if design not in _CONTROLLERS:
        _CONTROLLERS[design] = EIDController(design)
    return _CONTROLLERS[design]


def _initial_state(scenario: Scenario, controller: EIDController) -> NDArray[np.float64]:
    plant0 = scenario.initial_state.as_array()
    reference0 = scenario.reference.evaluate(0.0)[:, 0]
    return np.concatenate([plant0, controller.initial_state(plant0[0], reference0)])
