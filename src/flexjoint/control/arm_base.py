"""The controller contract of an n-link arm: single-link linear parts stacked per joint,
plus one joint-coupled torque law.

Every arm controller is the single-link controllers' linear parts, one per
joint, stacked block-diagonally with inputs ``w`` of :data:`CHAIN_INPUTS` per
joint (``[q_i, θ_i, τ_i, q_d,i, …, q_d,i⁽⁴⁾, g̃_i]``) and four outputs ``v`` per
joint, and one of two torque laws (:class:`ArmLaw`). ``g̃_i = g_i(q)/(mgL)_i`` is
joint i's gravity torque of the measured angles on the nominal arm, normalised
by its chain's ``mgL``: the input a single-link linear part calls ``sin_q``
(the Kalman estimator injects the known gravity through it); for one link it
is ``sin q``.

- ``LINEAR``: ``τ_i = v_i,0 + f_i(r)``, with ``f`` a feed-forward through the
  nominal arm's inverse dynamics along the references (PD);
- ``CONVERTER``: the multi-variable converter, the analogue of (15) with the
  nominal ``M(q)``, on ``u_e = v_i,0`` and the tracker's ``z2 = v_i,1``,
  ``z3 = v_i,2`` and ``z4`` (state 3 of each joint's block):

      K θ̈_d = M(q)(u_e + q_d⁽⁴⁾) + Ξ(q, z) + K q̈_d + (K − M(q) D)(z3 − q̈_d),
      τ = I θ̈_d − K(q − θ),

  with ``Ξ`` the jerk terms of :func:`~flexjoint.model.arm_dynamics.jerk_terms`
  and ``D`` the chains' decoupling. Differentiating ``M q̈ + c + g + K(q − θ) = ε1``
  twice shows this leaves ``e_i⁽⁴⁾ = −D_i ë_i + u_e,i`` on the nominal arm with
  exact derivatives: n decoupled paper chains (17). For one link ``K = M D``
  and this is (15).
- ``KALMAN_CONVERTER``: the same converter with the derivatives from each joint's
  Kalman filter instead of the tracker (:mod:`flexjoint.control.arm_kalman`):
  ``z2 = v_i,1``, ``z3 = v_i,2`` and ``z4 = j_i + ḋ̂1,i/J_i``, where the linear
  parts also read two functions of the measured angles and the estimated
  velocities, :data:`ARM_FEATURES`: ``a = M(q)⁻¹(K(θ − q) − g(q))``, the link
  accelerations the springs and gravity give, and ``j = M(q)⁻¹(K(θ̇̂ − q̇̂) −
  d/dt[M a + g])``, their rate.
- ``SLIDING``: the converter with ``u_e,i = v_i,0 − k_i sat(v_i,3/φ_i)``: each
  joint's boundary-layer sliding term (:mod:`flexjoint.control.baselines.smc`) on
  its surface ``s_i = v_i,3``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from functools import cached_property
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import block_diag

from ..design.kalman import OBSERVER_STATES
from ..errors import ParameterError
from ..model.arm import ArmParameters
from ..model.arm_dynamics import (
    inverse_dynamics,
    inverse_dynamics_rate,
    jerk_terms,
    link_accelerations,
    mass_matrix,
    static_rate,
)
from .arm_kernel_records import ArmLawParts, ArmPlant, sparse_rows
from .base import FEATURES, controller_inputs
from .linear import LinearPart

Array = NDArray[np.float64]
ARM_FEATURES = ("link_acceleration", "link_jerk")
"""Inputs ``a_i`` and ``j_i`` of the Kalman-derivative chains (module docstring)."""
_LAYOUT = (*controller_inputs(2), FEATURES[0], *ARM_FEATURES)
CHAIN_INPUTS = len(_LAYOUT)
"""Per joint the stacked linear part reads
``[q_i, θ_i, τ_i, q_d,i, …, q_d,i⁽⁴⁾, g̃_i, a_i, j_i]``."""
GRAVITY = _LAYOUT.index(FEATURES[0])
"""Column of ``g̃_i`` in a joint's inputs."""
ACCELERATION, JERK = (_LAYOUT.index(name) for name in ARM_FEATURES)
"""Columns of ``a_i`` and ``j_i``."""
Q_DOT, THETA_DOT, D1_RATE = (OBSERVER_STATES.index(name)
                             for name in ("q_dot_hat", "theta_dot_hat", "d1_dot_hat"))
"""States of a Kalman-derivative chain the law reads: q̇̂, θ̇̂ and ḋ̂1."""
CHAIN_OUTPUTS = 4
"""Per joint four outputs (fewer are padded with zeros)."""


