"""Reference signals q_d(t) with their derivatives up to 4th order, as (15) needs.

Every reference returns ``evaluate(t)`` of shape ``(5, len(t))`` holding
``q_d, q̇_d, q̈_d, q_d⁽³⁾, q_d⁽⁴⁾`` (rad, rad/s, ..., rad/s⁴), computed in
closed form, never by finite differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg
from numpy.polynomial import Polynomial
from numpy.typing import ArrayLike, NDArray

from ._validation import finite, in_range, non_negative, positive
from .errors import ParameterError

LARGEST = 1e6
"""Largest magnitude of a filtered sinusoid's coefficients, amplitude, frequency
and start (1/s², 1/s, rad/s², rad/s, rad, rad/s)."""
DERIVATIVES = 5
"""Number of rows of ``evaluate``: q_d and its first four derivatives."""


class Reference:
    """Base of the reference signals."""

    def evaluate(self, t: ArrayLike) -> NDArray[np.float64]:
        """``[q_d, q̇_d, q̈_d, q_d⁽³⁾, q_d⁽⁴⁾]`` at times ``t`` (s), shape ``(5, n)``."""
        raise NotImplementedError

    @property
    def rate(self) -> float:
        """How fast the reference moves, rad/s (0 for a constant): with the plant's
        and the disturbances', it sets the automatic integration step."""
        return 0.0


BOUND_CHECK_POINTS = 201
"""Times in ``[0, duration]`` at which :func:`first_time_beyond` evaluates a reference
(an unstable filter grows monotonically, so its end is where it is largest)."""


def first_time_beyond(reference: Reference, duration: float, bound: float) -> float | None:
    """The first of :data:`BOUND_CHECK_POINTS` times in ``[0, duration]`` (s) at which
    ``|q_d| > bound`` (rad) or a signal is not finite, or None."""
    times = np.linspace(0.0, duration, BOUND_CHECK_POINTS)
    with np.errstate(all="ignore"):
        signals = reference.evaluate(times)
        bad = ~np.all(np.isfinite(signals), axis=0) | (np.abs(signals[0]) > bound)
    return float(times[np.argmax(bad)]) if bad.any() else None


def reference_beyond_message(key: str, reference: Reference, time: float, bound: float) -> str:
    """Why a scenario whose reference ``key`` leaves ``bound`` at ``time`` is refused."""
    hint = (
        ": its filter has a growing mode (a0 < 0 or a1 < 0)"
        if isinstance(reference, FilteredSinusoid)
        else ""
    )
    return (
        f"{key}: q_d leaves solver.state_bound ({bound:g} rad) or stops being finite by "
        f"t = {time:.3g} s, where the run would stop{hint}"
    )


@dataclass(frozen=True)
class SetPoint(Reference):
    """Constant desired angle ``value`` (rad), Remark 1."""

    value: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", finite("reference.value", self.value))

    def evaluate(self, t: ArrayLike) -> NDArray[np.float64]:
        n = np.size(t)
        out = np.zeros((DERIVATIVES, n))
        out[0] = self.value
        return out


