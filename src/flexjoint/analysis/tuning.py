"""Tuning the EID design under its stability certificate.

Searched (log-scaled): ρ of (21), the filter's T of (40), the scale q2 and
the bandwidth ω of Q2 = q2·diag(ω⁶, ω⁴, ω², 1) of (42) (ω = 1 is the paper's
Q2 = q2·I; see :class:`~flexjoint.design.gains.FeedbackWeights` for why the
scale alone cannot speed the loop up) and the tracker's γ of (13), within
:data:`BOUNDS`.

Cost of a candidate, evaluated on the nominal plant, the scenario's true
plant and ``plants`` draws from the scenario's ``[uncertainty]`` box (Latin
hypercube, ``seed``), never on the one true plant alone:

* a moving reference: the mean, over those plants, of max |e| after
  ``after`` s (rad);
* a set-point or a rest-to-rest move (a reference that comes to rest): the mean
  2 % settling time (s), plus 1 s per % of the worst overshoot beyond
  ``overshoot_limit``;

A candidate is refused (cost :data:`REFUSED` plus a measure of how far off)
if its certificate fails (‖GF‖∞ > ``margin`` or a non-Hurwitz matrix), its
Riccati equations fail or its run diverges on any plant. Its peak |τ| may not
exceed, on any plant, the peak of the scenario's own design on that plant
(tracker started at the first reading) by more than ``torque_tolerance`` (a
fraction, default 0): the excess ratio costs ``TORQUE_PENALTY`` per unit (a
continuous slope the search can cross and follow back; a wall of refusals
left it stranded far from the limit), and only candidates within the limit
can be returned as the best.

With ``[controller] estimator = "observer"`` the search is over the Kalman
intensities, q2, ω and T (:data:`OBSERVER_BOUNDS`), and a candidate is
refused unless its loop check (:class:`~flexjoint.design.observer_eid.ObserverCertificate`,
at the scenario's sample time) passes.

With ``robust`` (``flexjoint tune --robust``) a candidate is scored by its worst
case rather than its mean: the plants are also the 2^d corners of the box's plant
parameters, the cost is the worst settling time (plus the worst overshoot's
excess) or the worst max |e| over all of them, and a Kalman-estimator candidate
is refused unless its linearised sampled loop is stable at every corner too
(:mod:`flexjoint.design.robust_margin`). The torque bound is then the actuator's
limit where the scenario has one, not the scenario design's peaks.

The search is :func:`scipy.optimize.differential_evolution`, seeded, one
process, no polishing: the same seed gives the same design.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..design.cache import loop_certificate
from ..design.eid import EIDDesign, EIDSettings
from ..design.observer_eid import ObserverEIDDesign, ObserverEIDSettings
from ..design.robust_margin import loop_margin, thinned
from ..errors import DesignError, ScenarioError
from ..model.uncertainty import PLANT_KEYS, SamplingDesign
from ..reference import RestToRest, SetPoint
from ..sim.assembly import controller_of
from ..sim.dispatch import simulate_batch
from .compare import comparison_solver, workable_discretization
from .search_space import BOUNDS, OBSERVER_BOUNDS
from .tuning_search import (
    POPULATION,
    REFUSED,
    TORQUE_PENALTY,
    Evaluation,
    SearchProblem,
    Settings,
    TuneOptions,
    TuneResult,
    _space,
    bounds_for,
    current_values,
    search,
    search_evaluations,
    settings_at,
)

__all__ = ["BOUNDS", "OBSERVER_BOUNDS", "Evaluation", "TuneOptions", "TuneResult", "tune"]

if TYPE_CHECKING:
    from ..model.params import PlantParameters
    from ..scenario import Scenario

NOISE_WINDOW = 10.0
"""s: the end of a run whose torque's standard deviation ``torque_noise`` bounds."""
DEFAULT_OPTIONS = TuneOptions()
""":func:`tune`'s default options."""
def tuning_plants(
    scenario: Scenario, count: int, seed: int, robust: bool = False
) -> list[PlantParameters]:
    """The nominal plant, the scenario's true plant, with ``robust`` the box's plant
    corners, and ``count`` Latin-hypercube draws."""
    box = scenario.uncertainty_set
    if box is None or box.is_empty:
        raise ScenarioError(
            f"scenario {scenario.name!r} has no [uncertainty] box to draw tuning plants from"
        )
    values = box.draw(SamplingDesign.LHS, count, seed, 0, count)
    drawn = [box.plant(scenario.nominal, dict(zip(box.dimensions, v, strict=True))) for v in values]
    corners = box.plant_corners(scenario.nominal) if robust else []
    return [scenario.nominal, scenario.true_plant, *corners, *drawn]


