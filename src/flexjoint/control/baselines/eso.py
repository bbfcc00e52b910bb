"""Linear active disturbance rejection control (ADRC) on the 4th-order chain.

Han, J. (2009). "From PID to active disturbance rejection control." IEEE
Transactions on Industrial Electronics, 56(3), 900-906; Gao, Z. (2003).
"Scaling and bandwidth-parameterization based controller tuning." Proc.
American Control Conference, 4989-4996.

Position-only: the plant is treated as ``q⁽⁴⁾ = f + b0 τ`` with
``b0 = K/(IJ)`` of the nominal model and everything else (gravity, spring,
mismatch, ε) lumped into the total disturbance f. A 5th-order linear extended
state observer on the measured q and the *applied* torque estimates
``[q, q̇, q̈, q⁽³⁾, f]`` with all poles at −ω_o; the law
``τ = (q_d⁽⁴⁾ + k·(ξ_d − ξ̂) − f̂)/b0`` puts the controller poles at −ω_c.
Feeding the ESO the applied torque keeps it consistent under saturation.

Written here: pyadrc stops at 2nd-order plants, and no maintained library
offers an n-th order linear ADRC; it is 20 lines of matrices.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ..._validation import positive
from ...model.params import PlantParameters
from ..base import Controller, controller_inputs
from ..laws import TorqueLaw
from ..linear import LinearPart

ORDER = 4


@dataclass(frozen=True)
class ESOSettings:
    """Bandwidths of the ADRC baseline (Gao 2003).

    Defaults: the best of an 8 × 7 grid (``examples/tune_baselines.py``) with ω_o
    capped at 300 rad/s, the EID tracker's γ, so both differentiate q alike.

    Parameters
    ----------
    observer_bandwidth : float
        ω_o, rad/s (> 0): ESO poles all at −ω_o.
    controller_bandwidth : float
        ω_c, rad/s (> 0): closed-loop poles of the estimated chain at −ω_c.
    """

    type: ClassVar[str] = "eso"
    observer_bandwidth: float = 40.0
    controller_bandwidth: float = 4.0

    def __post_init__(self) -> None:
        for name in ("observer_bandwidth", "controller_bandwidth"):
            object.__setattr__(self, name, positive(f"controller.{name}", getattr(self, name)))


def eso_controller(nominal: PlantParameters, settings: ESOSettings) -> Controller:
    """The ADRC baseline: 5 ESO states, a linear torque law."""
    b0 = nominal.K / (nominal.I * nominal.J)
    wo, wc = settings.observer_bandwidth, settings.controller_bandwidth
    n = ORDER + 1
    L = np.array([comb(n, i) * wo**i for i in range(1, n + 1)])
    k = np.array([comb(ORDER, i) * wc ** (ORDER - i) for i in range(ORDER)])
    A = np.eye(n, k=1)
    A[:, 0] -= L
    inputs = controller_inputs(1)  # q, τ, reference
    B = np.zeros((n, len(inputs)))
    B[:, 0] = L
    B[ORDER - 1, 1] = b0
    C = np.zeros((1, n))
    C[0, :ORDER] = -k / b0
    C[0, ORDER] = -1.0 / b0
    D = np.zeros((1, len(inputs)))
    D[0, 2 : 2 + ORDER] = k / b0
    D[0, 2 + ORDER] = 1.0 / b0
    labels = ("q_hat", "q_hat_d1", "q_hat_d2", "q_hat_d3", "f_hat")
    return Controller(
        name="eso",
        linear=LinearPart(A, B, C, labels, inputs, ("tau",), D),
        law=TorqueLaw.LINEAR,
        law_params=np.zeros(1),
        start=_start,
        estimate_output=None,
    )


def _start(q0: float, theta0: float, r0: NDArray[np.float64]) -> NDArray[np.float64]:
    x = np.zeros(ORDER + 1)
    x[0] = q0
    return x
