"""Exact feedback linearisation of the nominal model with LQR on the linear chain.

Spong, M. W. (1987). "Modeling and control of elastic joint robots."
ASME Journal of Dynamic Systems, Measurement, and Control, 109(4), 310-319;
De Luca, A. (1988). "Dynamic control of robots with joint elasticity."
Proc. IEEE International Conference on Robotics and Automation, 152-158.

The link angle is flat: with ``ξ = [q, q̇, q̈, q⁽³⁾]`` the nominal model reads
``ξ̇ = A ξ + B(u_e + q_d⁽⁴⁾ + (K/J) q̈_d)`` (the error system (17)) once the
torque is the inverse (15). The law is then ``u_e = K_f (ξ − ξ_d)`` with K_f the
LQR (41)-(44) on the error system: the same gain EID uses, without the
observer and the EID estimate. It needs q̇, q̈, q⁽³⁾:

- ``measurement = "oracle"`` computes them from measured q, θ, q̇, θ̇ (not
  position-only; the best any model-based controller can do without
  disturbance estimation);
- ``measurement = "tracker"`` takes them from the time-derivative tracker
  (13), the same one EID uses (position-only);
- ``measurement = "kalman"`` computes them, as the oracle does, from the
  estimates of the Kalman filter EID's ``estimator = "observer"`` uses
  (:mod:`.kalman_derivatives`; position-only, made for coarse encoders).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import ClassVar

import numpy as np

from ..._validation import positive
from ...design.error_system import ErrorSystem
from ...design.gains import FeedbackWeights, feedback_gain
from ...design.kalman import KalmanWeights
from ...errors import ParameterError
from ...model.params import PlantParameters
from ..base import Controller, controller_inputs
from ..eid import converter_constants
from ..laws import TorqueLaw
from ..linear import LinearPart
from ..tracker import tracker_error_maps, tracker_matrices, tracker_start
from .kalman_derivatives import estimated_controller

ORACLE_Q2 = 1e4
"""Q2 scale of the full-state variant: the best of the same grid."""


class FLMeasurement(Enum):
    """Where feedback linearisation gets the derivatives of q from."""

    TRACKER = "tracker"
    """The tracker (13) on the measured q: position-only."""
    ORACLE = "oracle"
    """The nominal model on measured q, θ, q̇, θ̇: full state."""
    KALMAN = "kalman"
    """The nominal model on a Kalman filter's estimates from q and θ: position-only."""


@dataclass(frozen=True)
class FLSettings:
    """Settings of the feedback-linearising baseline.

    Default Q2: the best of a 15-point grid (``examples/tune_baselines.py``) for
    the tracker variant; :data:`ORACLE_Q2` is the oracle's.

    Parameters
    ----------
    feedback : FeedbackWeights
        Q2, R2 of the LQR (42).
    gamma : float
        Tracker bandwidth γ of (13), rad/s (> 0); read by ``measurement = "tracker"``.
    measurement : FLMeasurement
    kalman : KalmanWeights, optional
        ``[controller.kalman]``: the filter of ``measurement = "kalman"`` (required there).
    """

    type: ClassVar[str] = "fl"
    feedback: FeedbackWeights = field(default_factory=lambda: FeedbackWeights(q2=31.6))
    gamma: float = 300.0
    measurement: FLMeasurement = FLMeasurement.TRACKER
    kalman: KalmanWeights | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", positive("controller.gamma", self.gamma))
        if not isinstance(self.measurement, FLMeasurement):
            allowed = ", ".join(m.value for m in FLMeasurement)
            raise ParameterError(
                f"controller.measurement must be one of {allowed}, got {self.measurement!r}"
            )
        needs_kalman(self.measurement, self.kalman)


def needs_kalman(measurement: FLMeasurement, kalman: object) -> None:
    """Refuse ``measurement = "kalman"`` without a ``[controller.kalman]`` table."""
    if measurement is FLMeasurement.KALMAN and not isinstance(kalman, KalmanWeights):
        raise ParameterError(
            "controller.kalman must be given (measurement_noise, link_disturbance, "
            'motor_disturbance) with measurement = "kalman"'
        )


def fl_controller(
    nominal: PlantParameters, settings: FLSettings, sample_time: float | None = None
) -> Controller:
    """The feedback-linearising baseline for the ``nominal`` model; ``sample_time`` (s)
    is the period of the readings' noise a Kalman filter is designed for."""
    system = ErrorSystem.from_nominal(nominal)
    Kf = feedback_gain(system, settings.feedback)[0]
    conv = converter_constants(nominal)
    if settings.measurement is FLMeasurement.KALMAN:
        assert settings.kalman is not None  # FLSettings' check
        return estimated_controller("fl", nominal, settings.kalman, sample_time, np.ravel(Kf))
    if settings.measurement is FLMeasurement.ORACLE:
        inputs = controller_inputs(4)
        empty = LinearPart(
            np.zeros((0, 0)),
            np.zeros((0, len(inputs))),
            np.zeros((1, 0)),
            (),
            inputs,
            ("unused",),
        )
        extra = [nominal.mgL / nominal.J, nominal.K / nominal.J]
        return Controller(
            name="fl-oracle",
            linear=empty,
            law=TorqueLaw.ORACLE,
            law_params=np.concatenate([conv, Kf, extra]),
            start=lambda q0, theta0, r0: np.zeros(0),
        )
    Az, bz = tracker_matrices(settings.gamma)
    E_z, E_w = tracker_error_maps()
    B = np.zeros((4, 7))
    B[:, 0] = bz
    C = np.zeros((3, 4))
    C[0] = Kf @ E_z
    C[1, 1] = C[2, 2] = 1.0
    D = np.zeros((3, 7))
    D[0] = Kf @ E_w
    return Controller(
        name="fl",
        linear=LinearPart(
            Az, B, C, ("z1", "z2", "z3", "z4"), controller_inputs(1), ("u_e", "z2", "z3"), D
        ),
        law=TorqueLaw.CONVERTER,
        law_params=conv,
        start=tracker_start,
    )
