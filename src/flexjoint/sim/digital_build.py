"""From a scenario to its digital controller: discretised at Ts, its sampled loop
checked on the nominal plant when it is built (:mod:`flexjoint.control.loop_check`)."""

from __future__ import annotations

import dataclasses
import warnings
from typing import TYPE_CHECKING

from ..control.arm_digital import ArmDigitalController
from ..control.base import Controller
from ..control.digital import DigitalController, DigitalSettings
from ..control.discretize import Discretization
from ..control.loop_check import LoopVerdict, check_loop
from ..errors import DesignError, FlexjointWarning, ParameterError, ScenarioError
from .arm_digital_build import arm_digital_controller
from .assembly import require_scenario, scenario_controller

if TYPE_CHECKING:
    from ..scenario import Scenario


def digital_controller(
    scenario: Scenario,
    sample_time: float | None = None,
    *,
    allow_uncertified: bool | None = None,
) -> DigitalController | ArmDigitalController:
    """The controller of ``scenario`` as a digital loop at ``sample_time``.

    Use ``ctrl.reset(q0, theta0)``, then ``tau = ctrl.step(q, theta)`` once per
    sample; see :class:`~flexjoint.control.digital.DigitalController`.

    The sampled loop on the nominal plant is checked at Ts when the controller
    is built. Without a ``[controller] discretization`` (a scenario with no
    ``digital``) the first of zoh, foh and tustin whose loop works is used.

    Parameters
    ----------
    scenario : Scenario
        Design, reference, actuator limits and (``scenario.digital``) the
        discretisation, delay and anti-windup rule.
    sample_time : float, optional
        Ts, s; overrides ``scenario.digital.sample_time``. Required if the
        scenario has no ``digital``.
    allow_uncertified : bool, optional
        Build the controller even if its certificate fails or its sampled loop
        cannot work (:mod:`~flexjoint.control.loop_check`).

    Raises
    ------
    ParameterError
        For a missing or bad sample time, or a controller that reads velocities.
    DesignError
        For an EID design refused by its certificate, or a discretisation whose
        sampled loop is unstable (the message names those that work).

    An arm scenario gives its arm controller
    (:func:`~flexjoint.sim.arm_digital_build.arm_digital_controller`), with the
    scenario's sample time (unless ``sample_time``) and computation delay, as its
    own runs use: ``reset`` and ``step`` then take one angle per joint.
    """
    require_scenario(scenario, "digital_controller")
    if scenario.is_arm:
        Ts = scenario.sample_time if sample_time is None else sample_time
        if Ts is None:
            raise ParameterError(
                f"scenario {scenario.name!r} has no [controller] sample_time; pass a sample time"
            )
        override = scenario.allow_uncertified if allow_uncertified is None else allow_uncertified
        if not override and not scenario.arm_design.certified:
            raise DesignError(f"{scenario.name}: a chain's design fails its certificate")
        return arm_digital_controller(scenario, Ts, allow_unworkable=bool(override))
    return link_digital_controller(scenario, sample_time, allow_uncertified=allow_uncertified)


def link_digital_controller(
    scenario: Scenario,
    sample_time: float | None = None,
    *,
    allow_uncertified: bool | None = None,
    controller: Controller | None = None,
) -> DigitalController:
    """:func:`digital_controller` of a single link (``scenario.n == 1`` in the link's
    layout), typed as its :class:`DigitalController`; ``controller`` replaces the
    scenario's (its loop checked the same way)."""
    require_scenario(scenario, "digital_controller")
    settings = digital_settings(scenario, sample_time)
    if controller is None:
        controller, refusal = scenario_controller(scenario, allow_uncertified)
        if controller is None:
            raise DesignError(refusal)
    override = scenario.allow_uncertified if allow_uncertified is None else allow_uncertified
    # without a [controller] discretization: the first method whose loop works at Ts
    given = settings.discretization if scenario.digital is not None else None
    methods = (given,) if given is not None else tuple(Discretization)
    verdicts: dict[Discretization, LoopVerdict] = {}
    for i, method in enumerate(methods):
        try:
            ctrl = _build(
                scenario, controller, dataclasses.replace(settings, discretization=method)
            )
        except ParameterError:
            if i == 0:  # zoh fails only for reasons no other method escapes
                raise
            continue  # tustin with held inputs
        verdicts[method] = check_loop(ctrl, scenario.nominal, scenario.duration)
        if not verdicts[method].unworkable or override:
            _warn_locally_unstable(verdicts[method], method, settings.sample_time)
            return ctrl
    raise DesignError(_unworkable(scenario, controller, settings, verdicts))


def _build(
    scenario: Scenario, controller: Controller, settings: DigitalSettings
) -> DigitalController:
    return DigitalController(
        controller,
        scenario.references[0],
        settings,
        torque_limit=scenario.torque_limit,
        rate_limit=scenario.actuator.rate_limit,
    )


def _warn_locally_unstable(verdict: LoopVerdict, method: Discretization, Ts: float) -> None:
    if not verdict.stable:
        warnings.warn(
            f"the {method.value} loop at Ts = {Ts:g} s is locally unstable at "
            f"{verdict.unstable_fraction:.0%} of the points along the reference (spectral "
            f"radius up to {verdict.spectral_radius:.6f} near q = {verdict.angle:.3f} rad)",
            FlexjointWarning,
            stacklevel=3,
        )


def _unworkable(
    scenario: Scenario,
    controller: Controller,
    settings: DigitalSettings,
    verdicts: dict[Discretization, LoopVerdict],
) -> str:
    """The refusal: what fails, and which discretisations work at this sample time."""
    Ts = settings.sample_time
    failed = ", ".join(
        f"{m.value} (spectral radius {v.spectral_radius:.6f})" for m, v in verdicts.items()
    )
    working = []
    for method in Discretization:
        if method in verdicts:
            continue
        try:
            trial = _build(
                scenario, controller, dataclasses.replace(settings, discretization=method)
            )
        except ParameterError:
            continue
        if not check_loop(trial, scenario.nominal, scenario.duration).unworkable:
            working.append(method.value)
    hint = (
        f"set [controller] discretization = {working[0]!r} ({', '.join(working)} work at this Ts)"
        if working
        else "lower the sample time"
    )
    return (
        f"the sampled loop of {controller.name!r} at Ts = {Ts:g} s is unstable on the nominal "
        f"plant with {failed}; {hint}, or pass allow_uncertified to build it anyway"
    )


def digital_settings(scenario: Scenario, sample_time: float | None) -> DigitalSettings:
    """The scenario's digital-loop settings, ``sample_time`` (s) overriding its own."""
    settings = _requested(scenario, sample_time)
    if settings.sample_time > scenario.duration:
        raise ParameterError(
            f"controller.sample_time ({settings.sample_time:g} s) must not exceed the duration "
            f"({scenario.duration:g} s): the run would hold one sample"
        )
    return settings


def _requested(scenario: Scenario, sample_time: float | None) -> DigitalSettings:
    if sample_time is not None:
        base = scenario.digital or DigitalSettings(sample_time)
        return dataclasses.replace(base, sample_time=sample_time)
    if scenario.digital is None:
        raise ScenarioError(
            f"scenario {scenario.name!r} has no [controller] sample_time; pass a sample time"
        )
    return scenario.digital
