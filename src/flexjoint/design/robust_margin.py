"""How far from instability a Kalman-estimator EID design is over its uncertainty box.

The certificate (:func:`~flexjoint.design.observer_eid.observer_certificate`) checks
the linearised loop on the nominal plant. Here the same loop is closed with the
*true* plant at every point of the scenario's ``[uncertainty]`` box that is looked
at: its 2^d corners of the plant's parameters, then a seeded space-filling sample
(Latin hypercube) and a bounded Nelder–Mead ascent from its worst point. The
margin is the largest spectral radius of the sampled loop (below 1: locally stable)
or, for a continuous loop, the largest real part (below 0), with the plant and the
angle where it is reached. The corners are not the worst case in general (the
radius is not monotone in the parameters), which is why the search goes on.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.stats.qmc

from ..model.params import PlantParameters
from ..model.uncertainty import PLANT_KEYS, UncertaintySet
from .observer_eid import LoopCheck, ObserverEIDDesign, linearized_plant
from .sampled_loop import continuous_loop, sampled_loop

SEARCH_POINTS = 32
"""Latin-hypercube points after the corners."""
ASCENT_EVALUATIONS = 40
"""Most loop evaluations of the ascent from the worst point found."""
MOST_ANGLES = 21
"""A moving reference's angles, thinned evenly to at most this many."""


@dataclass(frozen=True)
class RobustMargin:
    """The worst loop found over the box; see the module docstring."""

    sampled: bool
    """True: spectral radii of the sampled loop; False: largest real parts, 1/s."""
    corners: float
    """The worst over the corners."""
    corner: dict[str, float]
    """The corner where it is reached (its box parameters)."""
    corner_angle: float
    """rad."""
    worst: float
    """The worst found by the corners and the search together."""
    worst_plant: dict[str, float]
    worst_angle: float
    """rad."""
    evaluated: int
    """Plants whose loop was closed."""

    @property
    def stable(self) -> bool:
        """True if every loop looked at is locally stable."""
        return self.worst < (1.0 if self.sampled else 0.0)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready mapping."""
        return {
            "measure": "spectral radius" if self.sampled else "largest real part, 1/s",
            "corners": self.corners,
            "corner": self.corner,
            "corner_angle": self.corner_angle,
            "worst": self.worst,
            "worst_plant": self.worst_plant,
            "worst_angle": self.worst_angle,
            "evaluated": self.evaluated,
            "stable": self.stable,
        }


def robust_margin(
    design: ObserverEIDDesign, check: LoopCheck, box: UncertaintySet, seed: int = 0
) -> RobustMargin:
    """:class:`RobustMargin` of ``design`` closed as ``check`` says over ``box``.

    Raises
    ------
    ValueError
        If ``box`` bounds none of the plant's parameters (nothing to search).
    """
    nominal = design.nominal
    keys = [k for k in PLANT_KEYS if getattr(box, k) is not None]
    if not keys:
        raise ValueError("the uncertainty box bounds none of m, L, I, J, K")
    low = np.array([getattr(box, k)[0] for k in keys])
    high = np.array([getattr(box, k)[1] for k in keys])
    angles = thinned(check.angles)
    evaluated = 0

    def margin(x: np.ndarray) -> tuple[float, float]:
        nonlocal evaluated
        evaluated += 1
        row = dict(zip(keys, np.clip(x, low, high), strict=True))
        plant = box.plant(nominal, row)
        values = [loop_margin(design, check, plant, a) for a in angles]
        k = int(np.argmax(values))
        return values[k], angles[k]

    corners = [np.array(c) for c in itertools.product(*zip(low, high, strict=True))]
    scored = [(*margin(c), c) for c in corners]
    c_value, c_angle, c_point = max(scored, key=lambda s: s[0])
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    unit = scipy.stats.qmc.LatinHypercube(d=len(keys), rng=rng).random(SEARCH_POINTS)
    scored += [(*margin(low + u * (high - low)), low + u * (high - low)) for u in unit]
    value, angle, point = max(scored, key=lambda s: s[0])
    if np.any(high > low):
        found = scipy.optimize.minimize(
            lambda x: -margin(x)[0], point, method="Nelder-Mead",
            bounds=list(zip(low, high, strict=True)),
            options={"maxfev": ASCENT_EVALUATIONS, "xatol": 1e-4, "fatol": 1e-9},
        )  # fmt: skip
        ascent_value, ascent_angle = margin(found.x)
        if ascent_value > value:
            value, angle, point = ascent_value, ascent_angle, np.clip(found.x, low, high)
    return RobustMargin(
        sampled=check.sample_time is not None,
        corners=float(c_value), corner=_named(keys, c_point), corner_angle=float(c_angle),
        worst=float(value), worst_plant=_named(keys, point), worst_angle=float(angle),
        evaluated=evaluated,
    )  # fmt: skip


def loop_margin(
    design: ObserverEIDDesign, check: LoopCheck, plant: PlantParameters, angle: float
) -> float:
    """The loop's spectral radius (sampled) or largest real part (continuous, 1/s) with
    the true ``plant`` linearised at ``angle`` (rad)."""
    linear = linearized_plant(plant, angle)
    if check.sample_time is None:
        A = continuous_loop(linear, design.linear_controller, angle)
        return float(np.max(np.linalg.eigvals(A).real))
    loop = sampled_loop(
        linear, design.linear_controller, angle, check.sample_time, check.computation_delay
    )
    return loop.spectral_radius


def thinned(angles: tuple[float, ...]) -> list[float]:
    """``angles`` thinned evenly to at most :data:`MOST_ANGLES`."""
    if len(angles) <= MOST_ANGLES:
        return list(angles)
    picks = np.linspace(0, len(angles) - 1, MOST_ANGLES).round().astype(int)
    return [angles[i] for i in picks]


def _named(keys: list[str], x: np.ndarray) -> dict[str, float]:
    return {k: float(v) for k, v in zip(keys, x, strict=True) if math.isfinite(v)}