class Chain(Protocol):
    """One joint's part of an arm controller: a single-link :class:`Controller` or a
    :class:`~flexjoint.control.arm_kalman.KalmanChain`."""

    @property
    def name(self) -> str: ...

    @property
    def linear(self) -> LinearPart: ...

    def initial_state(self, q0: float, theta0: float, reference0: Array) -> Array: ...


class ArmLaw(IntEnum):
    """Which torque law an :class:`ArmController` applies (module docstring)."""

    LINEAR = 0
    CONVERTER = 1
    KALMAN_CONVERTER = 2
    SLIDING = 3


@dataclass(frozen=True, eq=False)
class ArmController:
    """Stacked linear part ``ẋ = A x + B w``, ``v = C x + D w`` and a torque law.

    Attributes
    ----------
    name : str
    nominal : ArmParameters
        The model the law uses.
    chains : tuple of Chain
        Each joint's controller part (its start rule and labels).
    A, B, C, D : ndarray
        Block-diagonal over joints; see :data:`CHAIN_INPUTS`, :data:`CHAIN_OUTPUTS`.
    law : ArmLaw
    decoupling : ndarray, shape (n,)
        ``D_i`` of the converter, 1/s² (zeros for the linear law).
    feedforward : ndarray, shape (n, 3), optional
        Weights of ``[θ_d, θ̇_d, τ_d]`` per joint in the linear law.
    estimate_output : int or None
        Index (of the four per joint) of the EID estimate δ̃, if any.
    gravity_scale : ndarray, shape (n,), optional
        ``1/(mgL)_i`` of each chain when a linear part reads ``g̃_i``; None if none does.
    sliding : ndarray, shape (n, 2), optional
        Per joint the switching gain k (rad/s⁴) and the boundary layer φ (rad/s³) of
        the ``SLIDING`` law.
    """

    name: str
    nominal: ArmParameters
    chains: tuple[Chain, ...]
    A: Array
    B: Array
    C: Array
    D: Array
    law: ArmLaw
    decoupling: Array
    feedforward: Array | None = None
    estimate_output: int | None = None
    gravity_scale: Array | None = None
    sliding: Array | None = None

    def __post_init__(self) -> None:
        if (self.law is ArmLaw.SLIDING) != (self.sliding is not None):
            raise ParameterError(f"{self.name}: the sliding law, and it alone, needs the "
                                 "joints' switching gains and boundary layers")

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.nominal.n

    def windup_matrix(self) -> Array:
        """(states, n): column i feeds joint i's converter-input deficit (rad/s⁴) into its
        EID estimator's filter states (40), the single-link chain's applied-input column
        without its converter gain ``IJ/K``; zero for a chain without an estimator."""
        size = self.chain_states
        out = np.zeros((self.state_size, self.n))
        for i, chain in enumerate(self.chains):
            column = getattr(chain, "windup_column", None)  # a single-link Controller's
            if column is not None:
                gain = float(getattr(chain, "law_params")[0])  # noqa: B009 - IJ/K of (15)
                out[size * i : size * (i + 1), i] = np.asarray(column) * gain
        return out

    @property
    def state_size(self) -> int:
        """Number of controller states."""
        return int(self.A.shape[0])

    @property
    def chain_states(self) -> int:
        """States per joint (tracker z1..z4 first for the converter law)."""
        return self.state_size // self.n

    @cached_property
    def fastest_mode(self) -> float:
        """Largest eigenvalue modulus of ``A``, rad/s: what an explicit step must resolve."""
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))

    @cached_property
    def _constants(self) -> ArmPlant:
        H, G, Ic = self.nominal.dynamics_coefficients()
        arm = self.nominal
        return ArmPlant(H, G, Ic, arm.g, arm.stiffness, arm.rotor_inertia)

    def converter_constants(self) -> ArmPlant:
        """The nominal arm, for the compiled law's ``conv``
        (:func:`~flexjoint.control.arm_law_kernel.arm_torque`)."""
        return self._constants

    def kernel_parts(self) -> ArmLawParts:
        """The compiled law's ``ctrl`` (:func:`~flexjoint.control.arm_law_kernel.arm_torque`)."""
        scale = np.zeros(self.n) if self.gravity_scale is None else self.gravity_scale
        sliding = np.zeros((self.n, 2)) if self.sliding is None else self.sliding
        A, B, C, D = (sparse_rows(m) for m in (self.A, self.B, self.C, self.D))
        return ArmLawParts(A, B, C, D, self.chain_states, int(self.law),
                           np.ascontiguousarray(scale, dtype=np.float64),
                           np.ascontiguousarray(sliding, dtype=np.float64),
                           np.ascontiguousarray(self.decoupling, dtype=np.float64))

    def initial_state(self, q0: Array, theta0: Array, reference0: Array) -> Array:
        """Controller state at t = 0: each joint's start rule; ``reference0`` is (n, 5)."""
        return np.concatenate([
            chain.initial_state(float(q0[i]), float(theta0[i]), reference0[i])
            for i, chain in enumerate(self.chains)
        ])

    def gravity_feature(self, q: Array) -> Array:
        """``g̃ = g(q)/(mgL)`` per joint on the nominal arm (zeros if no part reads it)."""
        if self.gravity_scale is None:
            return np.zeros(self.n)
        H, G, Ic, g = self._constants[:4]
        zero = np.zeros(self.n)
        return np.asarray(inverse_dynamics(q, zero, zero, H, G, Ic, g) * self.gravity_scale)

    def link_features(self, q: Array, theta: Array, x: Array) -> tuple[Array, Array]:
        """``(a, j)`` of :data:`ARM_FEATURES` at readings ``q``, ``θ`` and controller
        state ``x`` (the Kalman chains' velocity estimates), rad/s² and rad/s³."""
        H, G, Ic, g, K = self._constants[:5]
        a = link_accelerations(q, np.zeros(self.n), K * (theta - q), H, G, Ic, g)
        X = x.reshape(self.n, self.chain_states)
        q1 = X[:, Q_DOT]
        rate = K * (X[:, THETA_DOT] - q1) - static_rate(q, q1, a, H, G, g)
        return a, np.asarray(np.linalg.solve(mass_matrix(q, H, Ic), rate), dtype=float)

    def inputs(
        self, q: Array, theta: Array, tau: Array, reference: Array, x: Array | None = None
    ) -> Array:
        """The stacked inputs ``w`` for readings, torques and references (n, 5); the
        Kalman-derivative law also needs the controller state ``x``."""
        w = self.measured_inputs(q, theta, tau, reference).reshape(self.n, CHAIN_INPUTS)
        if self.law is ArmLaw.KALMAN_CONVERTER:
            if x is None:
                raise ValueError("the Kalman-derivative law's inputs need the controller state")
            w[:, ACCELERATION], w[:, JERK] = self.link_features(q, theta, x)
        return w.ravel()

    def measured_inputs(self, q: Array, theta: Array, tau: Array, reference: Array) -> Array:
        """The stacked inputs without :data:`ARM_FEATURES` (zeros there): what the readings,
        torques and references (n, 5) give alone."""
        w = np.zeros((self.n, CHAIN_INPUTS))
        w[:, 0], w[:, 1], w[:, 2], w[:, 3:8] = q, theta, tau, reference
        w[:, GRAVITY] = self.gravity_feature(q)
        return w.ravel()

    def feedforward_table(self, reference: Array) -> Array:
        """``f(r)`` of the linear law, N·m, shape (n, N), for references (n, 5, N); zeros
        for the converter law."""
        if self.feedforward is None:
            return np.zeros((self.n, reference.shape[2]))
        motor = motor_reference(self.nominal, reference)  # (3, n, N)
        return np.asarray(np.einsum("jk,kjt->jt", self.feedforward, motor))

    def torque(self, x: Array, q: Array, theta: Array, reference: Array) -> Array:
        """Torques, N·m, at one instant (numpy; the kernels compile the same laws).

        ``reference`` has shape (n, 5).
        """
        w = self.inputs(q, theta, np.zeros(self.n), reference, x)
        v = (self.C @ x + self.D @ w).reshape(self.n, CHAIN_OUTPUTS)
        if self.law is ArmLaw.LINEAR:
            return np.asarray(v[:, 0] + self.feedforward_table(reference[:, :, None])[:, 0])
        X = x.reshape(self.n, self.chain_states)
        if self.law is ArmLaw.KALMAN_CONVERTER:
            K, D = self._constants.K, self.decoupling
            z4 = w.reshape(self.n, CHAIN_INPUTS)[:, JERK] + X[:, D1_RATE] * D / K
        else:
            z4 = X[:, 3]
        return arm_converter(self.equivalent_input(v), v[:, 1], v[:, 2], z4, q, theta,
                             reference, *self.converter_constants(), self.decoupling)

    def equivalent_input(self, v: Array) -> Array:
        """``u_e`` per joint from the outputs ``v`` (n, 4): ``v_i,0``, less the sliding
        term under the ``SLIDING`` law."""
        if self.sliding is None:
            return np.asarray(v[:, 0])
        k, phi = self.sliding[:, 0], self.sliding[:, 1]
        return np.asarray(v[:, 0] - k * np.clip(v[:, 3] / phi, -1.0, 1.0))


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


