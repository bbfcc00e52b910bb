"""Low-pass filters F(s) of the EID estimator, (33)-(34) and (40)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
import scipy.signal
from numpy.typing import NDArray

from .._validation import positive, positive_int
from ..errors import ParameterError


class FilterKind(Enum):
    """Family of the unity-DC-gain low-pass filter."""

    BINOMIAL = "binomial"
    """``F(s) = 1/(Ts + 1)ⁿ``; order 1 is the paper's (40)."""
    BUTTERWORTH = "butterworth"
    """Butterworth of order n with cut-off ``1/T`` rad/s."""


@dataclass(frozen=True)
class LowPassFilter:
    """The filter ``F(s)`` with ``F(0) = 1`` applied to the EID estimate, (33).

    Parameters
    ----------
    time_constant : float
        T, s (> 0). Cut-off angular frequency is ``1/T`` rad/s for both kinds
        (for the binomial filter of order n the −3 dB point is lower).
    order : int
        Filter order n in [1, 8].
    kind : FilterKind
        Binomial (the paper's family) or Butterworth.
    """

    time_constant: float
    order: int = 1
    kind: FilterKind = FilterKind.BINOMIAL

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "time_constant", positive("filter.time_constant", self.time_constant)
        )
        object.__setattr__(self, "order", positive_int("filter.order", self.order, 8))
        if not isinstance(self.kind, FilterKind):
            allowed = ", ".join(k.value for k in FilterKind)
            raise ParameterError(f"filter.kind must be one of {allowed}, got {self.kind!r}")

    @property
    def cutoff(self) -> float:
        """Nominal cut-off angular frequency ``1/T``, rad/s."""
        return 1.0 / self.time_constant

    def transfer_function(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Numerator and denominator of F(s), highest power first, ``num[-1] == den[-1]``."""
        if self.kind is FilterKind.BINOMIAL:
            den = np.array(
                [
                    math.comb(self.order, k) * self.time_constant ** (self.order - k)
                    for k in range(self.order + 1)
                ]
            )
            return np.array([1.0]), den
        _, poles, gain = scipy.signal.buttap(self.order)
        den = np.real(np.poly(poles * self.cutoff))
        return np.array([float(np.real(gain)) * self.cutoff**self.order]), den

    def gain(self, omega: NDArray[np.float64] | float) -> NDArray[np.float64]:
        """``|F(jω)|`` at angular frequencies ``omega`` (rad/s)."""
        num, den = self.transfer_function()
        s = 1j * np.asarray(omega, dtype=float)
        return np.asarray(np.abs(np.polyval(num, s) / np.polyval(den, s)))

    def estimator_realization(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """State-space ``(Af, Bf, Cf)`` of ``F/(1 − F)``.

        With ``u_e = û_e − δ̃`` (35) the estimate (32) is ``δ̂ = v + δ̃`` where
        ``v = B⁺K_l(y − ŷ)``, so ``δ̃ = F δ̂`` is ``δ̃ = F/(1 − F) · v``: an
        integrator-containing, strictly proper system with no algebraic loop.
        For (40) it is ``δ̃ = v/(Ts)``.
        """
        num, den = self.transfer_function()
        rest = den.copy()
        rest[-1] -= num[-1]  # D − N: the constant terms cancel (unity DC gain)
        rest[-1] = 0.0
        A, B, C, D = scipy.signal.tf2ss(num, rest)
        if np.any(D != 0.0):
            raise AssertionError("F/(1-F) must be strictly proper")
        return np.asarray(A, float), np.asarray(B, float), np.asarray(C, float)
