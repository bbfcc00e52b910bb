"""Baselines for arms: each joint's single-link PD or feedback-linearising controller
on that joint's chain, with the arm's coupled feed-forward or converter.

- ``pd``: Tomei's PD on every motor angle (:mod:`flexjoint.control.baselines.pd`)
  with the feed-forward ``k_p θ_d + k_d θ̇_d + τ_d`` through the nominal arm's
  inverse dynamics (:func:`~flexjoint.control.arm_base.motor_reference`), which
  at rest is Tomei's gravity compensation.
- ``fl``: exact feedback linearisation of the nominal arm with the tracker's
  derivatives and the LQR (41)-(44) on each chain
  (:mod:`flexjoint.control.baselines.fl`), through the arm's converter: the EID
  controller without observer and estimate.
- ``eso``: the linear ADRC of each joint's chain (:mod:`flexjoint.control.baselines.eso`),
  decentralised: the coupling of the other joints is part of each joint's total
  disturbance, which its extended state observer estimates.
"""

from __future__ import annotations

import numpy as np

from ..design.arm_eid import chain_plant
from ..errors import ParameterError
from ..model.arm import ArmParameters
from .arm_base import ArmController, ArmLaw, stack_chains
from .baselines.eso import ESOSettings, eso_controller
from .baselines.fl import FLMeasurement, FLSettings, fl_controller
from .baselines.pd import PDSettings, pd_controller

ARM_PD = PDSettings(kp=215.4, kd=52.75, derivative_time_constant=0.01)
"""Best of a 10 × 10 grid (k_p in 1..1000, k_d in 0.3..100, log-spaced) on the two-link
presets' perturbed arms, by the worse joint's max |e| after 5 s: 0.035 rad on
``two-link-position`` and 0.016 rad on ``two-link-tracking``."""


def arm_pd_controller(nominal: ArmParameters, settings: PDSettings) -> ArmController:
    """Tomei's PD on every joint of ``nominal`` with the arm's inverse-dynamics feed-forward."""
    chains = [pd_controller(chain_plant(nominal, i), settings) for i in range(nominal.n)]
    weights = np.array([chain.feedforward.coefficients[0] for chain in chains  # type: ignore[union-attr]
                        ])
    return stack_chains("pd", nominal, chains, ArmLaw.LINEAR, feedforward=weights)


def arm_fl_controller(nominal: ArmParameters, settings: FLSettings) -> ArmController:
    """Feedback linearisation of ``nominal`` with the tracker's derivatives, per joint."""
    if settings.measurement is not FLMeasurement.TRACKER:
        raise ParameterError(
            "an arm's feedback-linearising baseline measures positions only: "
            "controller.measurement must be \"tracker\""
        )
    plants = [chain_plant(nominal, i) for i in range(nominal.n)]
    chains = [fl_controller(plant, settings) for plant in plants]
    decoupling = np.array([p.K / p.J for p in plants])
    return stack_chains("fl", nominal, chains, ArmLaw.CONVERTER, decoupling=decoupling)


def arm_eso_controller(nominal: ArmParameters, settings: ESOSettings) -> ArmController:
    """Each joint's linear ADRC on its chain of ``nominal``, with the linear law.

    Measured on the two-link presets (continuous, 20 s): no bandwidths of a 6 × 5 grid
    (ω_o 10..300, ω_c 0.5..8 rad/s) track both; the best, ω_o = 300, ω_c = 8, ends
    ``two-link-position`` 0.0011 rad off but ``two-link-tracking`` 5.6 rad off. The
    coupling through ``M(q)`` is faster than the observers it is left to."""
    chains = [eso_controller(chain_plant(nominal, i), settings) for i in range(nominal.n)]
    return stack_chains("eso", nominal, chains, ArmLaw.LINEAR)