def evaluate(
    scenario: Scenario,
    settings: Settings,
    plants: list[PlantParameters],
    options: TuneOptions,
    peak_limits: np.ndarray,
) -> Evaluation:
    """Cost of ``settings`` on ``plants`` (module docstring)."""
    nan = math.nan
    try:
        variant = tuned_scenario(scenario, settings)
        eid = isinstance(settings, (EIDSettings, ObserverEIDSettings))
        design = variant.design if eid else None
        if isinstance(design, ObserverEIDDesign):
            loop = loop_certificate(design, variant.loop_check)
            score = loop.loop_margin if loop.sampled else 1.0 + loop.loop_margin
            if not loop.certified:
                why = "; ".join(loop.failures())
                return Evaluation(
                    settings, REFUSED + min(score, 10.0), nan, nan, nan, nan, nan, why
                )
            if options.robust:
                corner = _unstable_corner(variant, design)
                if corner is not None:
                    return Evaluation(settings, REFUSED + min(corner[0], 10.0), nan, nan, nan,
                                      nan, nan, corner[1])  # fmt: skip
        elif design is None:  # a baseline: its sampled loop was checked (tuned_scenario)
            score = math.nan
        else:
            cert = design.certificate
            score = cert.gf_hinf
            hurwitz = cert.observer_stable and cert.feedback_stable
            if not hurwitz or not cert.gf_hinf <= options.margin:
                why = "not Hurwitz" if not hurwitz else f"||GF||inf {score:.3f} > {options.margin}"
                penalty = REFUSED + min(score, 10.0)
                return Evaluation(settings, penalty, score, nan, nan, nan, nan, why)
    except DesignError as exc:
        return Evaluation(settings, REFUSED + 10.0, nan, nan, nan, nan, nan, str(exc))
    gf = score if isinstance(design, EIDDesign) else nan
    batch = simulate_batch(variant, plants)
    if not batch.ok.all():
        penalty = REFUSED + (min(score, 10.0) if math.isfinite(score) else 5.0)
        return Evaluation(settings, penalty, gf, nan, nan, nan, nan, "diverged")
    metrics = [
        batch.metrics(i, after=options.after, band=scenario.settling_band)
        for i in range(len(plants))
    ]
    errors = np.array([m.max_error_after for m in metrics])
    settlings = np.array([min(m.settling_time, 1e2) for m in metrics])
    aggregate = np.max if options.robust else np.mean
    error, settling = float(aggregate(errors)), float(aggregate(settlings))
    overshoot = max((m.overshoot for m in metrics if math.isfinite(m.overshoot)), default=nan)
    peaks = np.array([m.peak_torque for m in metrics])
    peak = float(peaks.max())
    if math.isfinite(overshoot):  # a set-point
        cost = settling + max(0.0, overshoot - options.overshoot_limit)
        each = settlings + np.maximum(0.0, np.array([m.overshoot for m in metrics])
                                      - options.overshoot_limit)  # fmt: skip
    else:
        cost, each = error, errors
    worst = int(np.nanargmax(each))
    late = batch.t >= batch.t[-1] - NOISE_WINDOW
    noise = float(np.std(batch.tau[1, late]))  # plants[1]: the scenario's own
    excess = float(np.max(peaks / peak_limits)) - 1.0 - options.torque_tolerance
    why = ""
    if excess > 0.0:
        why = f"peak torque {excess:.2e} beyond the scenario design's (+ tolerance)"
        cost += TORQUE_PENALTY * excess
    if noise > options.torque_noise:
        why = "; ".join(filter(None, [why, f"torque noise {noise:.3g} N·m beyond "
                                             f"{options.torque_noise:g} N·m"]))  # fmt: skip
        cost += TORQUE_PENALTY * (noise / options.torque_noise - 1.0)
    return Evaluation(settings, cost, gf, error, settling, overshoot, peak, why, worst, noise)