def motor_reference(arm: ArmParameters, reference: Array) -> Array:
    """``[θ_d, θ̇_d, τ_d]`` of the nominal arm along references (n, 5, N), shape (3, n, N).

    From the link equation without disturbances: ``θ = q + K⁻¹ h(q, q̇, q̈)``,
    ``θ̇ = q̇ + K⁻¹ ḣ``, ``K θ̈ = K q̈ + M q⁽⁴⁾ + Ξ`` and ``τ = I θ̈ − K(q − θ)``,
    along ``q = q_d``: the arm's version of the single-link ``motor_reference``.
    """
    H, G, Ic = arm.dynamics_coefficients()
    K, I = arm.stiffness, arm.rotor_inertia  # noqa: E741 - the model's symbol
    out = np.empty((3, reference.shape[0], reference.shape[2]))
    for t in range(reference.shape[2]):
        q, q1, q2, q3, q4 = reference[:, :, t].T
        theta = q + inverse_dynamics(q, q1, q2, H, G, Ic, arm.g) / K
        theta1 = q1 + inverse_dynamics_rate(q, q1, q2, q3, H, G, Ic, arm.g) / K
        theta2 = q2 + (mass_matrix(q, H, Ic) @ q4 + jerk_terms(q, q1, q2, q3, H, G, arm.g)) / K
        out[0, :, t] = theta
        out[1, :, t] = theta1
        out[2, :, t] = I * theta2 - K * (q - theta)
    return out


