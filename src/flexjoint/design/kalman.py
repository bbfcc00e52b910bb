"""A steady-state Kalman filter for the plant's velocities and lumped disturbances.

The model is the nominal plant (4)-(5) with the disturbances of (7)-(8)
written as torques on the link and on the motor,

    J q̈ = −K(q − θ) − mgL sin q + d1,      I θ̈ = K(q − θ) + τ + d2,

with ``d̈1`` and ``ḋ2`` white (so d1 may ramp, d2 may step), on the state
``x_o = [q, θ, q̇, θ̇, d1, ḋ1, d2]``. Only the angles q and θ are measured.
The gravity term enters as the known input ``sin q`` of the *measured* angle,
so the estimation error obeys the linear ``ẋ̃ = (A_o − L C_o) x̃`` whatever the
angle (an observer with output injection); nothing is differentiated, and each
reading enters the estimate once, through the gain L.

The gain is the continuous-time Kalman gain for readings whose error is
white with standard deviation σ at the sample time Ts, i.e. spectral density
``σ²·Ts`` (the continuous equivalent of a sampled white sequence). For
encoder quantisation σ = lsb/√12.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from .._validation import positive
from ..errors import DesignError
from ..model.params import PlantParameters

Array = NDArray[np.float64]

OBSERVER_STATES = (
    "q_hat",
    "theta_hat",
    "q_dot_hat",
    "theta_dot_hat",
    "d1_hat",
    "d1_dot_hat",
    "d2_hat",
)
"""States of the augmented model: angles (rad), velocities (rad/s), link
disturbance d1 (N·m) and its rate (N·m/s), motor disturbance d2 (N·m)."""


@dataclass(frozen=True)
class KalmanWeights:
    """Noise intensities of the Kalman filter (``[controller.kalman]``).

    Parameters
    ----------
    measurement_noise : float
        σ, standard deviation of each angle reading's error, rad (> 0); for an
        encoder of N counts per revolution, ``2π/N/√12``.
    link_disturbance : float
        Intensity of the white ``d̈1``, (N·m/s²)²·s (> 0): larger tracks a
        faster-changing link disturbance, with more noise.
    motor_disturbance : float
        Intensity of the white ``ḋ2``, (N·m/s)²·s (> 0).
    sample_time : float, optional
        Ts at which the reading errors are white, s (> 0). ``None``: the
        scenario's ``[controller] sample_time``.
    """

    measurement_noise: float
    link_disturbance: float
    motor_disturbance: float
    sample_time: float | None = None

    def __post_init__(self) -> None:
        for name in ("measurement_noise", "link_disturbance", "motor_disturbance"):
            object.__setattr__(self, name, positive(f"kalman.{name}", getattr(self, name)))
        if self.sample_time is not None:
            object.__setattr__(
                self, "sample_time", positive("kalman.sample_time", self.sample_time)
            )


@dataclass(frozen=True, eq=False)
class ObserverModel:
    """``ẋ_o = A x_o + B [sin q, τ] + G w``, ``y = C x_o`` of the module docstring."""

    A: Array
    B: Array
    G: Array
    C: Array

    @classmethod
    def from_nominal(cls, p: PlantParameters) -> ObserverModel:
        """The augmented model of the nominal parameters ``p``."""
        A = np.zeros((7, 7))
        A[0, 2] = A[1, 3] = 1.0
        A[2, 0], A[2, 1], A[2, 4] = -p.K / p.J, p.K / p.J, 1.0 / p.J
        A[3, 0], A[3, 1], A[3, 6] = p.K / p.I, -p.K / p.I, 1.0 / p.I
        A[4, 5] = 1.0
        B = np.zeros((7, 2))
        B[2, 0] = -p.mgL / p.J
        B[3, 1] = 1.0 / p.I
        G = np.zeros((7, 2))
        G[5, 0] = G[6, 1] = 1.0
        C = np.zeros((2, 7))
        C[0, 0] = C[1, 1] = 1.0
        return cls(A=A, B=B, G=G, C=C)


def kalman_gain(model: ObserverModel, weights: KalmanWeights, sample_time: float) -> Array:
    """Steady-state Kalman gain ``L`` (7, 2) with ``A − L C`` Hurwitz.

    Solves ``A P + P Aᵀ − P Cᵀ R⁻¹ C P + G W Gᵀ = 0`` with ``W =
    diag(link_disturbance, motor_disturbance)`` and ``R = σ² Ts I₂``.

    Raises
    ------
    DesignError
        If the Riccati equation has no stabilising solution, naming the keys.
    """
    Ts = positive("kalman.sample_time", sample_time)
    W = np.diag([weights.link_disturbance, weights.motor_disturbance])
    r = weights.measurement_noise**2 * Ts
    # readings scaled to unit noise (C/√r, R = I): R ~ 1e-10 beside W ~ 1e3
    # makes the unscaled Hamiltonian pencil too ill-conditioned to reorder
    C = model.C / math.sqrt(r)
    try:
        P = scipy.linalg.solve_continuous_are(model.A.T, C.T, model.G @ W @ model.G.T, np.eye(2))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(
            "the Kalman filter's Riccati equation has no stabilising solution for "
            f"[controller.kalman] measurement_noise, link_disturbance, motor_disturbance: {exc}"
        ) from exc
    L = np.asarray(P @ C.T / math.sqrt(r), dtype=float)
    poles = np.linalg.eigvals(model.A - L @ model.C)
    if not (np.all(np.isfinite(L)) and np.all(poles.real < 0.0)):
        raise DesignError(
            "the Kalman filter of [controller.kalman] is not stable (ill-conditioned "
            "noise intensities); bring measurement_noise, link_disturbance and "
            "motor_disturbance closer together"
        )
    return L


def filter_part(model: ObserverModel, L: Array) -> tuple[Array, Array]:
    """The filter ``ẋ̂ = (A − L C) x̂ + [L, B] [q, θ, sin q, τ]`` as ``(A − L C, [L, B])``."""
    return model.A - L @ model.C, np.hstack([L, model.B])
