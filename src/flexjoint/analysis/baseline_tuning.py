"""The baselines tuned with EID's tuner before a comparison (``compare --tune-baselines``).

Each baseline is searched by :func:`~flexjoint.analysis.tuning.tune` from its default
settings over its :mod:`~flexjoint.analysis.search_space`, with the budget, seed, cost,
scoring plants and constraints ``flexjoint tune`` gives EID on the same scenario: the
scenario's loop (digital, encoders, delay), its torque limit, and a peak |τ| on every
scoring plant no larger than the scenario's own design's. EID runs the scenario's own
design, which this does not tune: where that design was set by hand, the comparison
favours the baselines.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..control.registry import entry_named, settings_for
from ..errors import ScenarioError
from ..sim.assembly import controller_of
from .tuning import (
    POPULATION,
    Evaluation,
    TuneOptions,
    TuneResult,
    bounds_for,
    check_tunable,
    own_evaluation,
    tune,
)

if TYPE_CHECKING:
    from ..scenario import Scenario


@dataclass(frozen=True)
class TunedBaseline:
    """One baseline's search: its result, or why it was not searched."""

    name: str
    result: TuneResult | None = None
    skipped: str = ""
    own: Evaluation | None = None
    """EID's entry: the scenario's own design scored by the same cost (not searched)."""

    @property
    def settings(self) -> Any:
        """The settings the comparison runs: the best feasible design found, else the
        defaults (``None`` if not searched)."""
        return None if self.result is None else self.result.best.settings


def tuned_names(scenario: Scenario, names: Sequence[str]) -> dict[str, str]:
    """Each baseline of ``names`` -> ``""`` if it is tuned, else why not (EID runs its
    own design; a controller that reads velocities cannot run on a digital loop)."""
    out: dict[str, str] = {}
    for name in names:
        if entry_named(name).certified:
            out[name] = "runs the scenario's own design"
            continue
        variant = dataclasses.replace(scenario, controller=settings_for(name, scenario.controller))
        if scenario.digital is not None and controller_of(variant).measures_velocity:
            out[name] = "reads velocities; the scenario's digital loop reads encoders only"
            continue
        out[name] = ""
    return out


def generation(scenario: Scenario, name: str) -> int:
    """Evaluations in one generation of ``name``'s search."""
    return POPULATION * len(bounds_for(settings_for(name, scenario.controller)))


def check_budget(scenario: Scenario, names: Sequence[str], options: TuneOptions) -> None:
    """Refuse, before any run, a budget below one generation of a tuned baseline's
    search, or a scenario the options cannot score (:func:`.tuning.check_tunable`)."""
    budget = options.budget
    tuned = [n for n, why in tuned_names(scenario, names).items() if not why]
    if not tuned:
        return
    check_tunable(scenario, options.robust, settings_for(tuned[0], scenario.controller),
                  options.torque_noise)  # fmt: skip
    least = max(generation(scenario, n) for n in tuned)
    if budget < least:
        needs = ", ".join(f"{n} {generation(scenario, n)}" for n in tuned)
        raise ScenarioError(
            f"--budget {budget} is below one generation of the differential evolution: "
            f"at least {least} evaluations ({needs})"
        )


def tune_baselines(
    scenario: Scenario,
    names: Sequence[str],
    options: TuneOptions,
    progress: Callable[[str, Evaluation], None] | None = None,
) -> dict[str, TunedBaseline]:
    """Tune every baseline of ``names`` (module docstring); deterministic in the seed."""
    check_budget(scenario, names, options)
    out: dict[str, TunedBaseline] = {}
    for name, why in tuned_names(scenario, names).items():
        if why:
            own = own_evaluation(scenario, options) if entry_named(name).certified else None
            out[name] = TunedBaseline(name, skipped=why, own=own)
            continue
        start = settings_for(name, scenario.controller)

        def step(evaluation: Evaluation, name: str = name) -> None:
            if progress is not None:
                progress(name, evaluation)

        out[name] = TunedBaseline(name, tune(scenario, options, step, start=start))
    return out
