"""Joint friction of the true plant (``[friction]``): viscous and Coulomb, link and motor.

Friction is not in the model the controllers are designed from: like the paper's
ε1, ε2 it is a disturbance to them, so it is added to the disturbance terms the
engines integrate (:meth:`Friction.added_to`), and every engine that runs the
disturbances runs it. Coulomb friction uses the smoothed sign ``tanh(v/width)``
(:class:`~flexjoint.model.disturbance.Coulomb`).
"""

from __future__ import annotations

from dataclasses import dataclass

from .._validation import non_negative, positive
from .disturbance import COULOMB_WIDTH, Coulomb, Disturbances, Sum, Term, Velocity, Viscous


@dataclass(frozen=True)
class Friction:
    """Friction on the link and motor sides.

    Parameters
    ----------
    b_link, b_motor : float
        Viscous friction ``−b·q̇`` on the link, ``−b·θ̇`` on the motor, N·m·s/rad (≥ 0).
    coulomb_link, coulomb_motor : float
        Coulomb friction levels, N·m (≥ 0).
    width : float
        Width of the smoothed sign ``tanh(v/width)``, rad/s (> 0).
    """

    b_link: float = 0.0
    b_motor: float = 0.0
    coulomb_link: float = 0.0
    coulomb_motor: float = 0.0
    width: float = COULOMB_WIDTH

    def __post_init__(self) -> None:
        for name in ("b_link", "b_motor", "coulomb_link", "coulomb_motor"):
            object.__setattr__(self, name, non_negative(f"friction.{name}", getattr(self, name)))
        object.__setattr__(self, "width", positive("friction.width", self.width))

    @property
    def is_zero(self) -> bool:
        """True without any friction."""
        return not (self.b_link or self.b_motor or self.coulomb_link or self.coulomb_motor)

    def added_to(self, disturbances: Disturbances) -> Disturbances:
        """``disturbances`` with this friction's terms appended (unchanged if it is zero)."""
        if self.is_zero:
            return disturbances
        link = self._terms(self.b_link, self.coulomb_link, Velocity.LINK)
        motor = self._terms(self.b_motor, self.coulomb_motor, Velocity.MOTOR)
        return Disturbances(
            link=_joined(disturbances.link, link), motor=_joined(disturbances.motor, motor)
        )

    def _terms(self, b: float, level: float, velocity: Velocity) -> tuple[Term, ...]:
        terms: list[Term] = []
        if b:
            terms.append(Viscous(-b, velocity))
        if level:
            terms.append(Coulomb(level, self.width))
        return tuple(terms)


def _joined(term: Term, extra: tuple[Term, ...]) -> Term:
    if not extra:
        return term
    first = term.terms if type(term) is Sum else (term,)
    return Sum((*first, *extra))
