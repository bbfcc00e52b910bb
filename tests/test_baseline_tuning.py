"""``flexjoint compare --tune-baselines``: each baseline searched by EID's tuner, under
the same cost, plants and constraints, before the comparison."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import flexjoint
from flexjoint.analysis.baseline_tuning import check_budget, tune_baselines, tuned_names
from flexjoint.analysis.compare import comparison_solver, run_one, workable_discretization
from flexjoint.analysis.search_space import space_for
from flexjoint.analysis.tuning import (
    POPULATION,
    TuneOptions,
    current_values,
    evaluate,
    settings_at,
    tuning_plants,
)
from flexjoint.cli import main
from flexjoint.control.baselines import (
    ESOSettings,
    FLMeasurement,
    FLSettings,
    PDSettings,
    SMCSettings,
)
from flexjoint.control.digital import Discretization
from flexjoint.errors import ScenarioError
from flexjoint.sim.assembly import controller_of
from flexjoint.sim.dispatch import simulate_batch
from flexjoint.sim.result import Status

BASELINES = [
    PDSettings(),
    ESOSettings(),
    FLSettings(),
    FLSettings(measurement=FLMeasurement.ORACLE),
    SMCSettings(),
]


@pytest.mark.parametrize("settings", BASELINES, ids=lambda s: type(s).__name__)
def test_a_search_point_is_the_settings_it_came_from(settings: object) -> None:
    """Every baseline's defaults lie inside its ranges (the search starts there), and the
    point of the search they map to gives them back (to the rounding of 10**log10)."""
    space = space_for(settings)
    assert space is not None
    values = current_values(settings)
    assert values == space.values(settings)  # nothing clipped
    back = settings_at(settings, np.log10(np.array(values)))
    assert space.values(back) == pytest.approx(values, rel=1e-14)
    assert type(back) is type(settings)


def test_a_budget_below_one_generation_is_refused_before_any_run(capsys) -> None:  # type: ignore[no-untyped-def]
    """smc searches 4 parameters: one generation is POPULATION × 4 evaluations."""
    scenario = flexjoint.load_scenario("paper-position")
    least = POPULATION * 4
    with pytest.raises(ScenarioError, match=f"--budget {least - 1} is below one generation.*"
                                            f"at least {least} evaluations"):  # fmt: skip
        check_budget(scenario, ["eid", "pd", "smc"], TuneOptions(budget=least - 1))
    check_budget(scenario, ["eid", "pd", "smc"], TuneOptions(budget=least))
    argv = ["compare", "paper-position", "--tune-baselines", "--budget", "5"]
    assert main(argv) == 2
    err = capsys.readouterr()
    assert "below one generation" in err.err and "running" not in err.err + err.out


def test_tuning_options_need_tune_baselines_and_a_single_link(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["compare", "paper-position", "--budget", "40"]) == 2
    err = capsys.readouterr().err
    assert "--budget, --seed, --robust and --torque-noise apply with --tune-baselines only" in err
    assert main(["compare", "two-link-position", "--tune-baselines"]) == 2
    assert "is an arm" in capsys.readouterr().err


def test_what_is_tuned_on_a_digital_loop() -> None:
    """EID keeps its design; fl-oracle reads velocities, which the encoders do not give."""
    why = tuned_names(flexjoint.load_scenario("position-4096"), ["eid", "pd", "fl-oracle"])
    assert why["pd"] == ""
    assert "own design" in why["eid"] and "reads velocities" in why["fl-oracle"]


def test_a_baseline_on_a_digital_loop_gets_a_discretisation_that_works() -> None:
    """position-4096 holds zoh for its EID design; fl's zoh loop is unstable there (the
    refusal names foh), so the comparison runs fl with foh rather than refusing it."""
    scenario = flexjoint.load_scenario("position-4096")
    assert scenario.digital is not None and scenario.digital.discretization is Discretization.ZOH
    variant = dataclasses.replace(scenario, controller=FLSettings())
    with pytest.raises(flexjoint.DesignError, match="foh"):
        flexjoint.digital_controller(variant)
    chosen = workable_discretization(variant)
    assert chosen.digital is not None and chosen.digital.discretization is Discretization.FOH
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexjoint.FlexjointWarning)
        assert run_one(scenario, "fl").status is not Status.REFUSED


def test_tuned_baseline_meets_the_constraints_it_was_tuned_under() -> None:
    """One generation of eso on paper-position with 2 box plants, its peak |τ| allowed 4×
    the scenario design's (eso's defaults need 2.9×, so they are feasible). The returned
    design is feasible and no worse than the defaults; it is checked again from scratch:
    the same cost, and from runs of its own a peak |τ| on every scoring plant within the
    bound."""
    scenario = flexjoint.load_scenario("paper-position")
    options = TuneOptions(budget=POPULATION * 2, seed=3, plants=2, torque_tolerance=3.0)
    tuned = tune_baselines(scenario, ["eid", "eso"], options)
    assert tuned["eid"].result is None
    result = tuned["eso"].result
    assert result is not None and result.evaluations == POPULATION * 2
    best, start = result.best, result.paper
    assert start.settings == ESOSettings() and start.feasible
    assert best.feasible and best.cost <= start.cost
    plants = tuning_plants(scenario, options.plants, options.seed)
    assert list(result.plants) == plants
    peaks = np.array(result.paper_peaks)
    again = evaluate(scenario, best.settings, plants, options, peaks)
    assert again.cost == best.cost  # deterministic: the same runs
    eso = dataclasses.replace(scenario, controller=best.settings)
    batch = simulate_batch(
        dataclasses.replace(eso, solver=flexjoint.SolverOptions(step=5e-3)), plants
    )
    own = np.array([batch.metrics(i).peak_torque for i in range(len(plants))])
    assert np.all(own <= (1.0 + options.torque_tolerance) * peaks)
    assert np.max(own / peaks) > 1.0  # the bound was what held it, not a loose one


def test_compare_reports_the_budget_the_cost_and_the_tuned_settings(tmp_path: Path) -> None:
    argv = ["compare", "paper-position", "--controllers", "eid,eso", "--tune-baselines",
            "--budget", str(POPULATION * 2), "--seed", "1", "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    data = json.loads((tmp_path / "comparison.json").read_text(encoding="utf-8"))
    tuning = data["tuning"]
    assert tuning["budget"] == POPULATION * 2 and tuning["seed"] == 1
    assert tuning["cost"].startswith("mean 2 % settling time") and tuning["cost_unit"] == "s"
    eso = tuning["controllers"]["eso"]
    assert eso["tuned"] and eso["evaluations"] == POPULATION * 2
    assert set(eso["settings"]) == {"observer_bandwidth", "controller_bandwidth"}
    eid = tuning["controllers"]["eid"]
    assert not eid["tuned"] and eid["refused"] == ""
    # EID's cost is its own design's under the tuner's cost, rebuilt here from its runs:
    # mean 2 % settling time over the plants plus the worst overshoot beyond 2 %
    scenario = flexjoint.load_scenario("paper-position")
    plants = tuning_plants(scenario, TuneOptions().plants, 1)
    solver = comparison_solver(scenario, controller_of(scenario))
    variant = dataclasses.replace(scenario, solver=solver)
    batch = simulate_batch(variant, plants)
    metrics = [batch.metrics(i, after=3.0, band=scenario.settling_band) for i in range(len(plants))]
    settling = np.mean([min(m.settling_time, 1e2) for m in metrics])
    overshoot = max(m.overshoot for m in metrics)
    assert eid["cost"] == pytest.approx(settling + max(0.0, overshoot - 2.0), rel=1e-12)
    # the comparison ran the reported settings: eso's row is a run with them
    ran = run_one(scenario, "eso", ESOSettings(**eso["settings"]))
    m = ran.metrics(scenario.metrics_after, scenario.settling_band)
    assert math.isclose(data["eso"]["iae"], m.iae, rel_tol=1e-12)
    md = (tmp_path / "comparison.md").read_text(encoding="utf-8")
    assert "## Tuned baselines" in md and f"budget {POPULATION * 2} evaluations" in md


def test_a_torque_noise_bound_on_a_moving_reference_is_refused(capsys) -> None:  # type: ignore[no-untyped-def]
    """On a tracking reference the torque's deviation over the last 10 s is the tracking
    torque, so a bound on it would refuse every design: refused in one line."""
    assert main(["tune", "tracking-4096", "--torque-noise", "3", "--budget", "40"]) == 2
    err = capsys.readouterr().err
    assert "moving reference (FilteredSinusoid): --torque-noise" in err
    assert "tuning" not in err  # before the search's bar


def test_robust_tuning_of_the_baselines_states_its_cost_and_bounds(capsys) -> None:  # type: ignore[no-untyped-def]
    """--robust scores the worst plant, the box's 32 corners among them; the torque bound
    is then the actuator's limit, and --torque-noise adds its bound."""
    argv = ["compare", "paper-position", "--controllers", "eid,eso", "--tune-baselines",
            "--budget", str(POPULATION * 2), "--robust", "--torque-noise", "3",
            "--json"]  # fmt: skip
    assert main(argv) == 0
    tuning = json.loads(capsys.readouterr().out)["tuning"]
    assert tuning["robust"] is True
    assert tuning["cost"].startswith("worst") and "(32 of them the box's corners)" in tuning["cost"]
    assert "no larger than the torque limit" in tuning["constraints"]
    assert "at most 3 N·m" in tuning["constraints"]
    assert tuning["controllers"]["eso"]["evaluations"] == POPULATION * 2
