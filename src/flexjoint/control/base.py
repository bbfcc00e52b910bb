"""The controller contract: a linear part plus a static torque law.

Every controller flexjoint simulates (EID and the baselines) has the form

    ẋ_c = A x_c + B_y y + b_τ τ + B_r r(t)
    v   = C x_c + D_y y + f(r(t))
    τ   = sat(law(v, y, r(t)))

with ``y`` the first ``n_meas`` of the plant's ``[q, θ, q̇, θ̇]`` (position-only
controllers measure q, θ at most), optionally followed by static functions of
the measured link angle (:data:`FEATURES`: ``sin_q``, so that a model-based
observer can inject the gravity term of the measured angle and keep linear
error dynamics), ``τ`` the applied (limited) torque, ``r``
the reference and its four derivatives and ``f`` a feed-forward of the
reference (linear, ``D_r r``, unless a controller supplies its own). One
compiled kernel then simulates every controller, and the same matrices give
the digital form.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import control
import numpy as np
from numpy.typing import NDArray

from ..model.params import PlantParameters
from .laws import TorqueLaw
from .linear import LinearPart

MEASUREMENTS = ("q", "theta", "q_dot", "theta_dot")
FEATURES = ("sin_q",)
"""Static functions of the measured link angle a linear part may take as inputs."""
REFERENCE_INPUTS = ("q_ref", "q_ref_d1", "q_ref_d2", "q_ref_d3", "q_ref_d4")
KERNEL_OUTPUTS = 4
"""The kernels read 4 outputs; fewer are padded with zeros."""

Array = NDArray[np.float64]
Start = Callable[[float, float, Array], Array]


@dataclass(frozen=True, eq=False)
class MotorFeedforward:
    """A feed-forward through the nominal model's inverse dynamics along q_d.

    ``f(r) = coefficients @ [θ_d, θ̇_d, τ_d]`` with, from (4) without disturbances,
    ``θ_d = q_d + (J q̈_d + mgL sin q_d)/K`` and ``τ_d = I θ̈_d − K(q_d − θ_d)``
    (:func:`motor_reference`). Declared as data, not as code, so the C export
    writes the same map.

    Parameters
    ----------
    nominal : PlantParameters
    coefficients : ndarray, shape (p, 3)
        Per output, the weights of θ_d (per rad), θ̇_d (per rad/s) and τ_d.
    """

    nominal: PlantParameters
    coefficients: Array

    def __call__(self, reference: Array) -> Array:
        """``f(r)`` for reference samples ``(5, n)``, shape ``(p, n)``."""
        return np.asarray(self.coefficients @ motor_reference(self.nominal, reference))


def motor_reference(p: PlantParameters, r: Array) -> Array:
    """``[θ_d, θ̇_d, τ_d]`` of the nominal model for reference samples ``r`` (5, n).

    From (4) without disturbances: ``θ = q + (J q̈ + mgL sin q)/K`` and
    ``τ = I θ̈ − K(q − θ)``, differentiated along ``q = q_d``.
    """
    q, q1, q2, q3, q4 = r
    s, c = np.sin(q), np.cos(q)
    theta = q + (p.J * q2 + p.mgL * s) / p.K
    theta1 = q1 + (p.J * q3 + p.mgL * c * q1) / p.K
    theta2 = q2 + (p.J * q4 + p.mgL * (c * q2 - s * q1**2)) / p.K
    return np.array([theta, theta1, p.I * theta2 - p.K * (q - theta)])


def controller_inputs(n_meas: int, features: tuple[str, ...] = ()) -> tuple[str, ...]:
    """Input labels of a linear part measuring the first ``n_meas`` plant signals.

    ``features`` (a prefix of :data:`FEATURES`) follow the measurements.
    """
    return (*MEASUREMENTS[:n_meas], *features, "tau", *REFERENCE_INPUTS)


@dataclass(frozen=True, eq=False)
class Controller:
    """A controller in the form of the module docstring.

    Parameters
    ----------
    name : str
        Short name (``"eid"``, ``"pd"``, ...).
    linear : LinearPart
        Inputs labelled by :func:`controller_inputs`; its ``D`` may feed the
        measurements through, never τ (no algebraic loop).
    law : TorqueLaw
    law_params : ndarray
    start : callable
        ``start(q0, theta0, reference0) -> x_c(0)`` from the first measurement
        and the reference's 5 values at t = 0.
    feedforward : MotorFeedforward, optional
        Added to ``D_r r``: a feed-forward through the nominal inverse dynamics.
    estimate_output : str, optional
        Label of the output holding a disturbance estimate (δ̃ of EID).
    windup_column : ndarray, optional
        ``b_w`` (n,) with which the deficit ``τ_demanded − τ_applied`` drives the
        state under the applied-input anti-windup rule; ``None`` if the
        controller has no estimate that saturation could wind up.
    estimator_states : tuple of int
        ``(first, last)``: the states of the disturbance estimate (EID's filter),
        held under the conditional-integration anti-windup rule; ``(0, 0)`` for none.
    """

    name: str
    linear: LinearPart
    law: TorqueLaw
    law_params: Array
    start: Start
    feedforward: MotorFeedforward | None = None
    estimate_output: str | None = None
    windup_column: Array | None = None
    estimator_states: tuple[int, int] = (0, 0)
    n_meas: int = field(init=False)
    n_features: int = field(init=False)

    def __post_init__(self) -> None:
        inputs = self.linear.inputs
        n_in = inputs.index("tau") if "tau" in inputs else -1
        n_feat = sum(1 for name in inputs[: max(n_in, 0)] if name in FEATURES)
        n_meas = n_in - n_feat
        if n_in < 0 or inputs != controller_inputs(n_meas, FEATURES[:n_feat]):
            raise ValueError(
                f"controller inputs must be {controller_inputs(1)} or alike, got {inputs}"
            )
        if np.any(self.linear.D[:, n_in] != 0.0):
            raise ValueError("the torque input may not feed through to the outputs")
        object.__setattr__(self, "n_meas", n_meas)
        object.__setattr__(self, "n_features", n_feat)
        object.__setattr__(self, "law_params", np.ascontiguousarray(self.law_params, dtype=float))

    def to_statespace(self) -> control.StateSpace:
        """The continuous linear part as a python-control system, signals labelled.

        Inputs :attr:`LinearPart.inputs` (measurements, features, τ, reference),
        outputs the linear outputs ``v``; the torque law is not part of it.
        """
        linear = self.linear
        return control.ss(
            linear.A,
            linear.B,
            linear.C,
            linear.D,
            inputs=list(linear.inputs),
            outputs=list(linear.outputs),
            states=list(linear.states),
            name=self.name,
        )

    @property
    def measures_velocity(self) -> bool:
        """True if the controller reads q̇ or θ̇ (an oracle, not position-only)."""
        return self.n_meas > 2 or self.law is TorqueLaw.ORACLE

    @property
    def n_inputs(self) -> int:
        """Measured inputs of the linear part: ``n_meas`` signals, then the features."""
        return self.n_meas + self.n_features

    def measured_inputs(self, q: float, theta: float) -> Array:
        """The linear part's measured inputs for angle readings ``q``, ``theta`` (rad)."""
        y = np.array([q, theta])[: self.n_meas]
        return np.concatenate([y, [math.sin(q)][: self.n_features]])

    @property
    def state_size(self) -> int:
        """Number of controller states."""
        return len(self.linear.states)

    @cached_property
    def fastest_mode(self) -> float:
        """Largest eigenvalue modulus of ``A``, rad/s (the step classical RK4 would need;
        the engines' exponential integrator takes these modes exactly)."""
        if not self.state_size:
            return 0.0
        return float(np.max(np.abs(np.linalg.eigvals(self.linear.A))))

    @cached_property
    def B_meas(self) -> Array:
        """Columns of B acting on the measured inputs, shape (n, n_inputs)."""
        return self.linear.B[:, : self.n_inputs]

    @cached_property
    def b_tau(self) -> Array:
        """Column of B acting on the applied torque, shape (n,)."""
        return np.ascontiguousarray(self.linear.B[:, self.n_inputs])

    @cached_property
    def B_ref(self) -> Array:
        """Columns of B acting on the reference, shape (n, 5)."""
        return self.linear.B[:, self.n_inputs + 1 :]

    @cached_property
    def block_transposed(self) -> Array:
        """``[[A, B_y], [C, D_y]]ᵀ`` acting on ``[x_c; y]``, for the compiled kernels."""
        n, m = self.state_size, self.n_inputs
        full = np.zeros((n + self._padded_outputs, n + m))
        full[:n, :n] = self.linear.A
        full[:n, n:] = self.B_meas
        p = len(self.linear.outputs)
        full[n : n + p, :n] = self.linear.C
        full[n : n + p, n:] = self.linear.D[:, :m]
        return np.ascontiguousarray(full.T)

    def state_drive(self, reference: Array) -> Array:
        """``B_r r`` for reference samples ``(5, n)``, shape (n, n_c)."""
        return np.ascontiguousarray((self.B_ref @ reference).T)

    @property
    def _padded_outputs(self) -> int:
        return max(len(self.linear.outputs), KERNEL_OUTPUTS)

    def output_drive(self, reference: Array) -> Array:
        """The reference's part of the outputs ``v``, shape (n, max(p, 4)), zero-padded."""
        drive = self.linear.D[:, self.n_inputs + 1 :] @ reference
        if self.feedforward is not None:
            drive = drive + self.feedforward(reference)
        out = np.zeros((reference.shape[1], self._padded_outputs))
        out[:, : drive.shape[0]] = drive.T
        return out

    def initial_state(self, q0: float, theta0: float, reference0: Array) -> Array:
        """Controller state at t = 0 from the first measurement."""
        x = np.asarray(self.start(q0, theta0, reference0), dtype=float)
        if x.shape != (self.state_size,):
            raise ValueError(f"start of {self.name} gave shape {x.shape}")
        return x

    def outputs(self, state: Array, plant: Array, reference: Array) -> Array:
        """Linear outputs ``v`` at controller state ``state``, plant ``[q, θ, q̇, θ̇]``."""
        y = self._plant_inputs(plant)
        v = self.linear.C @ state + self.linear.D[:, : self.n_inputs] @ y
        return np.asarray(v + self.output_drive(reference.reshape(5, 1))[0, : v.size])

    def torque(self, state: Array, plant: Array, reference: Array, limit: float = np.inf) -> float:
        """Applied torque τ, N·m, limited to ``|τ| ≤ limit``."""
        from .law_kernel import torque_law  # the compiled laws, loaded when first used

        v = np.zeros(4)
        outputs = self.outputs(state, plant, reference)[:4]
        v[: outputs.size] = outputs
        tau = torque_law(  # type: ignore[call-arg]  # a numba dispatcher
            int(self.law), *v, *map(float, plant), *map(float, reference), self.law_params
        )
        return float(min(max(tau, -limit), limit))

    def derivative(self, state: Array, plant: Array, tau: float, reference: Array) -> Array:
        """``ẋ_c`` given the plant signals, the applied torque and the reference."""
        return np.asarray(
            self.linear.A @ state
            + self.B_meas @ self._plant_inputs(plant)
            + self.b_tau * tau
            + self.B_ref @ reference
        )

    def _plant_inputs(self, plant: Array) -> Array:
        """Measured inputs from the plant signals ``[q, θ, q̇, θ̇]``."""
        return np.concatenate([plant[: self.n_meas], [math.sin(plant[0])][: self.n_features]])
