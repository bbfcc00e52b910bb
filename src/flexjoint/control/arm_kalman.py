"""The arm's EID with Kalman derivatives: each joint's tracker (13) replaced by a Kalman
filter, the rest of the paper's chain and the arm's converter unchanged.

The tracker differentiates the measured link angle three times. Here each
joint's Kalman filter (:mod:`flexjoint.design.kalman`, the single-link model
with the chain's ``J``, ``K``, ``I``) reads its link and motor angles and
torque, and predicts its link acceleration with the arm's model of the
measured angles, ``a = M(q)⁻¹(K(θ − q) − g(q))`` (the law's input
``link_acceleration``): the coupling through ``M(q)`` is known, not estimated.
Its link disturbance ``d1`` then holds what that leaves out (Coriolis terms,
the true arm's mismatch, ε1). The chain's derivatives are

    z2 = q̇̂,   z3 = a + d̂1/J,   z4 = j + ḋ̂1/J,

with ``j`` the rate of ``a`` along the estimated velocities (input
``link_jerk``): nothing is differentiated. The observer (19) reads
``y = [q − q_d, z2 − q̇_d, z3 − q̈_d, z4 − q_d⁽³⁾]``, and the EID estimate (32),
filter (33), feedback (41) and the converter are the tracker chain's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..design.arm_eid import ArmEIDDesign, chain_plant
from ..design.eid import EIDDesign, ObserverStart
from ..design.kalman import OBSERVER_STATES, ObserverModel
from ..model.params import PlantParameters
from .arm_base import ARM_FEATURES, ArmController, ArmLaw, drop_estimate, stack_chains
from .base import REFERENCE_INPUTS
from .linear import LinearPart

Array = NDArray[np.float64]
INPUTS = ("q", "theta", "tau", *REFERENCE_INPUTS, *ARM_FEATURES)
OUTPUTS = ("u_e", "z2", "z3", "delta_tilde")
ESTIMATE = OUTPUTS.index("delta_tilde")
_Q, _THETA, _TAU, _R0, _R1, _R2, _R3, _A, _J = (
    INPUTS.index(label)
    for label in ("q", "theta", "tau", *REFERENCE_INPUTS[:4], *ARM_FEATURES)
)
_KALMAN = len(OBSERVER_STATES)


@dataclass(frozen=True, eq=False)
class KalmanChain:
    """One joint's linear part (Kalman filter, observer (19), filter (33)) and start rule:
    the Kalman filter at the first readings with zero velocity and disturbance, the
    observer at ``y(0)`` with zero derivative estimates (or 0), the filter at 0."""

    name: str
    linear: LinearPart
    measured_start: bool

    def initial_state(self, q0: float, theta0: float, reference0: Array) -> Array:
        """Controller state at t = 0 (class docstring)."""
        x = np.zeros(len(self.linear.states))
        x[0], x[1] = q0, theta0
        if self.measured_start:
            x[_KALMAN] = q0 - reference0[0]
            x[_KALMAN + 1 : _KALMAN + 4] = -reference0[1:4]
        return x


def kalman_chain(chain: EIDDesign, plant: PlantParameters, gain: Array) -> KalmanChain:
    """Joint linear part of the module docstring for the tracker-EID design ``chain`` on
    the single-link model ``plant`` with Kalman gain ``gain`` (7, 2)."""
    model = ObserverModel.from_nominal(plant)
    system = chain.system
    Af, Bf, Cf = chain.settings.lowpass.estimator_realization()
    nf = Af.shape[0]
    n = _KALMAN + 4 + nf
    obs, filt = slice(_KALMAN, _KALMAN + 4), slice(_KALMAN + 4, n)
    A = np.zeros((n, n))
    B = np.zeros((n, len(INPUTS)))
    A[:_KALMAN, :_KALMAN] = model.A - gain @ model.C
    B[:_KALMAN, _Q] = gain[:, 0]
    B[:_KALMAN, _THETA] = gain[:, 1]
    B[:_KALMAN, _TAU] = model.B[:, 1]
    # the link acceleration from the arm's model, in place of the chain's spring and gravity
    k_over_j = plant.K / plant.J
    B[2, _A] += 1.0
    B[2, _Q] += k_over_j
    B[2, _THETA] -= k_over_j
    # y = Ex x + Ew w
    Ex = np.zeros((4, n))
    Ew = np.zeros((4, len(INPUTS)))
    Ew[0, _Q], Ew[0, _R0] = 1.0, -1.0
    Ex[1, 2], Ew[1, _R1] = 1.0, -1.0
    Ex[2, 4], Ew[2, _A], Ew[2, _R2] = 1.0 / plant.J, 1.0, -1.0
    Ex[3, 5], Ew[3, _J], Ew[3, _R3] = 1.0 / plant.J, 1.0, -1.0
    Cobs = np.zeros((4, n))
    Cobs[:, obs] = system.C
    innovation_x, innovation_w = Ex - Cobs, Ew  # y − C ê
    A[obs] = chain.Kl @ innovation_x
    A[obs, obs] += system.A + system.B @ chain.Kf
    B[obs] = chain.Kl @ innovation_w
    drive = Bf @ system.B_pinv @ chain.Kl  # v = B⁺ K_l (y − C ê) drives F/(1 − F)
    A[filt] = drive @ innovation_x
    A[filt, filt] += Af
    B[filt] = drive @ innovation_w
    C = np.zeros((len(OUTPUTS), n))
    D = np.zeros((len(OUTPUTS), len(INPUTS)))
    C[0, obs] = chain.Kf[0]
    C[0, filt] = -Cf[0]
    C[1, 2] = 1.0
    C[2], D[2] = Ex[2], Ew[2]
    D[2, _R2] = 0.0  # z3 itself, not its error
    C[3, filt] = Cf[0]
    states = (
        *OBSERVER_STATES,
        *(f"e_hat{k + 1}" for k in range(4)),
        *(f"filter{k + 1}" for k in range(nf)),
    )
    linear = LinearPart(A, B, C, states, INPUTS, OUTPUTS, D)
    return KalmanChain("eid", linear, chain.settings.observer_start is ObserverStart.MEASURED)


def arm_kalman_controller(design: ArmEIDDesign, use_estimate: bool = True) -> ArmController:
    """The arm's EID controller with Kalman derivatives (module docstring);
    ``use_estimate=False`` drops δ̃ from every ``u_e``."""
    chains = []
    for i, (chain, gain) in enumerate(zip(design.chains, design.kalman_gains, strict=True)):
        assert isinstance(chain, EIDDesign)
        chains.append(kalman_chain(chain, chain_plant(design.nominal, i), gain))
    controller = stack_chains(
        "eid" if use_estimate else "eid-no-estimate", design.nominal, chains,
        ArmLaw.KALMAN_CONVERTER, decoupling=design.decoupling, estimate_output=ESTIMATE,
    )  # fmt: skip
    if not use_estimate:
        drop_estimate(controller, _KALMAN + 4)
    return controller
