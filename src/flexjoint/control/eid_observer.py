"""The EID controller with the Kalman estimator as a :class:`Controller`.

A linear part (Kalman filter, F(s) on the disturbance estimates, the
feedback of :mod:`flexjoint.design.observer_eid`) reading q, θ, ``sin q`` of
the measured angle and the applied torque, plus the linear torque law. The
estimator is driven by the torque that actually acts, so actuator saturation
never winds up its estimate (the anti-windup rules have nothing to hold).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..design.observer_eid import CONTROLLER_OUTPUTS, ObserverEIDDesign
from .base import FEATURES, Controller, MotorFeedforward, controller_inputs
from .laws import TorqueLaw
from .linear import LinearPart

Array = NDArray[np.float64]


def observer_eid_controller(design: ObserverEIDDesign) -> Controller:
    """The position-only EID controller of ``design`` (Kalman estimator).

    Starts from the first readings with zero velocity and disturbance
    estimates, the filter at zero.
    """
    A, B_io, C, states = design.linear_part
    inputs = controller_inputs(2, FEATURES[:1])
    B = np.zeros((A.shape[0], len(inputs)))
    B[:, :4] = B_io  # q, θ, sin q, τ; the reference enters through the output only
    k = design.k_state
    # τ's reference part: τ_d − k·[q_d, θ_d, q̇_d, θ̇_d]
    D = np.zeros((len(CONTROLLER_OUTPUTS), len(inputs)))
    D[0, 4] = -k[0]
    D[0, 5] = -k[2]
    coefficients = np.zeros((len(CONTROLLER_OUTPUTS), 3))
    coefficients[0] = [-k[1], -k[3], 1.0]
    linear = LinearPart(A, B, C, states, inputs, CONTROLLER_OUTPUTS, D)
    feedforward = MotorFeedforward(design.nominal, coefficients)

    def start(q0: float, theta0: float, reference0: Array) -> Array:
        x = np.zeros(A.shape[0])
        x[0], x[1] = q0, theta0
        return x

    return Controller(
        name="eid",
        linear=linear,
        law=TorqueLaw.LINEAR,
        law_params=np.zeros(1),
        start=start,
        feedforward=feedforward,
        estimate_output="d_tilde",
    )
