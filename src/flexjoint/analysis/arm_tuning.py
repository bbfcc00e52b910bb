"""What :func:`~flexjoint.analysis.tuning.tune` searches on an arm: every joint's EID
weights, under every chain's certificate, the coupled-loop check and (a digital loop)
the sampled-loop check.

Searched per joint, log-scaled within half a decade of the scenario's weights
(:data:`LOCAL_DECADES`) and inside :data:`~flexjoint.analysis.tuning.BOUNDS` (or
``OBSERVER_BOUNDS``): the tracker design's ρ, T, q2, ω and γ (γ only where
the tracker gives the derivatives; with ``derivatives = "kalman"`` it is not
used), or the Kalman estimator's intensities, q2, ω and T.

Cost of a candidate over the nominal arm, the scenario's true arm and
``plants`` Latin-hypercube draws from its ``[uncertainty]`` box, on the engine
the scenario runs (continuous, or its digital loop on its encoders): for
moving references the mean over the arms of the worst joint's max |e| after
``after`` s (rad); for references that come to rest (set-points, rest-to-rest
moves: their overshoot is defined) the mean of the worst joint's 2 % settling
time (s) plus 1 s per % of overshoot beyond ``overshoot_limit``. Refusals and
the torque rule are those of :mod:`flexjoint.analysis.tuning`: a refused design
(a chain uncertified or with ‖GF‖∞ above ``margin``, the coupled loop
unstable, the sampled loop unworkable, a run diverged) costs
:data:`~flexjoint.analysis.tuning.REFUSED` plus a measure of how far off; each
arm's peak |τ| (worst joint) may exceed the scenario's design's by
``torque_tolerance`` only, at ``TORQUE_PENALTY`` per unit beyond.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..control.arm_eid import arm_eid_controller
from ..design.eid import EIDSettings
from ..design.observer_eid import ObserverEIDSettings
from ..errors import DesignError, ParameterError, ScenarioError
from ..model.arm import ArmParameters
from ..model.uncertainty import SamplingDesign
from ..scenario import Scenario
from ..sim.arm_dispatch import run_arm_batch
from ..sim.result import BatchResult
from .tuning_search import (
    REFUSED,
    TORQUE_PENALTY,
    Evaluation,
    SearchProblem,
    TuneOptions,
    bounds_for,
    current_values,
    settings_at,
)

ARM_PLANTS = 4
"""Drawn arms a candidate is scored on (besides the nominal and the true arm) by
``flexjoint tune``: a digital two-link run of 20 s takes about 0.3 s."""
ChainSettings = EIDSettings | ObserverEIDSettings
LOCAL_DECADES = 0.5
"""Half-width of the search around the scenario's weights, decades: the coupled-loop
and sampled-loop checks refuse most of the single link's ranges on an arm (measured on
two-link-4096 over the whole ranges: 192 candidates, none better than the preset's)."""
GAMMA = 3
"""Position of γ in the tracker design's searched parameters."""


def searched(scenario: Scenario) -> list[tuple[float, float]]:
    """log10 ranges of the searched parameters, joint after joint: within
    :data:`LOCAL_DECADES` of the scenario's own weights, inside the single link's
    ranges."""
    out = []
    for base in scenario.controller:
        ranges = list(bounds_for(base).values())
        current = [math.log10(v) for v in current_values(base)]
        if _fixed_gamma(scenario):
            del ranges[GAMMA], current[GAMMA]
        out += [(max(math.log10(lo), c - LOCAL_DECADES), min(math.log10(hi), c + LOCAL_DECADES))
                for (lo, hi), c in zip(ranges, current, strict=True)]  # fmt: skip
    return out


def searched_names(scenario: Scenario) -> list[list[str]]:
    """Per joint, the names of its searched parameters (order of :func:`searched`)."""
    out = []
    for base in scenario.controller:
        names = list(bounds_for(base))
        if _fixed_gamma(scenario):
            del names[GAMMA]
        out.append(names)
    return out


def _fixed_gamma(scenario: Scenario) -> bool:
    """γ is not searched: the Kalman filters give the derivatives."""
    return scenario.derivatives is not None and isinstance(scenario.controller[0], EIDSettings)


def arm_settings_at(scenario: Scenario, x: np.ndarray) -> tuple[ChainSettings, ...]:
    """Each joint's settings with its searched parameters at ``10**x`` (order of
    :func:`searched`)."""
    per = len(x) // scenario.n
    out: list[ChainSettings] = []
    for i, base in enumerate(scenario.controller):
        values = np.asarray(x[per * i : per * (i + 1)], dtype=float)
        if _fixed_gamma(scenario):
            assert isinstance(base, EIDSettings)
            values = np.insert(values, GAMMA, math.log10(base.gamma))
            chain = settings_at(base, values)
            assert isinstance(chain, EIDSettings)
            out.append(dataclasses.replace(chain, gamma=base.gamma))
        else:
            out.append(settings_at(base, values))
    return tuple(out)


