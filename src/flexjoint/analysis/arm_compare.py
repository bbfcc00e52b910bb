"""EID against the baselines on an arm scenario, on the perturbed arm and on the model.

Controllers (:data:`ARM_CONTROLLERS`):

- ``eid``: the scenario's EID design;
- ``eid-no-estimate``: the same controller without δ̃ in ``u_e``;
- ``fl``: feedback linearisation with the tracker's derivatives and the
  scenario's own γ and feedback weights (EID without observer and estimate);
- ``pd``: Tomei's PD on the motor angles with the arm's inverse-dynamics
  feed-forward, gains :data:`ARM_PD`.

A scenario with ``[controller] sample_time`` runs every controller through the
same digital loop: its sample time, computation delay, torque limit and
encoders (:func:`~flexjoint.sim.arm_digital_build.arm_digital_controller`, with
the sampled loop checked on the nominal arm); a controller whose sampled loop
cannot work there is refused with the spectral radii that say so.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..arm_scenario import ArmScenario
from ..control.arm_base import ArmController
from ..control.arm_baselines import arm_fl_controller, arm_pd_controller
from ..control.arm_eid import arm_eid_controller
from ..control.baselines.fl import FLSettings
from ..control.baselines.pd import PDSettings
from ..design.eid import EIDSettings
from ..errors import DesignError, ScenarioError
from ..model.disturbance import Disturbances
from ..sim.arm import simulate_arm
from ..sim.arm_digital_build import arm_digital_controller
from ..sim.arm_dispatch import check_sensor_loop
from ..sim.arm_result import ArmResult
from ..sim.arm_sampled import Progress, simulate_arm_sampled

ARM_CONTROLLERS = ("eid", "eid-no-estimate", "fl", "pd")
ARM_PD = PDSettings(kp=215.4, kd=52.75, derivative_time_constant=0.01)
"""Best of a 10 × 10 grid (k_p in 1..1000, k_d in 0.3..100, log-spaced) on the two-link
presets' perturbed arms, by the worse joint's max |e| after 5 s: 0.035 rad on
``two-link-position`` and 0.016 rad on ``two-link-tracking``."""


def parse_arm_controllers(text: str) -> tuple[str, ...]:
    """``"eid,pd"`` -> ``("eid", "pd")`` among :data:`ARM_CONTROLLERS`."""
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    unknown = [n for n in names if n not in ARM_CONTROLLERS]
    if not names or unknown or len(set(names)) != len(names):
        raise ScenarioError(
            f"--controllers for an arm must be a comma-separated list of distinct "
            f"{', '.join(ARM_CONTROLLERS)}, got {text!r}"
        )
    return names


def arm_controller(name: str, scenario: ArmScenario) -> ArmController:
    """The controller ``name`` (:data:`ARM_CONTROLLERS`) for ``scenario``'s nominal arm."""
    if name == "eid":
        return arm_eid_controller(scenario.design)
    if name == "eid-no-estimate":
        return arm_eid_controller(scenario.design, use_estimate=False)
    settings = scenario.controller[0]
    if name == "fl":
        gamma = settings.gamma if isinstance(settings, EIDSettings) else FLSettings().gamma
        return arm_fl_controller(
            scenario.nominal, FLSettings(feedback=settings.feedback, gamma=gamma)
        )
    if name == "pd":
        return arm_pd_controller(scenario.nominal, ARM_PD)
    raise ScenarioError(f"unknown arm controller {name!r}; known: {', '.join(ARM_CONTROLLERS)}")


@dataclass(frozen=True, eq=False)
class ArmComparisonRun:
    """One controller on the perturbed arm and on the nominal arm without disturbances."""

    name: str
    perturbed: ArmResult
    nominal: ArmResult


def compare_arm(
    scenario: ArmScenario,
    names: Sequence[str] = ARM_CONTROLLERS,
    progress: Callable[[str], None] | None = None,
    samples: Progress | None = None,
) -> list[ArmComparisonRun]:
    """Run every controller of ``names`` on ``scenario`` (module docstring);
    ``samples(done, total)`` follows a digital run's samples."""
    check_sensor_loop(scenario)
    runs = []
    quiet = (Disturbances(),) * scenario.n
    cases = ((scenario.true_arm, scenario.disturbances), (scenario.nominal, quiet))
    for name in names:
        if progress is not None:
            progress(name)
        controller = arm_controller(name, scenario)
        if scenario.sample_time is not None:
            runs.append(_digital_run(scenario, name, controller, samples))
            continue
        perturbed, nominal = (
            simulate_arm(arm, controller, scenario.references, disturbances,
                         scenario.initial_state, scenario.duration, scenario.output_step,
                         step=scenario.step, torque_limit=scenario.torque_limit,
                         bound=scenario.state_bound, name=name)
            for arm, disturbances in cases
        )  # fmt: skip
        runs.append(ArmComparisonRun(name, perturbed, nominal))
    return runs


def _digital_run(
    scenario: ArmScenario, name: str, controller: ArmController, samples: Progress | None
) -> ArmComparisonRun:
    """``controller`` as ``scenario``'s digital loop on its encoders, perturbed and nominal."""
    assert scenario.sample_time is not None
    if name.startswith("eid") and scenario.refusal is not None:
        refused = ArmResult.refused(f"refused: {scenario.refusal}", scenario.n, name)
        return ArmComparisonRun(name, refused, refused)
    try:
        digital = arm_digital_controller(scenario, scenario.sample_time,
                                         computation_delay=scenario.computation_delay,
                                         controller=controller)  # fmt: skip
    except DesignError as exc:
        refused = ArmResult.refused(str(exc), scenario.n, name)
        return ArmComparisonRun(name, refused, refused)
    quiet = (Disturbances(),) * scenario.n
    perturbed, nominal = (
        simulate_arm_sampled(arm, digital, disturbances, scenario.initial_state,
                             scenario.duration, bound=scenario.state_bound, name=name,
                             sensor=scenario.sensor, progress=samples)
        for arm, disturbances in ((scenario.true_arm, scenario.disturbances),
                                  (scenario.nominal, quiet))
    )  # fmt: skip
    return ArmComparisonRun(name, perturbed, nominal)
