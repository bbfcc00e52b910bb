"""Sliding-mode control with a boundary layer on the error system (17).

Slotine, J.-J. E., and Li, W. (1991). Applied Nonlinear Control, ch. 7
(boundary-layer sliding control). Prentice Hall.

Position-only: the error ``e_s`` comes from the tracker (13), as in EID, or with
``measurement = "kalman"`` from a Kalman filter's state (:mod:`.kalman_derivatives`). The
surface ``s = c·e_s`` with ``c = [λ³, 3λ², 3λ, 1]`` (all three sliding poles
at −λ); the law on the error system ``ė = A e + B(u_e + δ)`` is

    u_e = −c A e_s − k sat(s/φ)

(``c B = 1``), then the converter (15). Outside the layer |s| ≤ φ, ``s ṡ < 0``
whenever ``k > |δ|``; inside, s settles to ``O(φ |δ| / k)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..._validation import positive
from ...design.error_system import ErrorSystem
from ...design.kalman import KalmanWeights
from ...errors import ParameterError
from ...model.params import PlantParameters
from ..base import Controller, controller_inputs
from ..eid import converter_constants
from ..laws import TorqueLaw
from ..linear import LinearPart
from ..tracker import tracker_error_maps, tracker_matrices, tracker_start
from .fl import FLMeasurement, needs_kalman
from .kalman_derivatives import estimated_controller


@dataclass(frozen=True)
class SMCSettings:
    """Settings of the sliding-mode baseline.

    Defaults: the best of an 8 × 8 grid over λ and k at φ = 1
    (``examples/tune_baselines.py``).

    Parameters
    ----------
    surface_pole : float
        λ: the sliding surface's three poles at −λ, rad/s (> 0).
    switching_gain : float
        k, rad/s⁴ (> 0): must exceed the lumped disturbance |δ|.
    boundary_layer : float
        φ, rad/s³ (> 0): width of the layer where sat is linear.
    gamma : float
        Tracker bandwidth γ of (13), rad/s (> 0); read by ``measurement = "tracker"``.
    measurement : FLMeasurement
        ``tracker`` or ``kalman`` (where e_s comes from).
    kalman : KalmanWeights, optional
        ``[controller.kalman]``: the filter of ``measurement = "kalman"`` (required there).
    """

    type: ClassVar[str] = "smc"
    surface_pole: float = 2.0
    switching_gain: float = 100.0
    boundary_layer: float = 1.0
    gamma: float = 300.0
    measurement: FLMeasurement = FLMeasurement.TRACKER
    kalman: KalmanWeights | None = None

    def __post_init__(self) -> None:
        for name in ("surface_pole", "switching_gain", "boundary_layer", "gamma"):
            object.__setattr__(self, name, positive(f"controller.{name}", getattr(self, name)))
        if self.measurement not in (FLMeasurement.TRACKER, FLMeasurement.KALMAN):
            raise ParameterError(
                f"controller.measurement of smc must be one of tracker, kalman, got "
                f"{getattr(self.measurement, 'value', self.measurement)!r}"
            )
        needs_kalman(self.measurement, self.kalman)


def smc_controller(
    nominal: PlantParameters, settings: SMCSettings, sample_time: float | None = None
) -> Controller:
    """The sliding-mode baseline for the ``nominal`` model: the tracker's 4 states, or
    the Kalman filter's 7 (``sample_time``, s: the period of the readings' noise)."""
    lam = settings.surface_pole
    c = np.array([lam**3, 3.0 * lam**2, 3.0 * lam, 1.0])
    A = ErrorSystem.from_nominal(nominal).A
    if settings.measurement is FLMeasurement.KALMAN:
        assert settings.kalman is not None  # SMCSettings' check
        sliding = (settings.switching_gain, settings.boundary_layer, c)
        return estimated_controller("smc", nominal, settings.kalman, sample_time, -(c @ A),
                                    sliding)  # fmt: skip
    Az, bz = tracker_matrices(settings.gamma)
    E_z, E_w = tracker_error_maps()
    B = np.zeros((4, 7))
    B[:, 0] = bz
    # outputs: equivalent control −cA e_s, z2, z3, s = c e_s
    C = np.zeros((4, 4))
    D = np.zeros((4, 7))
    C[0], D[0] = -(c @ A) @ E_z, -(c @ A) @ E_w
    C[1, 1] = C[2, 2] = 1.0
    C[3], D[3] = c @ E_z, c @ E_w
    params = np.concatenate(
        [converter_constants(nominal), [settings.switching_gain, settings.boundary_layer]]
    )
    return Controller(
        name="smc",
        linear=LinearPart(
            Az, B, C, ("z1", "z2", "z3", "z4"), controller_inputs(1), ("u_eq", "z2", "z3", "s"), D
        ),
        law=TorqueLaw.SLIDING,
        law_params=params,
        start=tracker_start,
    )
