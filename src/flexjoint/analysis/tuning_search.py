"""The tuner's search, for every n: its options and records, the searched
parameters' ranges (:mod:`.search_space`) and one differential evolution over a
:class:`SearchProblem` (:func:`search`). :mod:`.tuning` builds a single link's problem,
:mod:`.arm_tuning` an arm's; both score candidates into :class:`Evaluation`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.optimize

from .._blas import one_blas_thread
from ..errors import ScenarioError
from .search_space import SearchSpace, space_for

if TYPE_CHECKING:
    from ..model.arm import ArmParameters
    from ..model.params import PlantParameters

Settings = Any
"""A controller's settings with a search space (:func:`.search_space.space_for`)."""
REFUSED = 1e3
"""The cost of a refused candidate, before the measure of how far off it is."""
TORQUE_PENALTY = 10.0
"""Cost per unit of a torque bound's excess ratio."""
POPULATION = 8
"""Differential-evolution population per searched parameter."""


@dataclass(frozen=True)
class TuneOptions:
    """How :func:`~flexjoint.analysis.tuning.tune` searches; see its module docstring
    for the cost."""

    budget: int = 200
    seed: int = 0
    plants: int = 12
    margin: float = 0.95
    after: float = 3.0
    overshoot_limit: float = 2.0
    torque_tolerance: float = 0.0
    robust: bool = False
    torque_noise: float = math.inf
    """Largest standard deviation of τ over the last
    :data:`~flexjoint.analysis.tuning.NOISE_WINDOW` s on the
    scenario's own plant, N·m (``inf``: none); beyond it the excess ratio costs
    ``TORQUE_PENALTY`` (a box corner may need a busier torque than the rig does)."""


@dataclass(frozen=True)
class Evaluation:
    """One candidate's cost and its parts."""

    settings: Settings
    cost: float
    gf_hinf: float
    mean_error: float
    mean_settling: float
    worst_overshoot: float
    worst_peak_torque: float
    refused: str = ""
    worst_plant: int = -1
    """Index into the scored plants of the one with the largest cost (−1: not run)."""
    worst_torque_noise: float = math.nan
    """Standard deviation of τ over the last :data:`~flexjoint.analysis.tuning.NOISE_WINDOW`
    s on the scenario's plant, N·m."""

    @property
    def feasible(self) -> bool:
        """True if the candidate meets every constraint (may be returned as the best)."""
        return not self.refused


@dataclass(frozen=True)
class TuneResult:
    """The best design found, the paper's for reference, and the search's record."""

    best: Evaluation
    paper: Evaluation
    paper_peaks: tuple[float, ...]
    evaluations: int
    history: tuple[float, ...]
    plants: tuple[PlantParameters | ArmParameters, ...] = ()
    """The plants (an arm's: arms) every candidate was scored on."""


def bounds_for(settings: object) -> dict[str, tuple[float, float]]:
    """The search ranges of ``settings``' controller (:mod:`.search_space`)."""
    return _space(settings).bounds


def _space(settings: object) -> SearchSpace:
    space = space_for(settings)
    if space is None:
        raise ScenarioError(f"tuning has no search space for {type(settings).__name__}")
    return space


def settings_at(base: Settings, x: np.ndarray) -> Settings:
    """``base`` with the searched parameters at ``10**x`` (order of :func:`bounds_for`)."""
    return _space(base).at(base, tuple(float(10.0**v) for v in x))


def search_evaluations(settings: object, budget: int) -> int:
    """Candidates :func:`~flexjoint.analysis.tuning.tune` evaluates for ``budget``: whole
    generations of ``POPULATION × parameters`` (at least one)."""
    per_generation = POPULATION * len(bounds_for(settings))
    return max(1, budget // per_generation) * per_generation


@dataclass(frozen=True)
class SearchProblem:
    """What the search runs on: log10 ``bounds`` of the searched parameters, the
    ``start`` point (the scenario's own design), ``settings_at(x)`` the candidate at
    ``x`` and ``evaluate(settings)`` its :class:`Evaluation`."""

    bounds: list[tuple[float, float]]
    start: np.ndarray
    settings_at: Callable[[np.ndarray], Settings]
    evaluate: Callable[[Settings], Evaluation]

    @property
    def per_generation(self) -> int:
        """Candidates of one generation: ``POPULATION × parameters``."""
        return POPULATION * len(self.bounds)


def search(
    problem: SearchProblem,
    paper: Evaluation,
    options: TuneOptions,
    progress: Callable[[Evaluation], None] | None = None,
) -> tuple[Evaluation, tuple[float, ...]]:
    """Differential evolution over ``problem`` from its start, seeded by
    ``options.seed``: the best feasible evaluation (``paper`` if none is better) and
    every candidate's cost."""
    history: list[float] = []
    best: list[Evaluation] = [paper]

    def cost(x: np.ndarray) -> float:
        evaluation = problem.evaluate(problem.settings_at(x))
        history.append(evaluation.cost)
        if evaluation.feasible and evaluation.cost < best[0].cost:
            best[0] = evaluation
        if progress is not None:
            progress(evaluation)
        return evaluation.cost

    # one BLAS thread: the designs' matrices are small, and BLAS threads left spinning
    # after them take the second core from the batch kernel (measured 2x slower)
    with one_blas_thread():
        scipy.optimize.differential_evolution(
            cost,
            problem.bounds,
            maxiter=max(0, options.budget // problem.per_generation - 1),
            popsize=POPULATION,
            rng=np.random.default_rng(options.seed),
            polish=False,
            init="latinhypercube",
            updating="immediate",
            tol=0.0,
            x0=problem.start,
        )
    return best[0], tuple(history)


def current_values(settings: Settings) -> tuple[float, ...]:
    """The searched parameters of ``settings``, clipped into :func:`bounds_for`."""
    return tuple(_space(settings).clipped(settings))
