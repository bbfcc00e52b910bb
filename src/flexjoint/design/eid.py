"""The EID design: settings in, gains and certificate out, (16)-(47)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from typing import ClassVar

import control
import numpy as np
from numpy.typing import NDArray

from .._html import html_table
from .._validation import positive
from ..errors import ParameterError
from ..model.params import PlantParameters
from .certificate import StabilityCertificate, certify, gf_system
from .error_system import ErrorSystem
from .filters import LowPassFilter
from .gains import FeedbackWeights, ObserverWeights, feedback_gain, observer_gain


class TrackerStart(Enum):
    """Initial state of the time-derivative tracker (13)."""

    MEASURED = "measured"
    """``z(0) = [q(0), 0, 0, 0]``: no initial jump (peak torque ~70 N·m on the tracking preset)."""
    ZERO = "zero"
    """``z(0) = 0``: the tracker must catch up with q(0); the converter then peaks
    near 1e6 N·m in the first 10 ms when q(0) ≠ 0."""


class ObserverStart(Enum):
    """Initial state ê(0) of the observer (19)."""

    MEASURED = "measured"
    """``ê(0) = y(0)``, the error the tracker reports at t = 0."""
    ZERO = "zero"
    """``ê(0) = 0``."""


@dataclass(frozen=True)
class EIDSettings:
    """Every design choice of the EID controller, (13), (19)-(44).

    Parameters
    ----------
    gamma : float
        Tracker bandwidth γ of (13), rad/s (> 0).
    observer : ObserverWeights
        ρ, Q1, R1 of (21).
    feedback : FeedbackWeights
        Q2, R2 of (42).
    lowpass : LowPassFilter
        F(s) of (33); the paper's (40) is first order.
    disturbance_bandwidth : float
        ω_r of (34), rad/s (> 0); used for the filter check only.
    tracker_start, observer_start : TrackerStart, ObserverStart
        Initial states of tracker and observer.
    """

    type: ClassVar[str] = "eid"
    gamma: float
    observer: ObserverWeights
    feedback: FeedbackWeights
    lowpass: LowPassFilter
    disturbance_bandwidth: float = 5.0
    tracker_start: TrackerStart = TrackerStart.MEASURED
    observer_start: ObserverStart = ObserverStart.MEASURED

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", positive("controller.gamma", self.gamma))
        object.__setattr__(
            self,
            "disturbance_bandwidth",
            positive("controller.disturbance_bandwidth", self.disturbance_bandwidth),
        )
        for name, kind in (
            ("observer", ObserverWeights),
            ("feedback", FeedbackWeights),
            ("lowpass", LowPassFilter),
            ("tracker_start", TrackerStart),
            ("observer_start", ObserverStart),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ParameterError(
                    f"controller.{name} must be a {kind.__name__}, got {getattr(self, name)!r}"
                )


@dataclass(frozen=True, eq=False)
class EIDDesign:
    """Gains of the EID controller designed from the nominal model.

    Attributes
    ----------
    nominal : PlantParameters
        The model the design (and the converter (15)) uses.
    settings : EIDSettings
        The choices the gains follow from.
    system : ErrorSystem
        (A, B, C) of (17).
    Kl : ndarray, shape (4, 4)
        Observer gain (23).
    Kf : ndarray, shape (1, 4)
        Feedback gain (44).
    """

    nominal: PlantParameters
    settings: EIDSettings
    system: ErrorSystem = field(repr=False)
    Kl: NDArray[np.float64] = field(repr=False)
    Kf: NDArray[np.float64] = field(repr=False)

    @classmethod
    def from_settings(cls, nominal: PlantParameters, settings: EIDSettings) -> EIDDesign:
        """Compute the gains (23) and (44) for ``settings`` on the ``nominal`` model."""
        system = ErrorSystem.from_nominal(nominal)
        return cls(
            nominal=nominal,
            settings=settings,
            system=system,
            Kl=observer_gain(system, settings.observer),
            Kf=feedback_gain(system, settings.feedback),
        )

    def error_statespace(self) -> control.StateSpace:
        """The error system (16)-(17) ``ė = A e + B u_e``, ``y = C e`` (python-control)."""
        return control.ss(
            self.system.A,
            self.system.B,
            self.system.C,
            0.0,
            inputs=["u_e"],
            outputs=["e1", "e2", "e3", "e4"],
            states=["e1", "e2", "e3", "e4"],
            name="error_system",
        )

    def gf_statespace(self) -> control.StateSpace:
        """``G(s)F(s)`` of (45)-(46), whose H∞ norm is condition 2) (python-control)."""
        A, B, C, D = gf_system(self.system, self.Kl, self.settings.lowpass)
        return control.ss(A, B, C, D, inputs=["delta_hat"], outputs=["delta_tilde"], name="GF")

    def _repr_html_(self) -> str:
        """Settings, gains and certificate as tables, for notebooks."""
        s = self.settings
        rows = [
            ("tracker γ of (13)", f"{s.gamma:g}"),
            ("observer ρ of (21)", f"{s.observer.rho:g}"),
            ("feedback q2 of (42)", f"{s.feedback.q2:g}"),
            ("filter T of (40)", f"{s.lowpass.time_constant:g} s"),
            ("K_f of (41)", ", ".join(f"{k:.5g}" for k in np.ravel(self.Kf))),
            ("K_l of (20), column 1", ", ".join(f"{k:.5g}" for k in self.Kl[:, 0])),
        ]
        return html_table("EID design", rows) + self.certificate._repr_html_()

    @cached_property
    def certificate(self) -> StabilityCertificate:
        """Conditions 1) and 2) evaluated for these gains."""
        return certify(
            self.system,
            self.Kl,
            self.Kf,
            self.settings.lowpass,
            self.settings.disturbance_bandwidth,
        )
