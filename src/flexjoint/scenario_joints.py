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
from .control.digital import AntiWindup, DigitalSettings
from .design.eid import EIDSettings
from .design.kalman import KalmanWeights
from .design.observer_eid import ObserverEIDSettings
from .errors import ScenarioError
from .model.actuator import ActuatorDynamics
from .model.arm import ArmParameters, ArmPerturbation
from .model.disturbance import Disturbances
from .model.plant import InitialState
from .model.uncertainty import ARM_KEYS, ArmBox
from .reference import Reference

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
    out["uncertainty"] = arm_box(fields["uncertainty"], n)
    actuator, digital = fields["actuator"], fields["digital"]
    if isinstance(actuator, ActuatorDynamics) and isinstance(digital, DigitalSettings | None):
        _check_loop(actuator, digital)  # other types: the scenario's type check names them
    return out


def _check_loop(actuator: ActuatorDynamics, digital: DigitalSettings | None) -> None:
    """What an arm's engines do not model, refused rather than ignored."""
    if actuator.time_constant != 0.0:
        raise ScenarioError(
            "actuator.time_constant is a single link's first-order torque lag; an arm's "
            "drive dynamics are its DC motor ([actuator.motor])"
        )
    if actuator.rate_limit != math.inf and digital is None:
        raise ScenarioError(
            "actuator.rate_limit acts per sample of a digital loop: give [controller] "
            "sample_time"
        )
    if digital is not None and digital.anti_windup is AntiWindup.CONDITIONAL:
        raise ScenarioError(
            "controller.anti_windup = 'conditional' holds one torque's estimate while its "
            "update pushes that torque past the limit; an arm's converter (15) mixes every "
            "joint's estimate into each torque (use 'applied-input')"
        )


def arm_box(box: object, joints: int) -> ArmBox | None:
    """An arm's Monte Carlo box (:class:`~flexjoint.model.uncertainty.ArmBox`) from an
    ``ArmBox`` or a mapping of ± relative fractions (``None`` or empty: no box)."""
    if box is None:
        return None
    if isinstance(box, ArmBox):
        if box.joints != joints:
            raise ScenarioError(
                f"Scenario.uncertainty is a box of {box.joints} joints; the arm has {joints}"
            )
        return box if box else None
    if not isinstance(box, Mapping):
        raise ScenarioError(
            "Scenario.uncertainty of an arm must be an ArmBox or a mapping of "
            f"{', '.join(ARM_KEYS)} to relative fractions, got {describe(box)}"
        )
    checked = ArmBox.of(box, joints)
    return checked if checked else None
