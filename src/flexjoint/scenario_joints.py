"""The per-joint fields of a :class:`~flexjoint.scenario.Scenario` whose plant is an
n-link arm: checked and normalised to one entry per joint.

A single link's scenario holds one reference, one initial state and one set of
disturbances; an arm's hold a tuple of them, one per joint, in joint order (base
first). This module validates the arm's form; the fields shared by every
scenario are checked by :class:`~flexjoint.scenario.Scenario` itself.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ._schema import describe
from ._validation import finite, in_range
from .control.digital import MEASUREMENT_BOUND, AntiWindup, DigitalSettings
from .design.eid import EIDSettings
from .design.kalman import KalmanWeights
from .design.observer_eid import ObserverEIDSettings
from .errors import ScenarioError
from .model.actuator import ActuatorDynamics
from .model.arm import JOINT_FIELDS, LINK_FIELDS, ArmParameters, ArmPerturbation
from .model.disturbance import Disturbances
from .model.plant import InitialState
from .reference import Reference

UNCERTAIN_FIELDS = LINK_FIELDS + JOINT_FIELDS
"""Parameters an arm's Monte Carlo box can draw, for every link and joint."""

PER_JOINT: dict[str, type] = {
    "reference": Reference,
    "initial_state": InitialState,
    "disturbances": Disturbances,
    "controller": object,
}
"""The fields that hold one entry per joint on an arm, and each entry's type."""


def joint_fields(
    arm: ArmParameters,
    fields: Mapping[str, Any],
) -> dict[str, Any]:
    """The per-joint fields of an arm scenario as tuples of ``arm.n`` entries, the
    uncertainty box checked; raises :class:`ScenarioError` naming the field.

    A single entry (not a tuple) of :data:`PER_JOINT`'s fields applies to every
    joint, as a shared ``[controller]`` table does in a file.
    """
    n = arm.n
    out: dict[str, Any] = {}
    for name, kind in PER_JOINT.items():
        value = fields[name]
        items = tuple(value) if isinstance(value, tuple | list) else (value,) * n
        if len(items) != n:
            raise ScenarioError(
                f"Scenario.{name} must hold one entry per joint ({n} joints), got {len(items)}"
            )
        for i, item in enumerate(items):
            if not isinstance(item, kind):
                raise ScenarioError(
                    f"Scenario.{name}[{i}] must be {kind.__name__}, got {describe(item)}"
                )
        out[name] = items
    for i, settings in enumerate(out["controller"]):
        if not isinstance(settings, EIDSettings | ObserverEIDSettings):
            raise ScenarioError(
                f"Scenario.controller[{i}] must be EIDSettings or ObserverEIDSettings on an "
                f"arm (the baselines run through flexjoint compare), got {describe(settings)}"
            )
    if not isinstance(fields["perturbation"], ArmPerturbation):
        raise ScenarioError(
            f"Scenario.perturbation must be ArmPerturbation for an arm plant, got "
            f"{describe(fields['perturbation'])}"
        )
    derivatives = fields["derivatives"]
    if derivatives is not None and not isinstance(derivatives, KalmanWeights):
        raise ScenarioError(
            f"Scenario.derivatives must be KalmanWeights or None, got {describe(derivatives)}"
        )
    out["uncertainty"] = arm_box(fields["uncertainty"])
    _check_loop(fields["actuator"], fields["digital"])
    return out


def _check_loop(actuator: ActuatorDynamics, digital: DigitalSettings | None) -> None:
    """What an arm's engines do not model, refused rather than ignored."""
    if actuator.rate_limit != math.inf or actuator.time_constant != 0.0:
        raise ScenarioError(
            "actuator.rate_limit and actuator.time_constant act on a single link's torque; "
            "an arm's engines apply its torque limit and DC motor only"
        )
    if digital is None:
        return
    if digital.anti_windup is not AntiWindup.NONE:
        raise ScenarioError(
            f"controller.anti_windup = {digital.anti_windup.value!r} is a single link's "
            "digital loop; an arm's controller is fed the demanded torque (none)"
        )
    if digital.measurement_bound != MEASUREMENT_BOUND:
        raise ScenarioError(
            f"controller.measurement_bound: an arm's digital loop treats readings beyond "
            f"{MEASUREMENT_BOUND:g} rad as corrupt, got {digital.measurement_bound:g}"
        )


def arm_box(box: object) -> dict[str, float] | None:
    """An arm's Monte Carlo box: ± relative fraction in [0, 0.9] per
    :data:`UNCERTAIN_FIELDS` key (``None`` or an empty mapping: no box)."""
    if box is None:
        return None
    if not isinstance(box, Mapping):
        raise ScenarioError(
            "Scenario.uncertainty of an arm must be a mapping of "
            f"{', '.join(UNCERTAIN_FIELDS)} to relative fractions, got {describe(box)}"
        )
    checked = {}
    for key, value in box.items():
        if key not in UNCERTAIN_FIELDS:
            raise ScenarioError(
                f"uncertainty.{key} is not an arm parameter; allowed: "
                f"{', '.join(UNCERTAIN_FIELDS)}"
            )
        where = f"uncertainty.{key}"
        checked[key] = in_range(where, finite(where, value), 0.0, 0.9)
    return checked or None