def tuning_arms(scenario: Scenario, count: int, seed: int) -> list[ArmParameters]:
    """The nominal arm, the scenario's true arm and ``count`` Latin-hypercube draws."""
    box = scenario.arm_box
    draws = box.draw(SamplingDesign.LHS, count, seed, 0, count)
    drawn = [box.plant(scenario.arm, dict(zip(box.dimensions, row, strict=True)))
             for row in draws]  # fmt: skip
    return [scenario.arm, scenario.true_arm, *drawn]


def _runs(variant: Scenario, arms: list[ArmParameters]) -> BatchResult:
    """``variant``'s design on ``arms``, on the engine the scenario runs."""
    return run_arm_batch(variant, arms, arm_eid_controller(variant.arm_design))


def evaluate_arm(
    scenario: Scenario,
    settings: tuple[ChainSettings, ...],
    arms: list[ArmParameters],
    options: TuneOptions,
    peak_limits: np.ndarray | None,
) -> tuple[Evaluation, np.ndarray]:
    """Cost of ``settings`` on ``arms`` (module docstring), and each arm's peak |τ|."""
    nan = math.nan
    none = np.full(len(arms), nan)
    try:
        variant = dataclasses.replace(scenario, controller=settings)
        gf = max((c.gf_hinf for c in variant.arm_design.certificates if hasattr(c, "gf_hinf")),
                 default=nan)  # fmt: skip
        if math.isfinite(gf) and gf > options.margin:
            why = f"||GF||inf {gf:.3f} > {options.margin}"
            return Evaluation(settings, REFUSED + min(gf, 10.0), gf, nan, nan, nan, nan, why), none
        if variant.refusal is not None:
            verdict = variant.coupled_check
            return Evaluation(settings, REFUSED + 1.0 + verdict.unstable_fraction, gf, nan, nan,
                              nan, nan, variant.refusal), none  # fmt: skip
        batch = _runs(variant, arms)
    except (DesignError, ParameterError) as exc:
        return Evaluation(settings, REFUSED + 10.0, nan, nan, nan, nan, nan, str(exc)), none
    if not batch.ok.all():
        return Evaluation(settings, REFUSED + 5.0, gf, nan, nan, nan, nan, "diverged"), none
    per_joint = [batch.all_metrics(options.after, scenario.settling_band, joint=j)
                 for j in range(scenario.n)]  # fmt: skip
    error = float(np.mean([max(m[r].max_error_after for m in per_joint)
                           for r in range(len(arms))]))  # fmt: skip
    settling = float(np.mean([max(_capped(m[r].settling_time) for m in per_joint)
                              for r in range(len(arms))]))  # fmt: skip
    overshoot = max((m[r].overshoot for m in per_joint for r in range(len(arms))
                     if math.isfinite(m[r].overshoot)), default=nan)  # fmt: skip
    peaks = np.array([max(m[r].peak_torque for m in per_joint) for r in range(len(arms))])
    if math.isfinite(overshoot):  # moves to rest, as tuning.evaluate decides
        cost = settling + max(0.0, overshoot - options.overshoot_limit)
    else:
        cost = error
    evaluation = Evaluation(settings, cost, gf, error, settling, overshoot, float(peaks.max()))
    if peak_limits is not None:
        excess = float(np.max(peaks / peak_limits)) - 1.0 - options.torque_tolerance
        if excess > 0.0:
            why = f"peak torque {excess:.2e} beyond the scenario design's (+ tolerance)"
            evaluation = dataclasses.replace(evaluation, cost=cost + TORQUE_PENALTY * excess,
                                             refused=why)  # fmt: skip
    return evaluation, peaks


def _capped(settling: float) -> float:
    """A settling time for the cost: never settled (inf, or undefined) counts 100 s."""
    return min(settling, 1e2) if math.isfinite(settling) else 1e2


def arm_problem(
    scenario: Scenario, options: TuneOptions
) -> tuple[SearchProblem, Evaluation, tuple[ArmParameters, ...], tuple[float, ...]]:
    """The search over ``scenario``'s per-joint weights (module docstring): the problem,
    the scenario's own design evaluated, the scoring arms and that design's peak |τ| on
    each (N·m, the torque bound).

    Raises
    ------
    ScenarioError
        If the duration does not exceed the cost's window start.
    DesignError
        If the scenario's own design does not run on the tuning arms.
    """
    if scenario.duration <= options.after:
        raise ScenarioError(f"{scenario.name}: duration {scenario.duration:g} s must exceed the "
                            f"tuning cost's window start, {options.after:g} s")  # fmt: skip
    arms = tuning_arms(scenario, options.plants, options.seed)
    paper, peaks = evaluate_arm(scenario, scenario.controller, arms, options, None)
    if not paper.feasible or not np.all(np.isfinite(peaks)):
        raise DesignError(f"{scenario.name}: its own design does not run on the tuning arms "
                          f"({paper.refused}); there is nothing to improve from")  # fmt: skip
    start = []
    for base in scenario.controller:
        values = [math.log10(v) for v in current_values(base)]
        if _fixed_gamma(scenario):
            del values[GAMMA]
        start += values
    problem = SearchProblem(
        bounds=searched(scenario),
        start=np.array(start),
        settings_at=lambda x: arm_settings_at(scenario, x),
        evaluate=lambda settings: evaluate_arm(scenario, settings, arms, options, peaks)[0],
    )
    return problem, paper, tuple(arms), tuple(map(float, peaks))
