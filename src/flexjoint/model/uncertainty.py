"""Uncertainty sets: a box of plants (and disturbances) around the nominal model.

A Monte Carlo study draws its plants from this box. Every run's draw goes
through :class:`numpy.random.SeedSequence`:

``uniform``
    run ``i`` uses ``SeedSequence(seed, spawn_key=(i,))``: its draw depends on
    (seed, i) only.
``lhs``
    a Latin hypercube of all runs (:class:`scipy.stats.qmc.LatinHypercube`,
    generator from ``SeedSequence(seed)``): the draw of run ``i`` depends on
    (seed, i, number of runs), since the strata are shared.
``corners``
    the 2^d corners of the box, in binary order; no randomness.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple

import numpy as np
import scipy.stats.qmc
from numpy.typing import NDArray

from .._validation import finite, positive
from ..errors import ParameterError
from .disturbance import Coulomb, Disturbances, Sinusoid, Sum, Term, Viscous
from .params import PlantParameters

Array = NDArray[np.float64]
Bounds = tuple[float, float]

PLANT_KEYS = ("m", "L", "I", "J", "K")
DIMENSION_UNITS = {
    "m": "kg",
    "L": "m",
    "I": "kg·m²",
    "J": "kg·m²",
    "K": "N·m/rad",
    "disturbance_amplitude": "factor",
    "disturbance_frequency": "factor",
    "disturbance_phase": "rad",
    "viscous_scale": "factor",
    "coulomb_scale": "factor",
}
"""The unit of each quantity a box can draw."""
DISTURBANCE_KEYS = (
    "disturbance_amplitude", "disturbance_frequency", "disturbance_phase",
    "viscous_scale", "coulomb_scale",
)  # fmt: skip


class SamplingDesign(Enum):
    """How the runs cover the box; see the module docstring."""

    UNIFORM = "uniform"
    LHS = "lhs"
    CORNERS = "corners"


def unit_cube(
    design: SamplingDesign, d: int, runs: int, seed: int, first: int = 0, last: int | None = None
) -> Array:
    """Points ``first .. last−1`` of a ``runs``-run design in the unit cube of dimension
    ``d``, shape (last−first, d); see the module docstring for the designs."""
    last = runs if last is None else last
    if design is SamplingDesign.UNIFORM:
        return np.array(
            [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,))).random(d)
             for i in range(first, last)]
        ).reshape(last - first, d)  # fmt: skip
    if design is SamplingDesign.LHS:
        return np.array(_latin_hypercube(d, runs, seed)[first:last])
    return np.array(list(itertools.product((0.0, 1.0), repeat=d)))[first:last]


@functools.lru_cache(maxsize=2)
def _latin_hypercube(d: int, runs: int, seed: int) -> Array:
    """The whole ``runs``-point design, read-only: a study draws it once, not once per
    chunk (each chunk's slice of a fresh design made a study quadratic in its runs)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    points = np.asarray(scipy.stats.qmc.LatinHypercube(d=d, rng=rng).random(runs))
    points.flags.writeable = False
    return points


@dataclass(frozen=True)
class UncertaintySet:
    """Bounds of the true plant and of the disturbances, each ``(low, high)`` or ``None``.

    Parameters
    ----------
    m, L, I, J, K : (float, float) or None
        Absolute bounds of the true parameters (kg, m, kg·m², kg·m², N·m/rad;
        0 < low ≤ high); ``None`` keeps the nominal value.
    tie_J_to_mL2 : bool
        ``J = m·L²`` of each drawn plant (``J`` must then be ``None``).
    disturbance_amplitude, disturbance_frequency : (float, float) or None
        Factors (≥ 0) on the amplitude and frequency of every sinusoid term of ε1, ε2.
    disturbance_phase : (float, float) or None
        Offset added to the phase of every sinusoid term, rad.
    viscous_scale, coulomb_scale : (float, float) or None
        Factors (≥ 0) on every viscous term (friction's and (54)'s) and on every
        Coulomb friction level of ε1, ε2.
    """

    m: Bounds | None = None
    L: Bounds | None = None
    I: Bounds | None = None  # noqa: E741 - the paper's symbol
    J: Bounds | None = None
    K: Bounds | None = None
    tie_J_to_mL2: bool = False
    disturbance_amplitude: Bounds | None = None
    disturbance_frequency: Bounds | None = None
    disturbance_phase: Bounds | None = None
    viscous_scale: Bounds | None = None
    coulomb_scale: Bounds | None = None

    def __post_init__(self) -> None:
        for name in PLANT_KEYS:
            self._check(name, positive)
        for name in ("disturbance_amplitude", "disturbance_frequency", *DISTURBANCE_KEYS[3:]):
            self._check(name, _non_negative_bound)
        self._check("disturbance_phase", finite)
        if self.tie_J_to_mL2 and self.J is not None:
            raise ParameterError("uncertainty.J must be absent when tie_J_to_mL2 is true")

    def _check(self, name: str, rule: object) -> None:
        bounds = getattr(self, name)
        if bounds is None:
            return
        low, high = (rule(f"uncertainty.{name}", b) for b in bounds)  # type: ignore[operator]
        if low > high:
            raise ParameterError(f"uncertainty.{name} must have low <= high, got {bounds!r}")
        object.__setattr__(self, name, (low, high))

    @classmethod
    def relative(
        cls, nominal: PlantParameters, spread: float, *, tie_J_to_mL2: bool = False
    ) -> UncertaintySet:
        """``±spread`` (a fraction in [0, 1)) on every parameter of ``nominal``."""
        if not 0.0 <= spread < 1.0:
            raise ParameterError(f"spread must lie in [0, 1), got {spread!r}")
        bounds = {
            k: (getattr(nominal, k) * (1 - spread), getattr(nominal, k) * (1 + spread))
            for k in PLANT_KEYS
            if not (tie_J_to_mL2 and k == "J")
        }
        return cls(**bounds, tie_J_to_mL2=tie_J_to_mL2)

    @property
    def dimensions(self) -> tuple[str, ...]:
        """Names of the sampled quantities, in column order."""
        return tuple(k for k in (*PLANT_KEYS, *DISTURBANCE_KEYS) if getattr(self, k) is not None)

    @property
    def is_empty(self) -> bool:
        """True if nothing is uncertain."""
        return not self.dimensions

    def corner_count(self) -> int:
        """Runs of the ``corners`` design: 2^d."""
        return 2 ** len(self.dimensions)

    def draw(self, design: SamplingDesign, runs: int, seed: int, first: int, last: int) -> Array:
        """Values of runs ``first .. last−1`` of a ``runs``-run design, shape (last−first, d)."""
        unit = unit_cube(design, len(self.dimensions), runs, seed, first, last)
        low = np.array([getattr(self, k)[0] for k in self.dimensions])
        high = np.array([getattr(self, k)[1] for k in self.dimensions])
        return np.asarray(low + unit * (high - low))

    def plant(self, nominal: PlantParameters, row: dict[str, float]) -> PlantParameters:
        """The true plant of one drawn ``row`` (missing entries stay nominal)."""
        values = {k: row.get(k, getattr(nominal, k)) for k in PLANT_KEYS}
        if self.tie_J_to_mL2:
            values["J"] = values["m"] * values["L"] ** 2
        return PlantParameters(**values, g=nominal.g)

    def plant_corners(self, nominal: PlantParameters) -> list[PlantParameters]:
        """The true plants at the 2^d corners of the box's plant parameters (binary
        order; the nominal alone if it bounds none of them)."""
        keys = [k for k in PLANT_KEYS if getattr(self, k) is not None]
        return [
            self.plant(nominal, dict(zip(keys, corner, strict=True)))
            for corner in itertools.product(*(getattr(self, k) for k in keys))
        ]

    def disturbances(self, base: Disturbances, row: dict[str, float]) -> Disturbances:
        """``base`` with its sinusoid terms scaled and shifted by ``row``, its viscous
        and Coulomb terms scaled."""
        if not any(k in row for k in DISTURBANCE_KEYS):
            return base
        factors = _Factors(
            row.get("disturbance_amplitude", 1.0),
            row.get("disturbance_frequency", 1.0),
            row.get("disturbance_phase", 0.0),
            row.get("viscous_scale", 1.0),
            row.get("coulomb_scale", 1.0),
        )
        return Disturbances(link=_scaled(base.link, factors), motor=_scaled(base.motor, factors))


def _non_negative_bound(name: str, value: object) -> float:
    number = finite(name, value)
    if number < 0:
        raise ParameterError(f"{name} must be >= 0, got {value!r}")
    return number


class _Factors(NamedTuple):
    amplitude: float
    frequency: float
    phase: float
    viscous: float
    coulomb: float


def _scaled(term: Term, k: _Factors) -> Term:
    if isinstance(term, Sum):
        return Sum(tuple(_scaled(t, k) for t in term.terms))
    if isinstance(term, Sinusoid):
        return dataclasses.replace(
            term,
            amplitude=term.amplitude * k.amplitude,
            frequency=term.frequency * k.frequency,
            phase=term.phase + k.phase,
        )
    if isinstance(term, Viscous) and k.viscous != 1.0:
        return dataclasses.replace(term, coefficient=term.coefficient * k.viscous)
    if isinstance(term, Coulomb) and k.coulomb != 1.0:
        return dataclasses.replace(term, level=term.level * k.coulomb)
    return term
