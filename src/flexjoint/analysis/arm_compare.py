"""EID against the baselines on an arm scenario, on the perturbed arm and on the model.

Controllers: ``eid`` (the scenario's EID design), ``eid-no-estimate`` (the same
controller without δ̃ in ``u_e``) and every registered controller
(:mod:`flexjoint.control.registry`): those with an arm builder run one chain per
joint with their ``arm_defaults`` (``pd``: Tomei's PD with the arm's
inverse-dynamics feed-forward, :data:`~flexjoint.control.arm_baselines.ARM_PD`;
``fl``: feedback linearisation with the scenario's γ and feedback weights;
``eso``: each joint's ADRC), the others are refused with the reason their entry
gives.

A scenario with ``[controller] sample_time`` runs every controller through the
same digital loop: its sample time, discretisation, computation delay, torque
limit and encoders (:func:`~flexjoint.sim.arm_digital_build.arm_digital_controller`,
with the sampled loop checked on the nominal arm); a controller whose sampled
loop cannot work there is refused with the spectral radii that say so.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..control.arm_base import ArmController
from ..control.arm_eid import arm_eid_controller
from ..control.registry import controller_names, entry_named
from ..errors import DesignError, ScenarioError
from ..model.disturbance import Disturbances
from ..scenario import Scenario
from ..sim.arm import simulate_arm
from ..sim.arm_digital_build import arm_digital_controller
from ..sim.arm_dispatch import arm_run_options, check_sensor_loop
from ..sim.arm_sampled import Progress, simulate_arm_sampled
from ..sim.result import SimulationResult


def arm_controller_names() -> tuple[str, ...]:
    """``eid``, ``eid-no-estimate`` and every registered controller but ``eid``."""
    return ("eid", "eid-no-estimate", *(n for n in controller_names() if n != "eid"))


ARM_CONTROLLERS = arm_controller_names()
"""The built-in names an arm comparison takes (:func:`arm_controller_names` also lists
those registered later)."""


def parse_arm_controllers(text: str) -> tuple[str, ...]:
    """``"eid,pd"`` -> ``("eid", "pd")`` among :func:`arm_controller_names`."""
    known = arm_controller_names()
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    unknown = [n for n in names if n not in known]
    if not names or unknown or len(set(names)) != len(names):
        raise ScenarioError(
            f"--controllers for an arm must be a comma-separated list of distinct "
            f"{', '.join(known)}, got {text!r}"
        )
    return names


def arm_controller(name: str, scenario: Scenario) -> ArmController:
    """The controller ``name`` for ``scenario``'s nominal arm.

    Raises
    ------
    ScenarioError
        For a controller that does not run on an arm, with its entry's reason.
    """
    if name == "eid":
        return arm_eid_controller(scenario.arm_design)
    if name == "eid-no-estimate":
        return arm_eid_controller(scenario.arm_design, use_estimate=False)
    entry = entry_named(name)
    if entry.build_arm is None or entry.arm_defaults is None:
        raise ScenarioError(f"{name} does not run on an arm: {entry.arm_refusal}")
    return entry.build_arm(scenario.arm, entry.arm_defaults(scenario.controller))


@dataclass(frozen=True, eq=False)
class ArmComparisonRun:
    """One controller on the perturbed arm and on the nominal arm without disturbances."""

    name: str
    perturbed: SimulationResult
    nominal: SimulationResult


def compare_arm(
    scenario: Scenario,
    names: Sequence[str] = ARM_CONTROLLERS,
    progress: Callable[[str], None] | None = None,
    samples: Progress | None = None,
) -> list[ArmComparisonRun]:
    """Run every controller of ``names`` on ``scenario`` (module docstring);
    ``samples(done, total)`` follows a digital run's samples."""
    check_sensor_loop(scenario)
    runs = []
    quiet = (Disturbances(),) * scenario.n
    cases = ((scenario.true_arm, scenario.joint_disturbances), (scenario.arm, quiet))
    for name in names:
        if progress is not None:
            progress(name)
        try:
            controller = arm_controller(name, scenario)
        except ScenarioError as exc:
            refused = SimulationResult.refused(str(exc), name, joints=scenario.n)
            runs.append(ArmComparisonRun(name, refused, refused))
            continue
        if scenario.sample_time is not None:
            runs.append(_digital_run(scenario, name, controller, samples))
            continue
        perturbed, nominal = (
            simulate_arm(arm, controller, scenario.references, disturbances,
                         scenario.initial_states, arm_run_options(scenario, name))
            for arm, disturbances in cases
        )  # fmt: skip
        runs.append(ArmComparisonRun(name, perturbed, nominal))
    return runs


def _digital_run(
    scenario: Scenario, name: str, controller: ArmController, samples: Progress | None
) -> ArmComparisonRun:
    """``controller`` as ``scenario``'s digital loop on its encoders, perturbed and nominal."""
    assert scenario.sample_time is not None
    if name.startswith("eid") and scenario.refusal is not None:
        refused = SimulationResult.refused(f"refused: {scenario.refusal}", name, joints=scenario.n)
        return ArmComparisonRun(name, refused, refused)
    try:
        digital = arm_digital_controller(scenario, scenario.sample_time, controller=controller)
    except DesignError as exc:
        refused = SimulationResult.refused(str(exc), name, joints=scenario.n)
        return ArmComparisonRun(name, refused, refused)
    quiet = (Disturbances(),) * scenario.n
    perturbed, nominal = (
        simulate_arm_sampled(arm, digital, disturbances, scenario.initial_states,
                             arm_run_options(scenario, name), sensor=scenario.sensor,
                             progress=samples)
        for arm, disturbances in ((scenario.true_arm, scenario.joint_disturbances),
                                  (scenario.arm, quiet))
    )  # fmt: skip
    return ArmComparisonRun(name, perturbed, nominal)
