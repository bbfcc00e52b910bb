"""From a scenario to the parts an engine runs: its controller (certified) and its
run options. No engine is imported here."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..control.base import Controller
from ..control.eid import eid_controller
from ..control.registry import build_controller, design_controller
from ..design.eid import EIDDesign, EIDSettings
from ..design.observer_eid import (
    ObserverEIDSettings,
)
from ..errors import DesignError, ParameterError, ScenarioError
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




NO_ESTIMATE = "eid-no-estimate"
"""The name of EID without its estimate, for every n (an arm's:
:func:`~flexjoint.sim.arm_dispatch.arm_controller`)."""


def without_estimate(scenario: Scenario, allow_uncertified: bool | None = None) -> Controller:
    """A single link's EID controller with δ̃ left out of ``u_e`` (35)
    (:func:`~flexjoint.control.eid.eid_controller`), refused as the design is.

    Raises
    ------
    ScenarioError
        If the scenario's controller is not the tracker's EID design.
    DesignError
        If the design fails its certificate (unless allowed).
    """
    if not isinstance(scenario.controller, EIDSettings):
        raise ScenarioError(
            f"{NO_ESTIMATE} leaves δ̃ out of the tracker design's u_e (35); "
            f"{scenario.name}'s controller is {scenario.controller.type!r}"
            + (" with the Kalman estimator" if isinstance(scenario.controller,
                                                     ObserverEIDSettings) else "")
        )  # fmt: skip
    controller, refusal = scenario_controller(scenario, allow_uncertified)
    if controller is None:
        raise DesignError(refusal)
    design = scenario.design
    assert isinstance(design, EIDDesign)
    return eid_controller(design, use_estimate=False)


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