@dataclass(frozen=True)
class FilteredSinusoid(Reference):
    """Solution of ``q̈_d + a1 q̇_d + a0 q_d = amplitude · sin(frequency·t + phase)``.

    The paper's trajectory (52)-(53) is :func:`paper_trajectory`. The signal
    is the output of the autonomous linear system ``X' = M X`` with
    ``X = [q_d, q̇_d, sin(ωt+φ), cos(ωt+φ)]``, evaluated in closed form with
    real arithmetic (particular sinusoid plus the homogeneous solution, for
    distinct real, repeated or complex roots), or by the matrix exponential
    at resonance.

    Parameters
    ----------
    a0, a1 : float
        Coefficients of the filter, 1/s² and 1/s (finite).
    amplitude : float
        rad/s² (finite).
    frequency : float
        rad/s (>= 0).
    q0, q_dot0 : float
        ``q_d(0)`` (rad) and ``q̇_d(0)`` (rad/s).
    phase : float
        rad.
    """

    a0: float
    a1: float
    amplitude: float
    frequency: float
    q0: float = 0.0
    q_dot0: float = 0.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        for name in ("a0", "a1", "amplitude", "q0", "q_dot0", "phase"):
            object.__setattr__(self, name, finite(f"reference.{name}", getattr(self, name)))
        object.__setattr__(self, "frequency", non_negative("reference.frequency", self.frequency))
        for name in ("a0", "a1", "amplitude", "frequency", "q0", "q_dot0"):
            # beyond this the closed form's products overflow a double
            in_range(f"reference.{name}", getattr(self, name), -LARGEST, LARGEST)

    @cached_property
    def rate(self) -> float:
        """The larger of the forcing's frequency and the filter's root moduli, rad/s
        (kept: ``np.roots`` costs 30 µs, and every run reads it)."""
        roots = np.roots([1.0, self.a1, self.a0]) if self.a0 or self.a1 else np.zeros(1)
        return float(max(self.frequency, np.max(np.abs(roots))))

    def _system(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        w = self.frequency
        M = np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [-self.a0, -self.a1, self.amplitude, 0.0],
                [0.0, 0.0, 0.0, w],
                [0.0, 0.0, -w, 0.0],
            ]
        )
        X0 = np.array([self.q0, self.q_dot0, np.sin(self.phase), np.cos(self.phase)])
        return M, X0

    def _particular(self) -> tuple[float, float] | None:
        """``(A_s, A_c)`` of ``q_p = A_s sin(ωt+φ) + A_c cos(ωt+φ)``; None at resonance."""
        w = self.frequency
        matrix = np.array([[self.a0 - w * w, -self.a1 * w], [self.a1 * w, self.a0 - w * w]])
        if abs(np.linalg.det(matrix)) < 1e-12 * max(1.0, self.a0**2, (self.a1 * w) ** 2):
            return None
        a_s, a_c = np.linalg.solve(matrix, [self.amplitude, 0.0])
        return float(a_s), float(a_c)

    def evaluate(self, t: ArrayLike) -> NDArray[np.float64]:
        times = np.atleast_1d(np.asarray(t, dtype=float))
        M, X0 = self._system()
        particular = self._particular()
        if particular is None:  # resonance: the exact matrix exponential, point by point
            X = np.einsum("nij,j->in", scipy.linalg.expm(times[:, None, None] * M), X0)
        else:
            X = self._closed_form(times, *particular)
        rows = [np.linalg.matrix_power(M, k)[0] for k in range(DERIVATIVES)]
        return np.asarray(np.stack(rows) @ X)

    def _closed_form(
        self, times: NDArray[np.float64], a_s: float, a_c: float
    ) -> NDArray[np.float64]:
        """``X(t) = [q_d, q̇_d, sin, cos]``: particular sinusoid + the homogeneous
        2x2 solution ``e^{Ft} x_h(0)``, ``e^{Ft} = e^{μt}[C(t) I + S(t)(F − μI)]``."""
        w, phase = self.frequency, self.phase
        sin, cos = np.sin(w * times + phase), np.cos(w * times + phase)
        q_p = a_s * sin + a_c * cos
        q_p_dot = w * (a_s * cos - a_c * sin)
        x_h0 = np.array(
            [
                self.q0 - (a_s * np.sin(phase) + a_c * np.cos(phase)),
                self.q_dot0 - w * (a_s * np.cos(phase) - a_c * np.sin(phase)),
            ]
        )
        mu = -0.5 * self.a1
        delta2 = 0.25 * self.a1**2 - self.a0
        delta = np.sqrt(abs(delta2))
        t_max = float(np.max(np.abs(times))) if times.size else 0.0
        if delta2 > 0 and delta * t_max > 1.0:  # distinct real roots: exp form, no overflow
            fast, slow = np.exp((mu + delta) * times), np.exp((mu - delta) * times)
            C, S = 0.5 * (fast + slow), 0.5 * (fast - slow) / delta
        else:
            x = delta * times
            decay = np.exp(mu * times)
            if delta2 > 0:
                C, S = np.cosh(x), np.sinh(x)
            else:
                C, S = np.cos(x), np.sin(x)
            ratio = np.divide(S, x, out=np.ones_like(x), where=x != 0.0)
            C, S = decay * C, decay * times * ratio
        Fm = np.array([[-mu, 1.0], [-self.a0, -self.a1 - mu]])  # F − μI
        v = Fm @ x_h0
        q_h = C * x_h0[0] + S * v[0]
        q_h_dot = C * x_h0[1] + S * v[1]
        return np.stack([q_p + q_h, q_p_dot + q_h_dot, sin, cos])


def paper_trajectory() -> FilteredSinusoid:
    """The desired trajectory (52) with its initial state (53).

    ``q̈_d = 2 sin 1.5t − 0.5 q_d − 1.5 q̇_d``, ``q_d(0) = 0.5``, ``q̇_d(0) = 0.2``.
    """
    return FilteredSinusoid(a0=0.5, a1=1.5, amplitude=2.0, frequency=1.5, q0=0.5, q_dot0=0.2)


# 9th-order rest-to-rest blend s(x), x in [0, 1]: s(0)=0, s(1)=1 and the
# first four derivatives zero at both ends (so q_d⁽⁴⁾ is continuous).
_BLEND = Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])


