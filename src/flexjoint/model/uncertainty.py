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
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple

import numpy as np
import scipy.stats.qmc
from numpy.typing import NDArray

from .._validation import finite, positive
from ..errors import ParameterError
from .arm import JOINT_FIELDS, LINK_FIELDS, ArmParameters, ArmPerturbation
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


ARM_KEYS = ("mass", "length", "com", "inertia", "stiffness", "rotor_inertia")
"""What an arm's box can draw: every link's ``mass``, ``length``, ``com``, ``inertia``
and every joint's ``stiffness``, ``rotor_inertia``
(:data:`~flexjoint.model.arm.LINK_FIELDS`, :data:`~flexjoint.model.arm.JOINT_FIELDS`)."""


@dataclass(frozen=True)
class ArmBox(Mapping[str, float]):
    """An arm's Monte Carlo box: ± relative fraction per :data:`ARM_KEYS` key, drawn
    independently for every link or joint, ``p̂ = (1 + u) p`` with ``u`` uniform in
    ``[−fraction, fraction]`` around the nominal arm; an arm's counterpart of
    :class:`UncertaintySet`. Reads as the mapping key → fraction.

    Parameters
    ----------
    spread : tuple of (key, fraction)
        Fractions in [0, 0.9], in the file's order (build it with :meth:`of`).
    joints : int
        Number of links and joints (≥ 1).
    """

    spread: tuple[tuple[str, float], ...]
    joints: int

    def __post_init__(self) -> None:
        if isinstance(self.joints, bool) or not isinstance(self.joints, int) or self.joints < 1:
            raise ParameterError(f"ArmBox.joints must be an integer >= 1, got {self.joints!r}")
        checked = []
        for key, value in self.spread:
            if key not in ARM_KEYS:
                raise ParameterError(
                    f"uncertainty.{key} is not an arm parameter; allowed: {', '.join(ARM_KEYS)}"
                )
            where = f"uncertainty.{key}"
            fraction = finite(where, value)
            if not 0.0 <= fraction <= 0.9:
                raise ParameterError(f"{where} must lie in [0, 0.9], got {value!r}")
            checked.append((key, fraction))
        object.__setattr__(self, "spread", tuple(checked))

    @classmethod
    def of(cls, fractions: Mapping[str, float], joints: int) -> ArmBox:
        """The box of ``fractions`` (key → ± fraction) on an arm of ``joints`` joints."""
        return cls(tuple(fractions.items()), joints)

    def __getitem__(self, key: str) -> float:
        for name, fraction in self.spread:
            if name == key:
                return fraction
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return (key for key, _ in self.spread)

    def __len__(self) -> int:
        return len(self.spread)

    @property
    def pairs(self) -> tuple[tuple[str, int], ...]:
        """``(key, link or joint index)`` of every drawn quantity, in column order."""
        return tuple((key, i) for key, _ in self.spread for i in range(self.joints))

    @property
    def dimensions(self) -> tuple[str, ...]:
        """Names of the drawn quantities (``mass_1``, ``stiffness_2``, …), in column order."""
        return tuple(f"{key}_{i + 1}" for key, i in self.pairs)

    @property
    def is_empty(self) -> bool:
        """True if nothing is uncertain."""
        return not self.spread

    def corner_count(self) -> int:
        """Runs of the ``corners`` design: 2^d."""
        return 2 ** len(self.pairs)

    def draw(self, design: SamplingDesign, runs: int, seed: int, first: int, last: int) -> Array:
        """Relative changes ``u`` of runs ``first .. last−1`` of a ``runs``-run design,
        shape (last−first, d), each in ``[−fraction, fraction]``."""
        unit = unit_cube(design, len(self.pairs), runs, seed, first, last)
        width = np.array([self[key] for key, _ in self.pairs])
        return np.asarray(-width + 2.0 * width * unit)

    def plant(self, nominal: ArmParameters, row: Mapping[str, float]) -> ArmParameters:
        """The true arm of one drawn ``row`` (:attr:`dimensions` → ``u``; missing entries
        stay nominal)."""
        changes = {(key, i): row[f"{key}_{i + 1}"] for key, i in self.pairs
                   if f"{key}_{i + 1}" in row}  # fmt: skip
        links = tuple({k: u for (k, i), u in changes.items() if i == j and k in LINK_FIELDS}
                      for j in range(self.joints))  # fmt: skip
        joints = tuple({k: u for (k, i), u in changes.items() if i == j and k in JOINT_FIELDS}
                       for j in range(self.joints))  # fmt: skip
        return ArmPerturbation(links=links, joints=joints).apply(nominal)
