"""The EID controller of an n-link arm: each joint's single-link EID linear part
(tracker (13), observer (19), estimate (32), filter (33), laws (35), (41)) and
the multi-variable converter of :mod:`flexjoint.control.arm_base`.

The controller reads only the link and motor angles.
"""

from __future__ import annotations

from ..design.arm_eid import ArmEIDDesign
from .arm_base import ArmController, ArmLaw, stack_chains
from .eid import LINEAR_OUTPUTS, eid_controller

ESTIMATE = LINEAR_OUTPUTS.index("delta_tilde")


def arm_eid_controller(design: ArmEIDDesign, use_estimate: bool = True) -> ArmController:
    """The position-only EID controller of an arm ``design``.

    ``use_estimate=False`` drops δ̃ from every ``u_e`` (the observer-based LQR
    alone), the comparison the EID estimate is judged against.
    """
    chains = [eid_controller(chain) for chain in design.chains]
    controller = stack_chains(
        "eid" if use_estimate else "eid-no-estimate", design.nominal, chains,
        ArmLaw.CONVERTER, decoupling=design.decoupling, estimate_output=ESTIMATE,
    )  # fmt: skip
    if not use_estimate:
        size = controller.chain_states
        for i in range(controller.n):  # u_e = K_f ê − δ̃: keep K_f ê only
            controller.C[4 * i, size * i + 8 : size * (i + 1)] = 0.0
    return controller