@dataclass(frozen=True)
class RestToRest(Reference):
    """Smooth point-to-point move from ``start`` to ``end`` (rad).

    A 9th-order polynomial in time with zero velocity, acceleration, jerk and
    snap at both ends, so the converter's ``q_d⁽⁴⁾`` has no jump. Before
    ``t_start`` the reference rests at ``start``, after ``t_start +
    duration`` at ``end``.

    Parameters
    ----------
    start, end : float
        Initial and final angle, rad.
    duration : float
        Move time, s (> 0).
    t_start : float
        Start of the move, s (>= 0).
    """

    start: float
    end: float
    duration: float
    t_start: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", finite("reference.start", self.start))
        object.__setattr__(self, "end", finite("reference.end", self.end))
        object.__setattr__(self, "duration", positive("reference.duration", self.duration))
        object.__setattr__(self, "t_start", non_negative("reference.t_start", self.t_start))

    def evaluate(self, t: ArrayLike) -> NDArray[np.float64]:
        times = np.atleast_1d(np.asarray(t, dtype=float))
        x = np.clip((times - self.t_start) / self.duration, 0.0, 1.0)
        inside = (times > self.t_start) & (times < self.t_start + self.duration)
        out = np.empty((DERIVATIVES, times.size))
        blend = _BLEND
        for k in range(DERIVATIVES):
            value = blend(x) / self.duration**k
            out[k] = value if k == 0 else np.where(inside, value, 0.0)
            blend = blend.deriv()
        out[0] = self.start + (self.end - self.start) * out[0]
        out[1:] *= self.end - self.start
        return out

    @property
    def rate(self) -> float:
        """``10/duration`` rad/s: the 9th-order blend's 4th derivative turns over on
        about a tenth of the move."""
        return 10.0 / self.duration

    @property
    def peak_velocity(self) -> float:
        """Largest |q̇_d| of the move, rad/s (at mid-move, 315/128 · Δ/duration)."""
        return float(abs(self.end - self.start) * _BLEND.deriv()(0.5) / self.duration)


MAX_TONES = 64
"""Most tones of a :class:`Multisine`."""


@dataclass(frozen=True)
class Multisine(Reference):
    """``offset + Σ a sin(2π f_k t + φ_k)``: ``tones`` sines of equal amplitude at
    log-spaced frequencies from ``lowest`` to ``highest`` (Hz), with Schroeder's phases
    ``φ_k = −π k (k − 1) / tones`` for a low crest factor. An identification
    experiment's reference (``flexjoint excite``).

    Parameters
    ----------
    amplitude : float
        RMS of ``q_d − offset``, rad (> 0): each tone's amplitude is
        ``amplitude · sqrt(2 / tones)``.
    lowest, highest : float
        Frequencies of the first and last tone, Hz (0 < lowest <= highest).
    tones : int
        Number of sines (1 to :data:`MAX_TONES`).
    offset : float
        rad.
    fade_in : float
        s (>= 0): the sum is multiplied by the rest-to-rest blend of
        :class:`RestToRest` over ``[0, fade_in]``, so ``q_d`` starts at ``offset``
        with its four derivatives zero (no jump for the controller to chase).
    """

    amplitude: float
    lowest: float
    highest: float
    tones: int = 8
    offset: float = 0.0
    fade_in: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", positive("reference.amplitude", self.amplitude))
        object.__setattr__(self, "lowest", positive("reference.lowest", self.lowest))
        object.__setattr__(self, "highest", positive("reference.highest", self.highest))
        object.__setattr__(self, "offset", finite("reference.offset", self.offset))
        object.__setattr__(self, "fade_in", non_negative("reference.fade_in", self.fade_in))
        if self.highest < self.lowest:
            raise ParameterError(
                f"reference.highest ({self.highest:g} Hz) must be >= reference.lowest "
                f"({self.lowest:g} Hz)"
            )
        if (isinstance(self.tones, bool) or not isinstance(self.tones, int)
                or not 1 <= self.tones <= MAX_TONES):
            raise ParameterError(f"reference.tones must be an integer in [1, {MAX_TONES}], "
                                 f"got {self.tones!r}")

    @property
    def frequencies(self) -> NDArray[np.float64]:
        """The tones' frequencies, Hz."""
        return np.geomspace(self.lowest, self.highest, self.tones)

    @property
    def phases(self) -> NDArray[np.float64]:
        """Schroeder's phases, rad."""
        k = np.arange(1, self.tones + 1)
        return -np.pi * k * (k - 1) / self.tones

    def evaluate(self, t: ArrayLike) -> NDArray[np.float64]:
        times = np.atleast_1d(np.asarray(t, dtype=float))
        a = self.amplitude * np.sqrt(2.0 / self.tones)
        w = 2.0 * np.pi * self.frequencies
        angle = np.outer(w, times) + self.phases[:, None]
        sines = np.empty((DERIVATIVES, times.size))
        for k in range(DERIVATIVES):  # d^k/dt^k sin x = w^k sin(x + k pi/2)
            sines[k] = a * (w[:, None] ** k * np.sin(angle + k * np.pi / 2)).sum(axis=0)
        if self.fade_in > 0.0:  # Leibniz: (b m)^(k) = sum_j C(k, j) b^(j) m^(k-j)
            fade = RestToRest(start=0.0, end=1.0, duration=self.fade_in).evaluate(times)
            out = np.zeros_like(sines)
            for k in range(DERIVATIVES):
                for j in range(k + 1):
                    out[k] += math.comb(k, j) * fade[j] * sines[k - j]
        else:
            out = sines
        out[0] += self.offset
        return out

    @property
    def rate(self) -> float:
        """The fastest tone's angular frequency, rad/s."""
        return float(2.0 * np.pi * self.highest)
