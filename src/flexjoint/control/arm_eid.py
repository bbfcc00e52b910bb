"""The EID controller of an n-link arm: per-joint linear parts and one multi-variable converter.

Each joint has the single-link EID linear part (tracker (13), observer (19),
estimate (32), filter (33), laws (35), (41)); they are stacked block-diagonally.
The converter, the analogue of (15) with the nominal ``M(q)``, reads the
tracker's ``z2..z4`` (estimates of q̇, q̈, q⁽³⁾) and sets the motor acceleration

    K θ̈_d = M(q)(u_e + q_d⁽⁴⁾) + Ξ(q, z) + K q̈_d + (K − M(q) D)(z3 − q̈_d),
    τ = I θ̈_d − K(q − θ),

with ``Ξ`` the jerk terms of :func:`~flexjoint.model.arm_dynamics.jerk_terms`
and ``D`` the design's decoupling. Differentiating ``M q̈ + c + g + K(q − θ) = ε1``
twice shows this leaves ``e_i⁽⁴⁾ = −D_i ë_i + u_e,i`` on the nominal arm with
exact derivatives: n decoupled paper chains (17). For one link ``K = M D`` and
this is (15). The controller reads only the link and motor angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import block_diag

from ..design.arm_eid import ArmEIDDesign
from ..model.arm_dynamics import jerk_terms, mass_matrix
from .eid import eid_controller

Array = NDArray[np.float64]
CHAIN_INPUTS = 7
"""Per joint the linear part reads ``[q_i, τ_i, q_d,i, …, q_d,i⁽⁴⁾]``."""
CHAIN_OUTPUTS = ("u_e", "z2", "z3", "delta_tilde")


@dataclass(frozen=True, eq=False)
class ArmController:
    """Stacked linear part ``ẋ = A x + B w``, ``v = C x + D w`` and the converter's constants.

    Attributes
    ----------
    design : ArmEIDDesign
    A, B, C, D : ndarray
        Block-diagonal over joints; ``w`` holds :data:`CHAIN_INPUTS` per joint,
        ``v`` the four :data:`CHAIN_OUTPUTS` per joint.
    chain_states : int
        States per joint (tracker z1..z4 first).
    use_estimate : bool
        False: the same controller with the EID estimate left out of ``u_e``.
    """

    design: ArmEIDDesign
    A: Array
    B: Array
    C: Array
    D: Array
    chain_states: int
    use_estimate: bool = True

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.design.nominal.n

    @property
    def state_size(self) -> int:
        """Number of controller states."""
        return int(self.A.shape[0])

    @cached_property
    def _constants(self) -> tuple[Array, Array, Array, float, Array, Array, Array]:
        arm = self.design.nominal
        H, G, Ic = arm.dynamics_coefficients()
        return H, G, Ic, arm.g, arm.stiffness, arm.rotor_inertia, self.design.decoupling

    def converter_constants(self) -> tuple[Array, Array, Array, float, Array, Array, Array]:
        """``(H, G, Ic, g, K, I, D)`` of the nominal arm, for the compiled converter."""
        return self._constants

    def initial_state(self, q0: Array, theta0: Array, reference0: Array) -> Array:
        """Controller state at t = 0: each joint's start rule of the single-link EID.

        ``reference0`` has shape (n, 5): each joint's q_d and four derivatives at 0.
        """
        return np.concatenate([
            eid_controller(chain).initial_state(float(q0[i]), float(theta0[i]), reference0[i])
            for i, chain in enumerate(self.design.chains)
        ])

    def torque(self, x: Array, q: Array, theta: Array, reference: Array) -> Array:
        """Converter torque, N·m, at one instant (numpy; the kernels compile the same law).

        ``reference`` has shape (n, 5).
        """
        w = np.zeros((self.n, CHAIN_INPUTS))
        w[:, 0] = q
        w[:, 2:] = reference
        v = (self.C @ x + self.D @ w.ravel()).reshape(self.n, 4)
        z4 = x.reshape(self.n, self.chain_states)[:, 3]
        return arm_converter(v[:, 0], v[:, 1], v[:, 2], z4, q, theta, reference,
                             *self.converter_constants())


def arm_converter(
    u_e: Array, z2: Array, z3: Array, z4: Array, q: Array, theta: Array, reference: Array,
    H: Array, G: Array, Ic: Array, g: float, K: Array, I: Array, D: Array,  # noqa: E741
) -> Array:
    """Motor torques of the arm's converter (module docstring), N·m, for one instant."""
    M = mass_matrix(q, H, Ic)
    xi = jerk_terms(q, z2, z3, z4, H, G, g)
    r2, r4 = reference[:, 2], reference[:, 4]
    rest = z3 - r2
    rhs = M @ (u_e + r4) + xi + K * r2 + K * rest - M @ (D * rest)
    return np.asarray(I * rhs / K - K * (q - theta))


def arm_eid_controller(design: ArmEIDDesign, use_estimate: bool = True) -> ArmController:
    """The position-only EID controller of an arm ``design``.

    ``use_estimate=False`` drops δ̃ from every ``u_e`` (the observer-based LQR
    alone), the comparison the EID estimate is judged against.
    """
    parts = [eid_controller(chain).linear for chain in design.chains]
    C = block_diag(*[p.C for p in parts])
    if not use_estimate:
        size = len(parts[0].states)
        for i in range(len(parts)):
            C[4 * i, size * i + 8 : size * (i + 1)] = 0.0
    return ArmController(
        design=design,
        A=block_diag(*[p.A for p in parts]),
        B=block_diag(*[p.B for p in parts]),
        C=C,
        D=block_diag(*[p.D for p in parts]),
        chain_states=len(parts[0].states),
        use_estimate=use_estimate,
    )