def _unstable_corner(scenario: Scenario, design: ObserverEIDDesign) -> tuple[float, str] | None:
    """The worst box corner whose linearised loop is unstable under ``design``, as
    ``(margin, why)``; ``None`` if every corner's loop is stable."""
    box = scenario.uncertainty_set
    assert box is not None  # check_tunable's
    check = scenario.loop_check
    bound = 1.0 if check.sample_time is not None else 0.0
    worst: tuple[float, str] | None = None
    for plant in box.plant_corners(scenario.nominal):
        value = max(loop_margin(design, check, plant, a) for a in thinned(check.angles))
        if value >= bound and (worst is None or value > worst[0]):
            worst = (value, f"the linearised loop is unstable at the box corner m = {plant.m:.4g}, "
                            f"L = {plant.L:.4g}, I = {plant.I:.4g}, J = {plant.J:.4g}, "
                            f"K = {plant.K:.4g} (margin {value:.6g}, needs < {bound:g})")
    return worst


def check_tunable(
    scenario: Scenario, robust: bool = False, start: Settings = None, torque_noise: float = math.inf
) -> None:
    """Refuse, naming the key, a scenario :func:`tune` cannot search: its controller is
    not EID (or ``start``, another controller's settings, has no search space), it has
    no ``[uncertainty]`` box to draw the scoring plants from (with ``robust``, none that
    bounds a plant parameter), or a finite ``torque_noise`` bound on a reference that
    does not come to rest (the torque's deviation there is the tracking torque itself)."""
    if scenario.is_arm:
        if not scenario.arm_box:
            raise ScenarioError(
                f"scenario {scenario.name!r} has no [uncertainty] box to draw tuning arms from"
            )
        if robust:
            corners = scenario.arm_box.corner_count()
            raise ScenarioError(
                f"{scenario.name} is an arm: --robust scores every candidate on each corner of "
                f"its box: {corners} runs a candidate for its "
                f"{len(scenario.arm_box.dimensions)} bounded parameters; its tuner scores the "
                "mean over drawn arms"
            )
        if math.isfinite(torque_noise) or start is not None:
            raise ScenarioError(
                f"{scenario.name} is an arm: its tuner searches EID's per-joint weights; "
                "--torque-noise and a baseline's start bound and search a single link's "
                "controller"
            )
        return
    if math.isfinite(torque_noise) and not isinstance(scenario.reference, (SetPoint, RestToRest)):
        raise ScenarioError(
            f"scenario key 'reference' of {scenario.name!r} is a moving reference "
            f"({type(scenario.reference).__name__}): --torque-noise bounds the standard "
            f"deviation of τ over the last {NOISE_WINDOW:g} s, which there is the tracking "
            "torque, not its noise"
        )
    if start is not None:
        _space(start)
    elif not isinstance(scenario.controller, (EIDSettings, ObserverEIDSettings)):
        raise ScenarioError(
            f"{scenario.name}: tuning needs an EID controller ([controller] type = \"eid\"), "
            f"the scenario has {scenario.controller.type!r}"
        )
    box = scenario.uncertainty_set
    if box is None or box.is_empty:
        raise ScenarioError(
            f"scenario {scenario.name!r} has no [uncertainty] box to draw tuning plants from"
        )
    if robust and not any(getattr(box, k) is not None for k in PLANT_KEYS):
        raise ScenarioError(
            f"scenario key 'uncertainty' of {scenario.name!r} bounds none of m, L, I, J, K: "
            "--robust scores the worst plant of that box"
        )


def cost_meaning(scenario: Scenario, options: TuneOptions) -> tuple[str, str]:
    """What :func:`tune`'s cost measures on ``scenario``, in words, and its unit."""
    corners = 0
    if options.robust and scenario.uncertainty_set is not None:
        corners = len(scenario.uncertainty_set.plant_corners(scenario.nominal))
    what = "arms" if scenario.is_arm else "plants"
    plants = f"{options.plants + 2 + corners} {what}" + (
        f" ({corners} of them the box's corners)" if corners else ""
    )
    how = "worst" if options.robust else "mean"
    if scenario.is_arm:
        how += " worst-joint"
    # overshoot defined (Metrics): every joint's reference comes to rest
    if all(isinstance(r, (SetPoint, RestToRest)) for r in scenario.references):
        return (
            f"{how} {scenario.settling_band * 100:g} % settling time over {plants}, plus 1 s per "
            f"% of overshoot beyond {options.overshoot_limit:g} %",
            "s",
        )
    return f"{how} max |e| after {options.after:g} s over {plants}", "rad"


