"""From a scenario to the parts an engine runs: its controller (certified), initial
state and the checks and helpers every engine shares. No engine is imported here."""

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
from ..errors import FlexjointWarning, ParameterError
from . import kernel

if TYPE_CHECKING:
    from ..design.eid import EIDDesign
    from ..scenario import Scenario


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
    return cached_eid_controller(design), ""


def design_certificate(scenario: Scenario) -> StabilityCertificate | ObserverCertificate:
    """The certificate of an EID scenario's design: (45)-(47) for the tracker, the
    loop check at the scenario's sample time for the Kalman estimator."""
    design = scenario.design
    if isinstance(design, ObserverEIDDesign):
        return observer_certificate(design, scenario.loop_check)
    return design.certificate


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


def cached_eid_controller(design: EIDDesign) -> Controller:
    """The EID controller of ``design``, built once per design object."""
    if design not in _CONTROLLERS:
        _CONTROLLERS[design] = eid_controller(design)
    return _CONTROLLERS[design]


def estimate_series(controller: Controller, outputs: NDArray[np.float64]) -> NDArray[np.float64]:
    """The disturbance-estimate output (δ̃ for EID), NaN if the controller has none."""
    if controller.estimate_output is None:
        return np.full(outputs.shape[0], np.nan)
    return np.ascontiguousarray(
        outputs[:, controller.linear.outputs.index(controller.estimate_output)]
    )


def initial_state(scenario: Scenario, controller: Controller) -> NDArray[np.float64]:
    """Plant state at t = 0 followed by the controller's initial state."""
    plant0 = scenario.initial_state.as_array()
    reference0 = scenario.reference.evaluate(0.0)[:, 0]
    return np.concatenate([plant0, controller.initial_state(plant0[0], plant0[1], reference0)])
