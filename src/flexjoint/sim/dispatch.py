"""The entry points that take a scenario: they build its parts (true plant,
disturbances, reference, controller, options) and run the engine its settings ask
for. :func:`simulate` is the one a user calls; the others serve the commands."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from .._blas import with_one_blas_thread
from ..control.base import Controller
from ..control.digital import DigitalController
from ..errors import DesignError, ParameterError, ScenarioError
from ..model.arm import ArmParameters
from ..model.disturbance import Disturbances
from ..model.params import PlantParameters
from .assembly import require_scenario, run_options, scenario_controller
from .batch import RECORD_STEP, run_batch
from .batch_kernel import BATCH_KERNELS
from .budget import check_memory
from .common import signal_frequency
from .compilation import needs_compiling
from .continuous import run_continuous
from .digital_build import digital_controller, digital_settings, link_digital_controller
from .result import BatchResult, SimulationResult
from .sampled import run_digital, run_digital_batch
from .sampled_lanes_kernel import run_sampled_lane_batch

if TYPE_CHECKING:
    from ..control.arm_base import ArmController
    from ..control.arm_digital import ArmDigitalController
    from ..scenario import Scenario


@with_one_blas_thread
def simulate(
    scenario: Scenario, *, allow_uncertified: bool | None = None
) -> SimulationResult:
    """Simulate ``scenario``: its true plant under its controller, designed from the nominal.

    A single link gives a :class:`SimulationResult` of 1-D series; an n-link arm
    (``scenario.is_arm``) the same type with a joint axis, one column a joint
    (:func:`~flexjoint.sim.arm_dispatch.simulate_arm_scenario`).

    An EID design is checked against its certificate first; the baselines
    have none and run as designed. A scenario with ``digital`` (``[controller]
    sample_time``) runs the digital controller in the sampled-data engine
    (:func:`simulate_sampled`).

    Parameters
    ----------
    scenario : Scenario
        Plant, disturbances, reference, controller settings, duration and grid.
    allow_uncertified : bool, optional
        Override of ``scenario.allow_uncertified``: simulate a design whose
        stability certificate fails instead of refusing it.

    Returns
    -------
    SimulationResult
        Samples every ``scenario.output_step`` s (at the sample instants for a
        digital controller). Status is ``REFUSED`` (no
        samples) for an uncertified design without override, ``DIVERGED`` (samples
        up to the failure) if the plant state left ``solver.state_bound`` or
        became non-finite.

    Notes
    -----
    Exponential Runge–Kutta of stiff order 4 (compiled) on the 4 plant + 8 + n_f
    controller states: the closed loop's linear part is integrated exactly, so
    the step follows the plant, not the tracker's γ; outputs between steps come
    from the method's continuous extension, the torque re-evaluated there. See
    :mod:`~flexjoint.sim.exponential` and :class:`~flexjoint.solver.SolverOptions`.
    """

    require_scenario(scenario, "simulate")
    if scenario.is_arm:
        from .arm_dispatch import simulate_arm_scenario

        override = scenario.allow_uncertified if allow_uncertified is None else allow_uncertified
        return simulate_arm_scenario(scenario, allow_uncertified=override)
    if scenario.digital is not None:
        return simulate_sampled(scenario, allow_uncertified=allow_uncertified)
    if not (scenario.sensor.ideal and scenario.actuator.ideal):
        raise ScenarioError(
            f"scenario {scenario.name!r} has a sensor or actuator model, which only a digital "
            "controller reads: set [controller] sample_time (or --sample-time)"
        )
    controller, refusal = scenario_controller(scenario, allow_uncertified)
    if controller is None:
        return SimulationResult.refused(refusal, name=scenario.name)
    return run_controller(scenario, controller)


def run_controller(
    scenario: Scenario, controller: Controller, plant: PlantParameters | None = None
) -> SimulationResult:
    """The continuous engine on ``scenario``'s parts under any ``controller`` (no
    certificate check: a baseline or a hand-built :class:`Controller`); ``plant``
    replaces the scenario's true plant."""
    return run_continuous(
        scenario.true_plant if plant is None else plant,
        scenario.joint_disturbances[0],
        scenario.references[0],
        controller,
        scenario.initial_states[0],
        run_options(scenario),
    )


def simulate_sampled(
    scenario: Scenario,
    sample_time: float | None = None,
    *,
    allow_uncertified: bool | None = None,
) -> SimulationResult:
    """Simulate ``scenario`` with its controller as a digital loop.

    Parameters as :func:`~flexjoint.sim.digital_build.digital_controller`.
    Returns the same result as the continuous engine, sampled at the sample
    instants (``sample_times``), with the readings and commands in ``extra``
    and the event counts in ``events``.
    """
    require_scenario(scenario, "simulate_sampled")
    return sampled_run(scenario, sample_time, allow_uncertified=allow_uncertified)[0]


