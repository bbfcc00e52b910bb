"""Continuous-time simulation of the uncertain plant under the EID controller."""

from __future__ import annotations

import warnings
import weakref
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..control.base import Controller
from ..control.eid import eid_controller
from ..control.registry import build_controller
from ..design.certificate import StabilityCertificate
from ..design.eid import EIDSettings
from ..design.observer_eid import (
    ObserverCertificate,
    ObserverEIDDesign,
    ObserverEIDSettings,
    observer_certificate,
)
from ..errors import FlexjointWarning, ParameterError, ScenarioError
from . import kernel
from .budget import check_memory
from .result import SimulationResult, Status

if TYPE_CHECKING:
    from ..design.eid import EIDDesign
    from ..scenario import Scenario


def simulate(scenario: Scenario, *, allow_uncertified: bool | None = None) -> SimulationResult:
    """Simulate ``scenario``: its true plant under its controller, designed from the nominal.

    An EID design is checked against its certificate first; the baselines
    have none and run as designed. A scenario with ``sampling`` (``[controller]
    sample_time``) runs the digital controller in the sampled-data engine
    (:func:`~flexjoint.sim.sampled.simulate_sampled`).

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
        Samples every ``scenario.output_step`` s (at the sample instants for a
        digital controller). Status is ``REFUSED`` (no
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
    require_scenario(scenario, "simulate")
    if scenario.sampling is not None:
        from .sampled import simulate_sampled

        return simulate_sampled(scenario, allow_uncertified=allow_uncertified)
    if not (scenario.sensor.ideal and scenario.actuator.ideal):
        raise ScenarioError(
            f"scenario {scenario.name!r} has a sensor or actuator model, which only a digital "
            "controller reads: set [controller] sample_time (or --sample-time)"
        )
    controller, refusal = scenario_controller(scenario, allow_uncertified)
    if controller is None:
        return SimulationResult.refused(refusal, name=scenario.name)
    return run_controller(scenario, controller)


def warn_unresolved(scenario: Scenario, step: float) -> None:
    """Warn if a disturbance sinusoid is faster than the plant's integration ``step``
    resolves (ω·h > 1: RK4 no longer follows it, and above π it aliases)."""
    signals = (
        ("a disturbance", scenario.disturbances.max_frequency()),
        ("the reference", float(getattr(scenario.reference, "frequency", 0.0))),
    )
    for what, omega in signals:
        if omega * step > 1.0:
            warnings.warn(
                f"{what} at {omega:g} rad/s is faster than the {step:.3g} s integration "
                f"step resolves (omega*h = {omega * step:.3g} > 1); set a smaller [solver] step",
                FlexjointWarning,
                stacklevel=3,
            )


def require_scenario(scenario: object, what: str) -> None:
    """Refuse anything but a scenario, with a hint (``what``: the function's name)."""
    if not all(hasattr(scenario, name) for name in ("true_plant", "sampling", "controller")):
        hint = (
            f"; load it first: flexjoint.load_scenario({scenario!r})"
            if isinstance(scenario, str)
            else ""
        )
        raise ParameterError(
            f"{what} needs a flexjoint.Scenario, got {type(scenario).__name__}{hint}"
        )


def scenario_controller(
    scenario: Scenario, allow_uncertified: bool | None = None
) -> tuple[Controller | None, str]:
    """The controller of ``scenario``, or ``None`` and why an EID design is refused.

    An EID design must pass its certificate unless overridden (argument, else
    ``scenario.allow_uncertified``); the baselines have no certificate.
    """
    if not isinstance(scenario.controller, (EIDSettings, ObserverEIDSettings)):
        return build_controller(scenario), ""
    design = scenario.design
    override = scenario.allow_uncertified if allow_uncertified is None else allow_uncertified
    certificate = design_certificate(scenario)
    if not certificate.certified and not override:
        reasons = "; ".join(certificate.failures())
        return None, f"design refused: {reasons} (pass allow_uncertified to simulate anyway)"
    if isinstance(design, ObserverEIDDesign):
        return build_controller(scenario), ""
    return _controller(design), ""


def design_certificate(scenario: Scenario) -> StabilityCertificate | ObserverCertificate:
    """The certificate of an EID scenario's design: (45)-(47) for the tracker, the
    loop check at the scenario's sample time for the Kalman estimator."""
    design = scenario.design
    if isinstance(design, ObserverEIDDesign):
        return observer_certificate(design, scenario.loop_check)
    return design.certificate


def run_controller(scenario: Scenario, controller: Controller) -> SimulationResult:
    """Simulate the true plant of ``scenario`` under any ``controller``.

    The same engine as :func:`simulate` with no certificate check: use it for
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
        _initial_state(scenario, controller), steps, tables, parts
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
        delta_tilde=_estimate(controller, outputs[:emitted]),
        status=Status.OK if failure_time is None else Status.DIVERGED,
        message=message,
        failure_time=failure_time,
        name=scenario.name,
    )


def kernel_controller(controller: Controller, torque_limit: float) -> tuple[object, ...]:
    """The controller as the compiled kernels take it: ``(blockT, n_ctrl, n_meas, b_tau,
    law_params, tau_limit, n_features)``."""
    return (
        controller.block_transposed,
        controller.state_size,
        controller.n_meas,
        controller.b_tau,
        controller.law_params,
        float(torque_limit),
        controller.n_features,
    )


def divergence_message(status: int, failure_time: float, bound: float) -> str:
    """Why and when a run was stopped, for a kernel status other than OK."""
    why = (
        "a state became non-finite"
        if status == kernel.STATUS_NONFINITE
        else f"|q|, |theta|, |q_dot| or |theta_dot| exceeded {bound:g}"
    )
    return f"diverged before t = {failure_time:.6g} s: {why}"


_CONTROLLERS: weakref.WeakKeyDictionary[EIDDesign, Controller] = weakref.WeakKeyDictionary()


def _controller(design: EIDDesign) -> Controller:
    """The EID controller of ``design``, built once per design object."""
    if design not in _CONTROLLERS:
        _CONTROLLERS[design] = eid_controller(design)
    return _CONTROLLERS[design]


def _estimate(controller: Controller, outputs: NDArray[np.float64]) -> NDArray[np.float64]:
    """The disturbance-estimate output (δ̃ for EID), NaN if the controller has none."""
    if controller.estimate_output is None:
        return np.full(outputs.shape[0], np.nan)
    return np.ascontiguousarray(
        outputs[:, controller.linear.outputs.index(controller.estimate_output)]
    )


def _initial_state(scenario: Scenario, controller: Controller) -> NDArray[np.float64]:
    plant0 = scenario.initial_state.as_array()
    reference0 = scenario.reference.evaluate(0.0)[:, 0]
    return np.concatenate([plant0, controller.initial_state(plant0[0], plant0[1], reference0)])
