"""From a scenario to the parts an engine runs: its controller (certified) and its
run options. No engine is imported here."""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

from ..control.base import Controller
from ..control.eid import eid_controller
from ..control.eid_observer import observer_eid_controller
from ..control.registry import build_controller
from ..design.eid import EIDSettings
from ..design.observer_eid import (
    ObserverEIDDesign,
    ObserverEIDSettings,
)
from ..errors import ParameterError
from .parts import RunOptions

if TYPE_CHECKING:
    from ..design.eid import EIDDesign
    from ..scenario import Scenario


def require_scenario(scenario: object, what: str) -> None:
    """Refuse anything but a scenario, with a hint (``what``: the function's name)."""
    if not all(hasattr(scenario, name) for name in ("true_plant", "digital", "controller")):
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
        return controller_of(scenario), ""
    design = scenario.design
    override = scenario.allow_uncertified if allow_uncertified is None else allow_uncertified
    certificate = scenario.certificate
    if not certificate.certified and not override:
        reasons = "; ".join(certificate.failures())
        return None, f"design refused: {reasons} (pass allow_uncertified to simulate anyway)"
    return cached_eid_controller(design), ""


_CONTROLLERS: weakref.WeakKeyDictionary[EIDDesign | ObserverEIDDesign, Controller] = (
    weakref.WeakKeyDictionary()
)


def cached_eid_controller(design: EIDDesign | ObserverEIDDesign) -> Controller:
    """The EID controller of ``design`` (the tracker's or the Kalman estimator's), built
    once per design object. The engines cache their integrator's coefficients per
    controller object, so a new controller each run recomputed them: 90 ms of each
    ``tracking-observer`` run."""
    if design not in _CONTROLLERS:
        _CONTROLLERS[design] = (
            observer_eid_controller(design) if isinstance(design, ObserverEIDDesign)
            else eid_controller(design)
        )
    return _CONTROLLERS[design]


def controller_of(scenario: Scenario) -> Controller:
    """The registered controller of ``scenario.controller``, designed from
    ``scenario.nominal`` for the scenario's loop (no certificate check)."""
    return build_controller(scenario.nominal, scenario.controller, scenario.design_context)


def run_options(scenario: Scenario) -> RunOptions:
    """The engines' :class:`RunOptions` of ``scenario``."""
    return RunOptions(
        duration=scenario.duration,
        output_step=scenario.output_step,
        torque_limit=scenario.torque_limit,
        solver=scenario.solver,
        name=scenario.name,
        model=scenario.plant,
        motor=scenario.actuator.motor,
    )
