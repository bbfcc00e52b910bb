"""Equations of motion (4)-(5) of the (true) flexible-joint plant."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import finite


@dataclass(frozen=True)
class InitialState:
    """Plant state at t = 0, (49) and (53).

    Parameters
    ----------
    q, theta : float
        Link and motor angles, rad.
    q_dot, theta_dot : float
        Link and motor angular velocities, rad/s.
    """

    q: float = 0.0
    theta: float = 0.0
    q_dot: float = 0.0
    theta_dot: float = 0.0

    def __post_init__(self) -> None:
        for name in ("q", "theta", "q_dot", "theta_dot"):
            object.__setattr__(self, name, finite(f"initial_state.{name}", getattr(self, name)))

    def as_array(self) -> np.ndarray:
        """``[q, θ, q̇, θ̇]``."""
        return np.array([self.q, self.theta, self.q_dot, self.theta_dot])


def plant_accelerations(
    q: float,
    theta: float,
    tau: float,
    eps_link: float,
    eps_motor: float,
    mgL: float,
    I: float,  # noqa: E741 - the paper's symbol
    J: float,
    K: float,
    sin_q: float | None = None,
) -> tuple[float, float]:
    """Angular accelerations ``(q̈, θ̈)`` from (4)-(5), rad/s².

    ``Ĵ q̈ + K̂(q − θ) + m̂gL̂ sin q = ε1`` and ``Î θ̈ − K̂(q − θ) = τ + ε2``,
    written with plain arithmetic so the compiled kernel reuses this source.

    Parameters
    ----------
    q, theta : float
        Link and motor angles, rad (the velocities enter only through ε).
    tau : float
        Motor torque, N·m.
    eps_link, eps_motor : float
        External disturbances ε1, ε2, N·m.
    mgL, I, J, K : float
        True-plant m̂ĝL̂ (N·m), Î, Ĵ (kg·m²), K̂ (N·m/rad).
    sin_q : float, optional
        ``sin q`` where the caller computed it (the sampled engines, with
        :func:`~flexjoint.model.sine.sine`); ``numpy.sin(q)`` otherwise.
    """
    if sin_q is None:
        sin_q = np.sin(q)
    spring = K * (q - theta)
    q_ddot = (eps_link - spring - mgL * sin_q) / J
    theta_ddot = (spring + tau + eps_motor) / I
    return q_ddot, theta_ddot
