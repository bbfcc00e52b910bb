"""From a scenario to the parts an engine runs: its controller (certified) and its
run options. No engine is imported here."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..control.base import Controller
from ..control.registry import build_controller, design_controller
from ..design.eid import EIDSettings
from ..design.observer_eid import (
    ObserverEIDSettings,
)
from ..errors import ParameterError
from .parts import RunOptions

if TYPE_CHECKING:
    from ..scenario import Scenario


def require_scenario(scenario: object, what: str) -> None:
    """Refuse anything but a scenario, with a hint (``what``: the function's name)."""
    from ..scenario import Scenario

    if not isinstance(scenario, Scenario):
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
    return design_controller(design), ""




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
        model=scenario.nominal,
        motor=scenario.actuator.motor,
    )
