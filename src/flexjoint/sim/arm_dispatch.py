"""One entry for arm scenarios: build the parts of an :class:`Scenario` and simulate."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

from .._blas import with_one_blas_thread
from ..control.arm_base import ArmController
from ..control.arm_digital import ArmDigitalController
from ..control.arm_eid import arm_eid_controller
from ..control.registry import entry_named
from ..errors import DesignError, ParameterError, ScenarioError
from ..model.arm import ArmParameters
from ..scenario import Scenario
from ..solver import SolverOptions
from .arm import simulate_arm, simulate_arm_batch
from .arm_digital_build import arm_digital_controller
from .arm_sampled import Progress, simulate_arm_sampled, simulate_arm_sampled_batch
from .assembly import NO_ESTIMATE
from .parts import RunOptions
from .result import BatchResult, SimulationResult


def simulate_arm_scenario(
    scenario: Scenario, use_estimate: bool = True, allow_uncertified: bool = False
) -> SimulationResult:
    """Simulate ``scenario``'s true arm under its EID controller.

    ``use_estimate=False`` runs the same controller without the EID estimate
    (δ̃ left out of every ``u_e``), the comparison the estimate is judged by.
    A design whose chain fails its certificate or whose coupled loop is unstable
    (:attr:`Scenario.refusal`) is not run (status ``refused``) unless
    ``allow_uncertified``. A scenario with ``[controller] sample_time`` runs its
    digital controller on its encoders (:func:`run_arm_digital`), as a single-link
    ``simulate`` does.

    Raises
    ------
    ParameterError
        For ``use_estimate=False`` on a digital scenario, or encoders (``[sensor]``)
        without a digital loop.

    Examples
    --------
    >>> from flexjoint import load_scenario
    >>> result = simulate_arm_scenario(load_scenario("two-link-position"))
    >>> result.ok, result.joints
    (True, 2)
    """
    refusal = scenario.refusal
    if refusal is not None and not allow_uncertified:
        return SimulationResult.refused(refusal, scenario.name, joints=scenario.n)
    if scenario.sample_time is not None:
        if not use_estimate:
            raise ParameterError(
                f"{scenario.name}: use_estimate=False runs the continuous loop; this scenario "
                "runs a digital one ([controller] sample_time)"
            )
        return run_arm_digital(scenario, scenario.sample_time, allow_uncertified)[0]
    check_sensor_loop(scenario)
    return simulate_arm(
        scenario.true_arm,
        arm_eid_controller(scenario.arm_design, use_estimate=use_estimate),
        scenario.references,
        scenario.joint_disturbances,
        scenario.initial_states,
        arm_run_options(scenario),
    )


def arm_run_options(scenario: Scenario, name: str | None = None) -> RunOptions:
    """The engines' :class:`~flexjoint.sim.parts.RunOptions` of ``scenario``, named
    ``name`` (default: the scenario's)."""
    return RunOptions(
        duration=scenario.duration,
        output_step=scenario.output_step,
        torque_limit=scenario.torque_limit,
        solver=SolverOptions(step=scenario.solver.step, state_bound=scenario.solver.state_bound),
        name=scenario.name if name is None else name,
        motor=scenario.actuator.motor,
    )


def run_arm_digital(
    scenario: Scenario, sample_time: float, allow_uncertified: bool = False,
    progress: Progress | None = None, arm: ArmParameters | None = None,
) -> tuple[SimulationResult, ArmDigitalController]:
    """``scenario`` under its digital controller at ``sample_time`` (s), reading its
    ``[sensor]``, with the scenario's computation delay; the controller too, for its
    discretisation and replaced-reading count. ``progress(done, total)`` follows the
    samples (:func:`~flexjoint.sim.arm_sampled.simulate_arm_sampled`); ``arm`` replaces
    the scenario's true arm.

    Raises
    ------
    DesignError
        If the design is refused or the sampled loop cannot work at ``sample_time``
        (unless ``allow_uncertified``).
    """
    digital = arm_digital_controller(scenario, sample_time, allow_unworkable=allow_uncertified)
    return run_arm_digital_controller(scenario, digital, arm, progress), digital


def run_arm_digital_controller(
    scenario: Scenario,
    digital: object,
    arm: ArmParameters | None = None,
    progress: Progress | None = None,
) -> SimulationResult:
    """The sampled-data arm engine on ``scenario``'s parts under ``digital`` (an
    :class:`~flexjoint.control.arm_digital.ArmDigitalController`) and its encoders;
    ``arm`` replaces the scenario's true arm
    (:func:`~flexjoint.sim.dispatch.run_digital_controller` for every n)."""
    if not isinstance(digital, ArmDigitalController):
        raise ParameterError(f"{scenario.name} is an arm: its digital controller is an "
                             "ArmDigitalController (flexjoint.digital_controller)")  # fmt: skip
    return simulate_arm_sampled(scenario.true_arm if arm is None else arm, digital,
                                scenario.joint_disturbances, scenario.initial_states,
                                arm_run_options(scenario), sensor=scenario.sensor,
                                progress=progress)  # fmt: skip


def arm_controller(name: str, scenario: Scenario) -> ArmController:
    """The controller ``name`` for ``scenario``'s nominal arm: ``eid`` (the scenario's
    design), ``eid-no-estimate`` (the same without δ̃ in ``u_e``) or a registered
    controller with an arm builder, one chain per joint with its ``arm_defaults``.

    Raises
    ------
    ScenarioError
        For a controller that does not run on an arm, with its entry's reason.
    """
    if name == "eid":
        return arm_eid_controller(scenario.arm_design)
    if name == NO_ESTIMATE:
        return arm_eid_controller(scenario.arm_design, use_estimate=False)
    entry = entry_named(name)
    if entry.build_arm is None or entry.arm_defaults is None:
        raise ScenarioError(f"{name} does not run on an arm: {entry.arm_refusal}")
    return entry.build_arm(scenario.arm, entry.arm_defaults(scenario.controller))


def run_arm_controller(
    scenario: Scenario, name: str, progress: Progress | None = None
) -> SimulationResult:
    """Controller ``name`` (:func:`arm_controller`) on ``scenario``'s true arm, on the
    engine the scenario runs: its digital loop on its encoders (sample time,
    discretisation, delay, torque limit; the sampled loop checked on the nominal arm)
    or the continuous loop. EID is refused as :func:`simulate_arm_scenario` refuses it;
    a controller that cannot run there is a ``refused`` result with the reason."""
    joints = scenario.n
    if name.startswith("eid") and scenario.refusal is not None and not scenario.allow_uncertified:
        return SimulationResult.refused(f"refused: {scenario.refusal}", name, joints=joints)
    try:
        controller = arm_controller(name, scenario)
    except (ScenarioError, ParameterError) as exc:
        return SimulationResult.refused(str(exc), name, joints=joints)
    if scenario.sample_time is None:
        check_sensor_loop(scenario)
        return simulate_arm(scenario.true_arm, controller, scenario.references,
                            scenario.joint_disturbances, scenario.initial_states,
                            arm_run_options(scenario, name))  # fmt: skip
    try:
        digital = arm_digital_controller(scenario, scenario.sample_time, controller=controller,
                                         allow_unworkable=scenario.allow_uncertified)  # fmt: skip
    except DesignError as exc:
        return SimulationResult.refused(str(exc), name, joints=joints)
    return dataclasses.replace(run_arm_digital_controller(scenario, digital, progress=progress),
                               name=name)  # fmt: skip


def check_sensor_loop(scenario: Scenario) -> None:
    """Refuse encoders (``[sensor]``) on a continuous loop, which would ignore them."""
    if scenario.sample_time is None and not scenario.sensor.ideal:
        raise ParameterError(
            f"{scenario.name}: [sensor] models the encoders a digital loop reads; give "
            "[controller] sample_time or --sample-time"
        )


@with_one_blas_thread
def run_arm_batch(
    scenario: Scenario,
    arms: Sequence[ArmParameters],
    controller: ArmController | None = None,
    *,
    threads: int | None = None,
    done: Callable[[], None] | None = None,
) -> BatchResult:
    """``controller`` on each of ``arms`` (the true arms), on the engine ``scenario`` runs:
    its digital loop on its encoders, with its sample time, delay and discretisation
    (one encoder realisation for all runs), or the continuous loop. Each row equals
    the single run of its arm bit for bit (tests).

    ``controller`` defaults to the scenario's EID design; ``threads`` caps numba's
    threads; ``done()`` is called once per digital run as it ends.

    Raises
    ------
    DesignError
        If the scenario's own design is refused (:attr:`Scenario.refusal`) or its
        sampled loop cannot work.
    ParameterError
        For encoders (``[sensor]``) without a digital loop.
    """
    check_sensor_loop(scenario)
    if controller is None:
        if scenario.refusal is not None:
            raise DesignError(f"refused: {scenario.refusal}")
        controller = arm_eid_controller(scenario.arm_design)
    options = arm_run_options(scenario)
    if scenario.sample_time is not None:
        digital = arm_digital_controller(scenario, scenario.sample_time, controller=controller)
        return simulate_arm_sampled_batch(
            arms, digital, scenario.joint_disturbances, scenario.initial_states, options,
            sensor=scenario.sensor, done=done, threads=threads,
        )  # fmt: skip
    return simulate_arm_batch(arms, controller, scenario.references, scenario.joint_disturbances,
                              scenario.initial_states, options, threads=threads)  # fmt: skip


def simulate_arm_plant(scenario: Scenario, arm: ArmParameters) -> SimulationResult:
    """``scenario``'s EID design on the true arm ``arm``: the single run that a row of
    :func:`run_arm_batch` given ``arm`` equals (refused as :func:`simulate_arm_scenario`
    refuses)."""
    if scenario.refusal is not None:
        return SimulationResult.refused(scenario.refusal, scenario.name, joints=scenario.n)
    if scenario.sample_time is not None:
        return run_arm_digital(scenario, scenario.sample_time, arm=arm)[0]
    check_sensor_loop(scenario)
    return simulate_arm(arm, arm_eid_controller(scenario.arm_design), scenario.references,
                        scenario.joint_disturbances, scenario.initial_states,
                        arm_run_options(scenario))  # fmt: skip
