"""External disturbances ε1 (link) and ε2 (motor) of (3)-(4).

A disturbance is a sum of typed terms. Every term splits into a part that
depends on time only and a part linear in the joint velocities; that split is
what the compiled simulator consumes (a time table plus two velocity gains),
so any composition of terms runs at compiled speed.

Sign convention: every term is *added* to the right-hand side of (3), i.e.
``Ĵ q̈ + ... = ε1`` and ``Î θ̈ + ... = τ + ε2``. A :class:`Viscous` term
``c·q̇`` with ``c > 0`` therefore adds energy, as (54) is printed; a
dissipative damper is ``c < 0``. A :class:`Coulomb` term is the exception: its
``level ≥ 0`` always opposes its side's own velocity (friction never adds energy),
through the smoothed sign ``tanh(v/width)``; the kernels take it as two levels and
two widths (:meth:`Disturbances.coulomb_vector`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import NoReturn

import numpy as np
from numpy.typing import NDArray

from .._validation import finite, non_negative, positive
from ..errors import ParameterError


class Velocity(Enum):
    """Which joint velocity a :class:`Viscous` term multiplies."""

    LINK = "q_dot"
    MOTOR = "theta_dot"


class Term:
    """Base of the disturbance terms; combine terms with ``+``."""

    def time_signal(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """The time-only part at times ``t`` (s), N·m."""
        raise NotImplementedError

    def velocity_gains(self) -> tuple[float, float]:
        """Gains (on q̇, on θ̇) of the velocity-dependent part, N·m·s/rad."""
        return (0.0, 0.0)

    def __add__(self, other: Term) -> Sum:
        return Sum((*_terms(self), *_terms(other)))


def _terms(term: Term) -> tuple[Term, ...]:
    return term.terms if isinstance(term, Sum) else (term,)


@dataclass(frozen=True)
class Constant(Term):
    """A constant torque ``value``, N·m."""

    value: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", finite("constant.value", self.value))

    def time_signal(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.full(np.shape(t), self.value)


@dataclass(frozen=True)
class Sinusoid(Term):
    """``amplitude · sin(frequency · t + phase)``.

    Parameters
    ----------
    amplitude : float
        N·m (finite).
    frequency : float
        Angular frequency, rad/s (>= 0).
    phase : float
        rad (finite).
    """

    amplitude: float
    frequency: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", finite("sinusoid.amplitude", self.amplitude))
        object.__setattr__(self, "frequency", non_negative("sinusoid.frequency", self.frequency))
        object.__setattr__(self, "phase", finite("sinusoid.phase", self.phase))

    def time_signal(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        # in place: the sampled-data engine tabulates 10⁵-10⁶ times
        y = np.multiply(self.frequency, t, dtype=float)
        y += self.phase
        np.sin(y, out=y)
        y *= self.amplitude
        return y


@dataclass(frozen=True)
class Viscous(Term):
    """``coefficient · velocity`` with the sign convention of the module docstring.

    Parameters
    ----------
    coefficient : float
        N·m·s/rad (finite; > 0 adds energy as (54) is printed, < 0 damps).
    velocity : Velocity
        q̇ (link) or θ̇ (motor).
    """

    coefficient: float
    velocity: Velocity = Velocity.LINK

    def __post_init__(self) -> None:
        object.__setattr__(self, "coefficient", finite("viscous.coefficient", self.coefficient))
        if not isinstance(self.velocity, Velocity):
            allowed = ", ".join(v.value for v in Velocity)
            _raise_value("viscous.velocity", self.velocity, allowed)

    def time_signal(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.zeros(np.shape(t))

    def velocity_gains(self) -> tuple[float, float]:
        if self.velocity is Velocity.LINK:
            return (self.coefficient, 0.0)
        return (0.0, self.coefficient)


COULOMB_WIDTH = 0.05
"""rad/s: the default width of Coulomb friction's smoothed sign ``tanh(v/width)``; below
it the friction acts as a damper ``level/width`` (N·m·s/rad), which sets the
integration step (:meth:`Disturbances.friction_rate`)."""


@dataclass(frozen=True)
class Coulomb(Term):
    """Coulomb friction ``−level · tanh(v / width)`` on its side's own velocity (q̇ in
    ε1, θ̇ in ε2).

    Parameters
    ----------
    level : float
        Friction torque at speed, N·m (≥ 0).
    width : float
        Velocity scale of the smoothed sign, rad/s (> 0; default :data:`COULOMB_WIDTH`).
    """

    level: float
    width: float = COULOMB_WIDTH

    def __post_init__(self) -> None:
        object.__setattr__(self, "level", non_negative("coulomb.level", self.level))
        object.__setattr__(self, "width", positive("coulomb.width", self.width))

    def time_signal(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.zeros(np.shape(t))

    def at(self, velocity: NDArray[np.float64]) -> NDArray[np.float64]:
        """The term at ``velocity`` (rad/s), N·m."""
        return np.asarray(-self.level * np.tanh(np.asarray(velocity) / self.width))


@dataclass(frozen=True)
class Sum(Term):
    """The sum of several terms; the empty sum is zero."""

    terms: tuple[Term, ...] = ()

    def __post_init__(self) -> None:
        for term in self.terms:
            if not isinstance(term, Term):
                _raise_value(
                    "disturbance term", term, "a Constant, Sinusoid, Viscous, Coulomb or Sum"
                )

    def time_signal(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        total = np.zeros(np.shape(t))
        for term in self.terms:
            if not isinstance(term, (Viscous, Coulomb)):  # no time part: skip the zeros
                total += term.time_signal(t)
        return total

    def velocity_gains(self) -> tuple[float, float]:
        gains = np.zeros(2)
        for term in self.terms:
            gains += term.velocity_gains()
        return (float(gains[0]), float(gains[1]))


@dataclass(frozen=True)
class Disturbances:
    """The pair (ε1 on the link, ε2 on the motor) of (4)."""

    link: Term = Sum()
    motor: Term = Sum()

    def time_signals(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """Time-only parts, shape ``(2, len(t))``, N·m."""
        return np.stack([self.link.time_signal(t), self.motor.time_signal(t)])

    def velocity_matrix(self) -> NDArray[np.float64]:
        """``V`` such that the velocity parts are ``V @ [q̇, θ̇]``, N·m·s/rad."""
        return np.array([self.link.velocity_gains(), self.motor.velocity_gains()])

    @property
    def built_in(self) -> bool:
        """True if every term is one of this module's frozen value types, so that equal
        disturbances have equal time tables (the engines then reuse them)."""
        terms = (*_flat(self.link), *_flat(self.motor))
        return all(type(term) in (Constant, Sinusoid, Viscous, Coulomb) for term in terms)

    def coulomb_vector(self) -> NDArray[np.float64]:
        """``[c_link, c_motor, 1/w_link, 1/w_motor]``: the kernels' Coulomb friction, ε1 +=
        ``c_link·tanh(q̇/w_link)``, ε2 += ``c_motor·tanh(θ̇/w_motor)`` (``c = −level``
        summed over a side's terms; all zero without friction, which the kernels skip).

        Raises
        ------
        ParameterError
            If one side's Coulomb terms have different widths.
        """
        out = np.zeros(4)
        for side, term in enumerate((self.link, self.motor)):
            terms = [t for t in _flat(term) if isinstance(t, Coulomb)]
            widths = {t.width for t in terms}
            if len(widths) > 1:
                name = ("disturbance.link", "disturbance.motor")[side]
                raise ParameterError(
                    f"{name}: its Coulomb terms must share one width, got {sorted(widths)} rad/s"
                )
            level = sum(t.level for t in terms)
            if terms and level > 0.0:
                out[side] = -level
                out[2 + side] = 1.0 / widths.pop()
        return out

    def friction_rate(self, link_inertia: float, motor_inertia: float) -> float:
        """The fastest rate Coulomb friction sets, 1/s: ``level/(width·inertia)`` on each
        side (the smoothed sign's slope at rest over that side's inertia, kg·m²), which
        the integration step must resolve as it resolves the spring."""
        c = self.coulomb_vector()
        return max(abs(c[0]) * c[2] / link_inertia, abs(c[1]) * c[3] / motor_inertia)

    def max_frequency(self) -> float:
        """Highest angular frequency of a sinusoid term, rad/s (0 without one)."""
        terms = [*_terms(self.link), *_terms(self.motor)]
        return max((t.frequency for t in terms if isinstance(t, Sinusoid)), default=0.0)


def _flat(term: Term) -> tuple[Term, ...]:
    """The leaves of ``term`` (a Sum of Sums included); a Sum subclass is a leaf."""
    if type(term) is Sum:
        return tuple(leaf for t in term.terms for leaf in _flat(t))
    return (term,)


def _raise_value(name: str, value: object, allowed: str) -> NoReturn:
    raise ParameterError(f"{name} must be {allowed}, got {value!r}")