def stack_chains(
    name: str,
    nominal: ArmParameters,
    chains: Sequence[Chain],
    law: ArmLaw,
    decoupling: Array | None = None,
    feedforward: Array | None = None,
    estimate_output: int | None = None,
    gravity_scale: Array | None = None,
    sliding: Array | None = None,
) -> ArmController:
    """An :class:`ArmController` from one single-link controller per joint.

    Each chain's inputs are placed by label into :data:`CHAIN_INPUTS`; it may read
    q, θ, τ, the reference and ``sin_q`` (then ``gravity_scale`` is required). Its
    outputs are padded to :data:`CHAIN_OUTPUTS`.
    """
    if len(chains) != nominal.n:
        raise ParameterError(f"an arm of {nominal.n} joints needs {nominal.n} chains, "
                             f"got {len(chains)}")
    sizes = {len(c.linear.states) for c in chains}
    if len(sizes) != 1:
        raise ParameterError(
            f"every joint's controller must have the same number of states, got {sorted(sizes)}"
        )
    Bs, Cs, Ds = [], [], []
    for chain in chains:
        lin = chain.linear
        unknown = [label for label in lin.inputs if label not in _LAYOUT]
        if unknown:
            raise ParameterError(
                f"{chain.name} reads {', '.join(unknown)}: an arm controller measures the "
                "link and motor angles only"
            )
        columns = [_LAYOUT.index(label) for label in lin.inputs]
        if FEATURES[0] in lin.inputs and gravity_scale is None:
            raise ParameterError(f"{chain.name} reads sin_q: give the chains' gravity_scale")
        B = np.zeros((lin.A.shape[0], CHAIN_INPUTS))
        B[:, columns] = lin.B
        C = np.zeros((CHAIN_OUTPUTS, lin.A.shape[0]))
        C[: lin.C.shape[0]] = lin.C
        D = np.zeros((CHAIN_OUTPUTS, CHAIN_INPUTS))
        D[: lin.D.shape[0], columns] = lin.D
        Bs.append(B)
        Cs.append(C)
        Ds.append(D)
    return ArmController(
        name=name,
        nominal=nominal,
        chains=tuple(chains),
        A=block_diag(*[c.linear.A for c in chains]),
        B=block_diag(*Bs),
        C=block_diag(*Cs),
        D=block_diag(*Ds),
        law=law,
        decoupling=np.zeros(nominal.n) if decoupling is None else np.asarray(decoupling),
        feedforward=feedforward,
        estimate_output=estimate_output,
        gravity_scale=gravity_scale,
        sliding=None if sliding is None else np.asarray(sliding, dtype=float),
    )


def drop_estimate(controller: ArmController, first: int) -> None:
    """Leave δ̃ out of every chain's ``u_e = K_f ê − δ̃`` (output 0), in place: the filter
    states from ``first`` to each chain's end stop reaching it."""
    size = controller.chain_states
    for i in range(controller.n):
        controller.C[CHAIN_OUTPUTS * i, size * i + first : size * (i + 1)] = 0.0
