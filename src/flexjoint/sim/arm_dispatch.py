"""One entry for arm scenarios: build the parts of an :class:`ArmScenario` and simulate."""

from __future__ import annotations

from ..arm_scenario import ArmScenario
from ..control.arm_eid import arm_eid_controller
from .arm import simulate_arm
from .arm_result import ArmResult


def simulate_arm_scenario(
    scenario: ArmScenario, use_estimate: bool = True, allow_uncertified: bool = False
) -> ArmResult:
    """Simulate ``scenario``'s true arm under its EID controller.

    ``use_estimate=False`` runs the same controller without the EID estimate
    (δ̃ left out of every ``u_e``), the comparison the estimate is judged by.
    A design whose chain fails its certificate or whose coupled loop is unstable
    (:attr:`ArmScenario.refusal`) is not run (status ``refused``) unless
    ``allow_uncertified``.

    Examples
    --------
    >>> from flexjoint import load_arm_scenario
    >>> result = simulate_arm_scenario(load_arm_scenario("two-link-position"))
    >>> result.ok, result.n
    (True, 2)
    """
    refusal = scenario.refusal
    if refusal is not None and not allow_uncertified:
        return ArmResult.refused(refusal, scenario.n, scenario.name)
    return simulate_arm(
        scenario.true_arm,
        arm_eid_controller(scenario.design, use_estimate=use_estimate),
        scenario.references,
        scenario.disturbances,
        scenario.initial_state,
        scenario.duration,
        scenario.output_step,
        step=scenario.step,
        torque_limit=scenario.torque_limit,
        bound=scenario.state_bound,
        name=scenario.name,
    )