def sampled_run(
    scenario: Scenario,
    sample_time: float | None = None,
    *,
    allow_uncertified: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[SimulationResult, DigitalController | ArmDigitalController | None]:
    """:func:`simulate_sampled`, and the digital controller it ran (``None`` where the
    design was refused): its discretisation, delay and counts. ``progress(done,
    total)`` follows an arm run's samples."""
    require_scenario(scenario, "simulate_sampled")
    settings = digital_settings(scenario, sample_time)
    override = scenario.allow_uncertified if allow_uncertified is None else allow_uncertified
    try:
        ctrl = digital_controller(scenario, settings.sample_time, allow_uncertified=override)
    except DesignError as exc:
        return SimulationResult.refused(str(exc), name=scenario.name, joints=scenario.n), None
    return run_digital_controller(scenario, ctrl, progress=progress), ctrl


def run_digital_controller(
    scenario: Scenario,
    ctrl: DigitalController | ArmDigitalController,
    plant: PlantParameters | ArmParameters | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SimulationResult:
    """The sampled-data engine on ``scenario``'s parts under ``ctrl``, a link's or an
    arm's (:func:`~flexjoint.sim.arm_sampled.simulate_arm_sampled`, whose samples
    ``progress(done, total)`` follows); ``plant`` replaces the scenario's true plant."""
    if scenario.is_arm:
        from .arm_dispatch import run_arm_digital_controller

        arm = None if plant is None else _arm_of(scenario, plant, "plant")
        return run_arm_digital_controller(scenario, ctrl, arm, progress)
    if not isinstance(ctrl, DigitalController):
        raise ParameterError(f"{scenario.name} is a single link: its digital controller is "
                             "a DigitalController (flexjoint.digital_controller)")  # fmt: skip
    return run_digital(
        scenario.true_plant if plant is None else _link_of(plant, "plant"),
        scenario.joint_disturbances[0],
        ctrl,
        scenario.initial_states[0],
        run_options(scenario),
        scenario.sensor,
        scenario.actuator,
    )


@with_one_blas_thread
def simulate_plant(
    scenario: Scenario,
    plant: PlantParameters | ArmParameters,
    disturbances: Disturbances | None = None,
) -> SimulationResult:
    """:func:`simulate` with ``plant`` (and ``disturbances``) as the true plant: the
    single run that row ``i`` of :func:`simulate_batch` given ``plants[i]`` equals. An
    arm scenario takes an :class:`~flexjoint.model.arm.ArmParameters` and its own
    per-joint disturbances."""
    require_scenario(scenario, "simulate_plant")
    if scenario.is_arm:
        from .arm_dispatch import simulate_arm_plant

        _refuse_per_run_disturbances(disturbances is not None, "simulate_plant")
        return simulate_arm_plant(scenario, _arm_of(scenario, plant, "plant"))
    plant = _link_of(plant, "plant")
    if disturbances is not None:
        scenario = dataclasses.replace(scenario, disturbances=disturbances)
    if scenario.digital is not None:
        return run_digital_controller(scenario, link_digital_controller(scenario), plant)
    controller, refusal = scenario_controller(scenario)
    if controller is None:
        return SimulationResult.refused(refusal, name=scenario.name)
    return run_controller(scenario, controller, plant)


@with_one_blas_thread
def simulate_batch(
    scenario: Scenario,
    plants: Sequence[PlantParameters] | Sequence[ArmParameters],
    disturbances: Sequence[Disturbances] | None = None,
    *,
    record_step: float = RECORD_STEP,
    threads: int | None = None,
    controller: Controller | ArmController | None = None,
) -> BatchResult:
    """Simulate ``scenario``'s controller (or ``controller``) on each of ``plants`` (the
    batch engines).

    Parameters
    ----------
    scenario : Scenario
        Design (from its nominal model), reference, initial state, duration,
        solver and torque limit; its own true plant is not used. A digital loop
        runs in the sampled-data batch engine, one sensor realisation for all.
    plants : sequence of PlantParameters, or of ArmParameters for an arm
        The true plant of each run.
    disturbances : sequence of Disturbances, optional
        One per run; default ``scenario.disturbances`` for all (an arm runs its
        per-joint disturbances on every arm).
    record_step : float
        Spacing of the recorded nodes, s (a whole number of steps, at least one; an
        arm's of its output step or sample time).
    threads : int, optional
        Threads of the compiled kernel (default: numba's, one per core). The
        result does not depend on it.
    controller : Controller or ArmController, optional
        Run this one (designed from the nominal model) instead of the scenario's, on
        the same loop (for an arm an :class:`~flexjoint.control.arm_base.ArmController`).

    Returns
    -------
    BatchResult
        For an arm with a joint axis: ``q`` is (runs, N, n).

    Raises
    ------
    DesignError
        For an EID design refused by its certificate (unless the scenario allows it).
    """
    require_scenario(scenario, "simulate_batch")
    if scenario.is_arm:
        from .arm_dispatch import run_arm_batch

        _refuse_per_run_disturbances(disturbances is not None, "simulate_batch")
        arms = [_arm_of(scenario, plant, "plants[i]") for plant in plants]
        if not arms:
            raise ParameterError("simulate_batch needs at least one plant")
        step = scenario.sample_time or scenario.output_step
        law = None if controller is None else _arm_controller_of(controller)
        return every_nth(run_arm_batch(scenario, arms, law, threads=threads),
                         max(1, round(record_step / step)))  # fmt: skip
    links = [_link_of(plant, "plants[i]") for plant in plants]
    if not links:
        raise ParameterError("simulate_batch needs at least one plant")
    if disturbances is not None and len(disturbances) != len(plants):
        raise ParameterError(
            f"disturbances must be one per plant: {len(disturbances)} for {len(plants)}"
        )
    records = scenario.duration / max(record_step, 1e-300) + 1
    check_memory(
        3 * records * len(plants) + (len(plants) if disturbances else 1) * 2 * records,
        f"{len(plants)} runs of {scenario.duration:g} s recorded every {record_step:g} s",
        "duration or the number of runs",
    )
    if controller is None:
        controller, refusal = scenario_controller(scenario)
        if controller is None:
            raise DesignError(refusal)
    elif not isinstance(controller, Controller):
        raise ParameterError(f"{scenario.name} is a single link: its controller is a "
                             f"Controller, got {type(controller).__name__}")  # fmt: skip
    shared = scenario.joint_disturbances[0] if disturbances is None else disturbances
    options = run_options(scenario)
    if scenario.digital is not None:
        return run_digital_batch(
            links,
            shared,
            link_digital_controller(scenario, controller=controller),
            scenario.initial_states[0],
            options,
            scenario.sensor,
            scenario.actuator,
            record_step=record_step,
            threads=threads,
        )
    return run_batch(
        links,
        shared,
        scenario.references[0],
        controller,
        scenario.initial_states[0],
        options,
        record_step=record_step,
        threads=threads,
    )


def every_nth(batch: BatchResult, every: int) -> BatchResult:
    """``batch`` recorded at every ``every``-th node (views; a row's valid nodes counted
    again)."""
    if every == 1:
        return batch
    return dataclasses.replace(
        batch, t=batch.t[::every], q=batch.q[:, ::every], theta=batch.theta[:, ::every],
        tau=batch.tau[:, ::every], q_ref=batch.q_ref[::every],
        n_valid=(batch.n_valid - 1) // every + 1,
    )  # fmt: skip


def _arm_of(scenario: Scenario, plant: object, name: str) -> ArmParameters:
    """``plant`` as one of ``scenario``'s arms, or a one-line refusal naming ``name``."""
    if not isinstance(plant, ArmParameters) or plant.n != scenario.n:
        raise ParameterError(
            f"{name} must be an ArmParameters of {scenario.n} links for the arm "
            f"{scenario.name!r}, got {type(plant).__name__}"
        )
    return plant


def _arm_controller_of(controller: object) -> ArmController:
    from ..control.arm_base import ArmController

    if not isinstance(controller, ArmController):
        raise ParameterError(f"an arm's controller is an ArmController, got "
                             f"{type(controller).__name__}")  # fmt: skip
    return controller


def _link_of(plant: object, name: str) -> PlantParameters:
    """``plant`` as a single link's, or a one-line refusal naming ``name``."""
    if not isinstance(plant, PlantParameters):
        raise ParameterError(
            f"{name} must be PlantParameters for a single-link scenario, got "
            f"{type(plant).__name__}"
        )
    return plant


def _refuse_per_run_disturbances(given: bool, what: str) -> None:
    if given:
        raise ParameterError(
            f"{what}: an arm runs its scenario's per-joint disturbances on every arm; "
            "disturbances per run are for a single link"
        )


def batch_needs_compiling(scenario: Scenario) -> bool:
    """True if the batch kernel ``scenario``'s studies run has not been compiled on this
    machine (nor loaded in this process)."""
    controller, _ = scenario_controller(scenario)
    if controller is None:
        return False
    if scenario.digital is not None:
        return needs_compiling(run_sampled_lane_batch)
    return needs_compiling(BATCH_KERNELS[controller.law])


def prepare_batch(scenario: Scenario) -> None:
    """Compile (or load) the batch kernel of ``scenario`` with one short run on its
    nominal plant, so that a study's progress shows the compile as a phase of its own."""
    step = scenario.digital.sample_time if scenario.digital is not None else None
    if step is None:
        frequency = signal_frequency(scenario.nominal, scenario.joint_disturbances[0],
                                     scenario.references[0])
        step = scenario.solver.grid(scenario.output_step, frequency, scenario.duration).step
    short = dataclasses.replace(scenario, duration=min(scenario.duration, 2 * step))
    simulate_batch(short, [scenario.nominal])
