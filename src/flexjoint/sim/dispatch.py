"""``simulate(scenario)``: the one entry point that builds a scenario's parts and
runs the engine its settings ask for (continuous, or sampled-data for a digital loop)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..errors import ScenarioError
from .assembly import require_scenario, scenario_controller
from .continuous import run_controller
from .result import SimulationResult
from .sampled import simulate_sampled

if TYPE_CHECKING:
    from ..scenario import Scenario


def simulate(scenario: Scenario, *, allow_uncertified: bool | None = None) -> SimulationResult:
    """Simulate ``scenario``: its true plant under its controller, designed from the nominal.

    An EID design is checked against its certificate first; the baselines
    have none and run as designed. A scenario with ``sampling`` (``[controller]
    sample_time``) runs the digital controller in the sampled-data engine
    (:func:`~flexjoint.sim.sampled.simulate_sampled`).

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
    Fixed-step RK4 (compiled) on the 4 plant + 8 + n_f controller states; the
    outputs between RK4 nodes are cubic Hermite interpolants, of the same
    order as the method, and the torque is re-evaluated from the interpolated
    state. See :class:`~flexjoint.solver.SolverOptions`.
    """
    require_scenario(scenario, "simulate")
    if scenario.sampling is not None:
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
