"""The EID controller of an n-link arm: each joint's single-link EID linear part
and one coupled law (:mod:`flexjoint.control.arm_base`).

- Tracker estimator (the paper's): the tracker (13), observer (19), estimate
  (32), filter (33) and laws (35), (41) per joint, through the arm's converter.
- Kalman derivatives (``derivatives = "kalman"``): the tracker chain with each
  joint's tracker replaced by a Kalman filter (:mod:`flexjoint.control.arm_kalman`).
- Kalman estimator (``estimator = "observer"``): each joint's Kalman filter,
  filtered disturbance estimates and feedback
  (:mod:`flexjoint.control.eid_observer`), reading the joint's normalised
  gravity ``g̃_i`` of the measured angles, with the linear law and the motor
  feed-forward through the arm's inverse dynamics.

The controller reads only the link and motor angles.
"""

from __future__ import annotations

import numpy as np

from ..design.arm_eid import ArmEIDDesign, chain_plant
from ..design.eid import EIDDesign
from ..design.observer_eid import CONTROLLER_OUTPUTS, ObserverEIDDesign
from ..errors import ParameterError
from .arm_base import ArmController, ArmLaw, drop_estimate, stack_chains
from .arm_kalman import arm_kalman_controller
from .eid import LINEAR_OUTPUTS, eid_controller
from .eid_observer import observer_eid_controller

ESTIMATE = LINEAR_OUTPUTS.index("delta_tilde")


def arm_eid_controller(design: ArmEIDDesign, use_estimate: bool = True) -> ArmController:
    """The position-only EID controller of an arm ``design``.

    ``use_estimate=False`` drops δ̃ from every ``u_e`` (the observer-based LQR
    alone), the comparison the EID estimate is judged against (tracker estimator
    only).
    """
    if design.estimator == "observer":
        if not use_estimate:
            raise ParameterError(
                "use_estimate=False is defined for the tracker estimator only"
            )
        return _kalman_controller(design)
    if design.derivatives == "kalman":
        return arm_kalman_controller(design, use_estimate)
    chains = [eid_controller(c) for c in design.chains if isinstance(c, EIDDesign)]
    controller = stack_chains(
        "eid" if use_estimate else "eid-no-estimate", design.nominal, chains,
        ArmLaw.CONVERTER, decoupling=design.decoupling, estimate_output=ESTIMATE,
    )  # fmt: skip
    if not use_estimate:
        drop_estimate(controller, 8)  # after the tracker and the observer
    return controller


def _kalman_controller(design: ArmEIDDesign) -> ArmController:
    chains = [observer_eid_controller(c) for c in design.chains
              if isinstance(c, ObserverEIDDesign)]
    weights = np.array([chain.feedforward.coefficients[0] for chain in chains  # type: ignore[union-attr]
                        ])
    moments = [chain_plant(design.nominal, i).mgL for i in range(design.nominal.n)]
    scale = np.array([1.0 / m if m > 0.0 else 0.0 for m in moments])  # g = 0: no gravity
    return stack_chains(
        "eid", design.nominal, chains, ArmLaw.LINEAR, feedforward=weights,
        estimate_output=CONTROLLER_OUTPUTS.index("d_tilde"), gravity_scale=scale,
    )  # fmt: skip
