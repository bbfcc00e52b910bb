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
- ``smc``: each joint's boundary-layer sliding mode on its tracker's derivatives
  (:mod:`flexjoint.control.baselines.smc`) through the arm's converter: ``fl``'s
  structure with ``u_e,i = −c A e_s,i − k sat(s_i/φ)``, the coupling left to ``k``.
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
from .baselines.smc import SMCSettings, smc_controller

ARM_PD = PDSettings(kp=215.4, kd=52.75, derivative_time_constant=0.01)
"""Best of a 10 × 10 grid (k_p in 1..1000, k_d in 0.3..100, log-spaced) on the two-link
presets' perturbed arms, by the worse joint's max |e| after 5 s: 0.035 rad on
``two-link-position`` and 0.016 rad on ``two-link-tracking``."""

ARM_SMC = SMCSettings(surface_pole=16.0, switching_gain=1000.0, boundary_layer=10.0)
"""Best of a grid (λ in 1..64, k in 100..10⁴, φ in 1..100, log-spaced) on the two-link
presets' perturbed arms, by the worse joint's max |e| after 5 s, among the gains whose
peak |τ| stays under 100 N·m on both (EID's peak on ``two-link-tracking`` is 90 N·m):
0.0008 rad on ``two-link-position`` and 0.0049 rad on ``two-link-tracking``, peaks 39 and
94 N·m. The single link's defaults (λ = 2, k = 100) end 1.3 and 8.6 rad off: the
other joints' coupling is a lumped disturbance well above k = 100. The best of the grid
without the torque bound (λ = 32, k = 3000, φ = 100: 0.0045 rad) peaks at 276 N·m."""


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


def arm_smc_controller(nominal: ArmParameters, settings: SMCSettings) -> ArmController:
    """Each joint's sliding-mode baseline on its chain of ``nominal``, through the arm's
    converter (the ``SLIDING`` law of :mod:`flexjoint.control.arm_base`)."""
    plants = [chain_plant(nominal, i) for i in range(nominal.n)]
    chains = [smc_controller(plant, settings) for plant in plants]
    decoupling = np.array([p.K / p.J for p in plants])
    sliding = np.tile([settings.switching_gain, settings.boundary_layer], (nominal.n, 1))
    return stack_chains("smc", nominal, chains, ArmLaw.SLIDING, decoupling=decoupling,
                        sliding=sliding)
