"""Side-by-side runs of several controllers on one scenario, perturbed and nominal.

One code for every n: on a single link each registered controller runs as
``flexjoint simulate`` would run it; on an n-link arm EID, ``eid-no-estimate`` (the same
controller without δ̃ in ``u_e``) and every registered controller with an arm builder
run one chain per joint (:func:`~flexjoint.sim.arm_dispatch.arm_controller`), the
others are refused with the reason their entry gives. A scenario with ``[controller]
sample_time`` runs every controller through the same digital loop and encoders.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..control.base import Controller
from ..control.digital import Discretization
from ..control.registry import (
    controller_names,
    entry_named,
    settings_for,
)
from ..errors import DesignError, ParameterError, ScenarioError
from ..model.disturbance import Disturbances
from ..model.params import Perturbation
from ..scenario import Scenario
from ..sim.assembly import NO_ESTIMATE, controller_of, without_estimate
from ..sim.digital_build import digital_controller, link_digital_controller
from ..sim.dispatch import run_controller, run_digital_controller, simulate
from ..sim.result import SimulationResult
from ..solver import SolverOptions
from .metrics import Metrics

PLANTS = ("perturbed", "nominal")
"""``perturbed``: the scenario as given; ``nominal``: the design model itself
(no parameter perturbation, no external disturbance)."""


@dataclass(frozen=True)
class ComparisonRun:
    """One controller on one plant; ``joint_metrics`` holds one entry per joint."""

    controller: str
    plant: str
    result: SimulationResult
    joint_metrics: tuple[Metrics, ...]

    @property
    def metrics(self) -> Metrics:
        """The metrics of a single link's run (an arm's are :attr:`joint_metrics`)."""
        if len(self.joint_metrics) != 1:
            raise ParameterError(
                f"the {self.controller} run has {len(self.joint_metrics)} joints: "
                "read ComparisonRun.joint_metrics"
            )
        return self.joint_metrics[0]


def comparison_names(scenario: Scenario | None = None) -> tuple[str, ...]:
    """What ``compare`` runs by default: every registered controller, and on an arm
    ``eid-no-estimate`` after ``eid`` (a single link runs it when asked)."""
    names = controller_names()
    if scenario is None or not scenario.is_arm:
        return names
    return ("eid", NO_ESTIMATE, *(n for n in names if n != "eid"))


def parse_controllers(text: str, scenario: Scenario | None = None) -> tuple[str, ...]:
    """``"eid,pd"`` -> ``("eid", "pd")`` among the registered controllers and
    ``eid-no-estimate``, refusing unknown or repeated names."""
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    known = (*comparison_names(scenario), *(() if scenario is not None and scenario.is_arm
                                            else (NO_ESTIMATE,)))  # fmt: skip
    unknown = [n for n in names if n not in known]
    if not names or unknown:
        raise ScenarioError(
            f"--controllers must be a comma-separated list of {', '.join(known)}, got {text!r}"
        )
    if len(set(names)) != len(names):
        raise ScenarioError(f"--controllers lists a controller twice: {text!r}")
    return names


def nominal_plant(scenario: Scenario) -> Scenario:
    """``scenario`` on its design model: no perturbation, no external disturbance."""
    return dataclasses.replace(scenario, perturbation=Perturbation(), disturbances=Disturbances())


COMPARISON_STEP = 5e-3
"""Largest integration step of a comparison run, s."""


def comparison_solver(scenario: Scenario, controller: Controller) -> SolverOptions:
    """The scenario's solver with a step every controller resolves.

    A preset's step is tested for its own controller only; the baselines'
    laws switch (the sliding mode's boundary layer) or saturate, where the
    integrator's linearisation at the start no longer holds, so each run uses
    at most :data:`COMPARISON_STEP`.
    """
    step = COMPARISON_STEP
    if scenario.solver.step is not None:
        step = min(step, scenario.solver.step)
    return dataclasses.replace(scenario.solver, step=step)


Samples = Callable[[int, int], None]
"""``samples(done, total)``: a digital arm run's progress."""


def run_one(
    scenario: Scenario, name: str, settings: Any = None, samples: Samples | None = None
) -> SimulationResult:
    """Registered controller ``name`` (:func:`~flexjoint.control.registry.controller_names`)
    on ``scenario``, with ``settings`` (default: :func:`settings_for` the scenario's).

    On a digital loop a baseline runs with the first discretisation whose sampled loop
    works (:func:`workable_discretization`): the scenario's was chosen for its own design.
    An arm runs :func:`~flexjoint.sim.arm_dispatch.run_arm_controller`, whose RK4 step
    follows each controller's fastest mode; ``samples(done, total)`` follows its digital
    runs' samples.
    """
    if scenario.is_arm:
        from ..sim.arm_dispatch import run_arm_controller

        if settings is not None:
            raise ParameterError(f"{name} on an arm runs with its arm defaults; "
                                 "settings apply to a single link's controllers")  # fmt: skip
        return run_arm_controller(scenario, name, samples)
    if name == NO_ESTIMATE:
        return _without_estimate(scenario)
    own = settings_for(name, scenario.controller) if settings is None else settings
    variant = dataclasses.replace(scenario, controller=own)
    controller = controller_of(variant)
    variant = dataclasses.replace(variant, solver=comparison_solver(variant, controller))
    if variant.digital is not None:  # every controller through the same digital loop
        if controller.measures_velocity:
            return SimulationResult.refused(
                f"{name} reads velocities; the scenario's digital loop reads encoders only",
                name=variant.name,
            )
        if not entry_named(name).certified:
            try:
                variant = workable_discretization(variant)
            except DesignError as exc:
                return SimulationResult.refused(str(exc), name=variant.name)
        return simulate(variant)
    if entry_named(name).certified:
        return simulate(variant)  # checks the certificate
    return run_controller(variant, controller)


def _without_estimate(scenario: Scenario) -> SimulationResult:
    """The scenario's EID without δ̃ in ``u_e`` on its own loop, or refused with why."""
    try:
        controller = without_estimate(scenario)
    except (ScenarioError, DesignError) as exc:
        return SimulationResult.refused(str(exc), name=NO_ESTIMATE)
    variant = dataclasses.replace(scenario, solver=comparison_solver(scenario, controller))
    if variant.digital is None:
        return run_controller(variant, controller)
    try:
        digital = link_digital_controller(variant, controller=controller)
    except DesignError as exc:
        return SimulationResult.refused(str(exc), name=NO_ESTIMATE)
    return run_digital_controller(variant, digital)


def workable_discretization(variant: Scenario) -> Scenario:
    """``variant`` (a digital loop) with the first of its own discretisation, then zoh,
    foh and tustin, whose sampled loop works on the nominal plant at its sample time.

    Raises
    ------
    DesignError
        If none does: the refusal of the variant's own discretisation.
    """
    digital = variant.digital
    assert digital is not None, "a digital loop's variant"
    methods = dict.fromkeys((digital.discretization, *Discretization))
    first: DesignError | None = None
    for method in methods:
        trial = dataclasses.replace(
            variant, digital=dataclasses.replace(digital, discretization=method)
        )
        try:
            digital_controller(trial)
        except DesignError as exc:
            first = first or exc
            continue
        except ParameterError:  # tustin with held inputs
            continue
        return trial
    assert first is not None
    raise first


def compare(
    scenario: Scenario,
    names: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
    settings: Mapping[str, Any] | None = None,
    samples: Samples | None = None,
) -> list[ComparisonRun]:
    """Run every controller in ``names`` on the perturbed and the nominal plant, each with
    its ``settings[name]`` where given (tuned ones, single links), else
    :func:`settings_for`'s; ``samples`` follows an arm's digital runs.

    Returns
    -------
    list of ComparisonRun
        Controller-major: ``names[0]`` perturbed, ``names[0]`` nominal, ...
    """
    runs = []
    for name in comparison_names(scenario) if names is None else names:
        for plant in PLANTS:
            if progress is not None:
                progress(f"{name} on the {plant} plant")
            target = scenario if plant == "perturbed" else nominal_plant(scenario)
            result = run_one(target, name, (settings or {}).get(name), samples)
            metrics = result.joint_metrics(scenario.metrics_after, scenario.settling_band)
            runs.append(ComparisonRun(name, plant, result, metrics))
    return runs
