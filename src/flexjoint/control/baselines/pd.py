"""PD on the motor angle with gravity compensation, from positions only.

Tomei, P. (1991). "A simple PD controller for robots with elastic joints."
IEEE Transactions on Automatic Control, 36(10), 1208-1213.

Measures θ (and nothing else); the motor velocity comes from a first-order
"dirty" derivative of θ. At a set-point the law is Tomei's
``τ = k_p(θ_d − θ) − k_d θ̇ + mgL sin q_d`` with ``θ_d = q_d + mgL sin(q_d)/K``;
for a moving reference θ_d, θ̇_d and the torque feed-forward come from the
nominal model's inverse dynamics, which reduce to Tomei's at rest.

Tomei's global result needs ``K > mgL`` (a stiff enough spring). The paper's
joint has K = 10 < mgL = 19.6 N·m, so only local stability at the set-point
holds, shown by the closed-loop eigenvalues in the tests.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..._validation import positive
from ...model.params import PlantParameters
from ..base import Controller, MotorFeedforward, controller_inputs
from ..laws import TorqueLaw
from ..linear import LinearPart


@dataclass(frozen=True)
class PDSettings:
    """Gains of the PD baseline.

    Defaults: the best of a 10 × 10 grid (``examples/tune_baselines.py``, the
    same procedure for every baseline), rounded.

    Parameters
    ----------
    kp : float
        Motor-angle stiffness k_p, N·m/rad (> 0).
    kd : float
        Motor-velocity damping k_d, N·m·s/rad (> 0).
    derivative_time_constant : float
        T_d of the dirty derivative ``s/(T_d s + 1)`` of θ, s (> 0).
    """

    type: ClassVar[str] = "pd"
    kp: float = 3.25
    kd: float = 7.17
    derivative_time_constant: float = 0.01

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "derivative_time_constant"):
            object.__setattr__(self, name, positive(f"controller.{name}", getattr(self, name)))


def pd_controller(nominal: PlantParameters, settings: PDSettings) -> Controller:
    """The PD baseline for the ``nominal`` model: one state (the derivative filter)."""
    kp, kd, td = settings.kp, settings.kd, settings.derivative_time_constant
    inputs = controller_inputs(2)  # q, θ, τ, reference; reads θ only
    A = np.array([[-1.0 / td]])
    B = np.zeros((1, len(inputs)))
    B[0, 1] = 1.0 / td
    # θ̇_f = (θ − x_f)/T_d;  v = −k_p θ − k_d θ̇_f + (feed-forward of the reference)
    C = np.array([[kd / td]])
    D = np.zeros((1, len(inputs)))
    D[0, 1] = -kp - kd / td

    # kp θ_d + kd θ̇_d + τ_ff
    feedforward = MotorFeedforward(nominal, np.array([[kp, kd, 1.0]]))

    return Controller(
        name="pd",
        linear=LinearPart(A, B, C, ("theta_filter",), inputs, ("tau",), D),
        law=TorqueLaw.LINEAR,
        law_params=np.zeros(1),
        start=lambda q0, theta0, r0: np.array([theta0]),
        feedforward=feedforward,
    )