def tune(
    scenario: Scenario,
    options: TuneOptions = DEFAULT_OPTIONS,
    progress: Callable[[Evaluation], None] | None = None,
    start: Settings = None,
) -> TuneResult:
    """Search the EID design of ``scenario`` (module docstring); deterministic in the seed.

    An arm's search is every joint's weights (:mod:`.arm_tuning`): ``settings`` of its
    evaluations are per-joint tuples and ``plants`` its arms.

    ``start``: another controller's settings to search from instead (``flexjoint compare
    --tune-baselines``), under the same cost, plants and torque bound, which come from
    the scenario's own design. ``paper`` of the result is then ``start`` evaluated.
    """
    check_tunable(scenario, options.robust, start, options.torque_noise)
    if scenario.is_arm:
        from .arm_tuning import arm_problem

        problem, paper, arms, arm_peaks = arm_problem(scenario, options)
        best, history = search(problem, paper, options, progress)
        return TuneResult(best, paper, arm_peaks, len(history), history, arms)
    base = scenario.controller if start is None else start
    plants = tuning_plants(scenario, options.plants, options.seed, options.robust)
    peaks = _peaks(scenario, scenario.controller, plants, options)
    paper = evaluate(scenario, base, plants, options, peaks)
    problem = SearchProblem(
        bounds=[(math.log10(lo), math.log10(hi)) for lo, hi in bounds_for(base).values()],
        start=np.array([math.log10(v) for v in current_values(base)]),
        settings_at=lambda x: settings_at(base, x),
        evaluate=lambda settings: evaluate(scenario, settings, plants, options, peaks),
    )
    best, history = search(problem, paper, options, progress)
    return TuneResult(best, paper, tuple(map(float, peaks)), len(history), history,
                      tuple(plants))  # fmt: skip


def tune_evaluations(scenario: Scenario, budget: int, start: Settings = None) -> int:
    """Candidates :func:`tune` evaluates on ``scenario`` for ``budget``: whole
    generations (at least one)."""
    if scenario.is_arm:
        from .arm_tuning import searched

        per_generation = POPULATION * len(searched(scenario))
        return max(1, budget // per_generation) * per_generation
    return search_evaluations(scenario.controller if start is None else start, budget)


def own_evaluation(scenario: Scenario, options: TuneOptions) -> Evaluation:
    """The scenario's own design scored as :func:`tune` scores a candidate (its cost on
    the same plants, under the same constraints)."""
    check_tunable(scenario, options.robust)
    plants = tuning_plants(scenario, options.plants, options.seed, options.robust)
    peaks = _peaks(scenario, scenario.controller, plants, options)
    return evaluate(scenario, scenario.controller, plants, options, peaks)


def _peaks(
    scenario: Scenario, settings: Settings, plants: list[PlantParameters], options: TuneOptions
) -> np.ndarray:
    """Peak |τ| of the scenario's own design on each plant, N·m (the torque limits).
    With ``robust`` and a finite ``[actuator] torque_limit``, that limit instead: the
    scenario's design may itself fail on a corner, so its peaks there bound nothing."""
    if options.robust and math.isfinite(scenario.torque_limit):
        return np.full(len(plants), scenario.torque_limit)
    batch = simulate_batch(tuned_scenario(scenario, settings), plants)
    return np.array([batch.metrics(i, after=options.after).peak_torque for i in range(len(plants))])


def tuned_scenario(scenario: Scenario, settings: Settings) -> Scenario:
    """``scenario`` with the design ``settings`` and a solver step it resolves.

    ``allow_uncertified``: the tuner checks the certificate with its own margin.
    The design is computed once per value (:mod:`flexjoint.design.cache`), so the
    variant reuses the one the tuner has checked. A baseline on a digital loop gets
    :func:`~flexjoint.analysis.compare.workable_discretization` (``DesignError`` if none).
    """
    eid = isinstance(settings, (EIDSettings, ObserverEIDSettings))
    variant = dataclasses.replace(scenario, controller=settings, allow_uncertified=eid)
    solver = comparison_solver(variant, controller_of(variant))
    variant = dataclasses.replace(variant, solver=solver)
    if eid or variant.digital is None:
        return variant
    # a baseline: the first discretisation whose sampled loop works, checked once
    return dataclasses.replace(workable_discretization(variant), allow_uncertified=True)


