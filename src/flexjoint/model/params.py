"""Physical parameters of the single-link flexible-joint manipulator, (1)-(8).

The nominal parameters (m, L, I, J, K) are what the controller is designed
from; the "true" plant has ``m̂ = m + Δm`` etc., built by :class:`Perturbation`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from .._validation import finite, non_negative, positive
from ..errors import ParameterError


@dataclass(frozen=True)
class PlantParameters:
    """Parameters of the flexible-joint link, (5).

    Parameters
    ----------
    m : float
        Link mass, kg (> 0).
    L : float
        Distance from the joint to the link's centre of mass, m (> 0).
    I : float
        Motor-side moment of inertia, kg·m² (> 0).
    J : float
        Link-side moment of inertia, kg·m² (> 0).
    K : float
        Joint stiffness, N·m/rad (> 0).
    g : float
        Gravitational acceleration, m/s² (>= 0). The paper does not state it;
        the presets use 9.8.

    Raises
    ------
    ParameterError
        For a parameter that is not a finite number > 0 (g: >= 0), or for
        ``I·J/K``, ``K/I``, ``K/J`` or ``m·L/J`` outside [1e-300, 1e308]: the
        plant divides by I and J and the converter (15) multiplies by I·J/K.
    """

    m: float
    L: float
    I: float  # noqa: E741 - the paper's symbol
    J: float
    K: float
    g: float = 9.8

    def __post_init__(self) -> None:
        for name in ("m", "L", "I", "J", "K"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        object.__setattr__(self, "g", non_negative("g", self.g))
        # the plant divides by I and J, the converter (15) multiplies by I·J/K: each
        # finite parameter can still overflow or vanish in them
        derived = {
            "I·J/K": self.I * self.J / self.K,
            "K/I": self.K / self.I,
            "K/J": self.K / self.J,
            "m·L/J": self.m * self.L / self.J,
        }
        for name, value in derived.items():
            if not (math.isfinite(value) and value >= 1e-300):
                raise ParameterError(
                    f"{name} = {value:g} leaves floating point (m = {self.m:g}, "
                    f"L = {self.L:g}, I = {self.I:g}, J = {self.J:g}, K = {self.K:g}); "
                    "I·J/K, K/I, K/J and m·L/J must each lie in [1e-300, 1e308]"
                )

    @property
    def mgL(self) -> float:
        """Gravity torque amplitude m·g·L, N·m."""
        return self.m * self.g * self.L

    @property
    def spring_frequency(self) -> float:
        """``√(K/I + K/J)``, rad/s: the free joint's vibration mode (motor and link
        swinging against each other), the fastest the plant has; integration steps
        must resolve it."""
        return math.sqrt(self.K / self.I + self.K / self.J)

    def as_dict(self) -> dict[str, float]:
        """The parameters as a plain mapping (for reports and JSON)."""
        return {"m": self.m, "L": self.L, "I": self.I, "J": self.J, "K": self.K, "g": self.g}


class PerturbationMode(Enum):
    """How :class:`Perturbation` values are read."""

    RELATIVE = "relative"
    """``p̂ = (1 + δ) p``: δ is a fraction of the nominal value."""
    ABSOLUTE = "absolute"
    """``p̂ = p + Δp``: Δp in the parameter's own unit."""


@dataclass(frozen=True)
class Perturbation:
    """Parameter perturbation turning the nominal plant into the true plant, (5)-(6).

    Parameters
    ----------
    mode : PerturbationMode
        Relative (fraction of nominal) or absolute (parameter units).
    m, L, I, J, K : float
        Perturbation of each parameter (finite; the perturbed value must stay > 0).
    tie_J_to_mL2 : bool
        If true, the perturbed link inertia is ``Ĵ = m̂ L̂²`` as in (48) and
        ``J`` must be 0.

    Examples
    --------
    The perturbation of (48), +10 % on every parameter with ``Ĵ = m̂ L̂²``:

    >>> p = Perturbation(PerturbationMode.RELATIVE, m=0.1, L=0.1, I=0.1, K=0.1,
    ...                  tie_J_to_mL2=True)
    >>> round(p.apply(PlantParameters(m=2, L=1, I=0.5, J=2, K=10)).J, 6)
    2.662
    """

    mode: PerturbationMode = PerturbationMode.RELATIVE
    m: float = 0.0
    L: float = 0.0
    I: float = 0.0  # noqa: E741 - the paper's symbol
    J: float = 0.0
    K: float = 0.0
    tie_J_to_mL2: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.mode, PerturbationMode):
            allowed = ", ".join(m.value for m in PerturbationMode)
            raise ParameterError(f"perturbation.mode must be one of {allowed}, got {self.mode!r}")
        for name in ("m", "L", "I", "J", "K"):
            object.__setattr__(self, name, finite(f"perturbation.{name}", getattr(self, name)))
        if self.tie_J_to_mL2 and self.J != 0.0:
            raise ParameterError(
                "perturbation.J must be 0 when tie_J_to_mL2 is true (Ĵ = m̂·L̂² is derived)"
            )

    def apply(self, nominal: PlantParameters) -> PlantParameters:
        """Return the perturbed ("true") parameters; g is not perturbed."""
        values = {}
        for name in ("m", "L", "I", "J", "K"):
            base = getattr(nominal, name)
            delta = getattr(self, name)
            values[name] = (
                base * (1.0 + delta) if self.mode is PerturbationMode.RELATIVE else base + delta
            )
        if self.tie_J_to_mL2:
            values["J"] = values["m"] * values["L"] ** 2
        for name, value in values.items():
            if not value > 0.0:
                raise ParameterError(
                    f"perturbed {name} must be > 0, got {value!r} "
                    f"(nominal {getattr(nominal, name)!r}, perturbation {getattr(self, name)!r})"
                )
        return PlantParameters(g=nominal.g, **values)
