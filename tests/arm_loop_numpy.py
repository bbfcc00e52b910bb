"""The package's arm controller and model in one numpy right-hand side, for scipy's
solvers: the controller's matrices, ``ArmController.torque`` and the model's link
accelerations, with the references and disturbances evaluated at each call. It
checks the engines' integration of that loop, not the loop itself (for that,
``independent_arm.py`` writes the arm and its EID controller from the equations).
Shared by the Kalman-arm engine test and ``benchmarks/bench_arm.py``."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from flexjoint.control.arm_base import ArmController
from flexjoint.model.arm_dynamics import link_accelerations
from flexjoint.scenario import Scenario


def closed_loop_rhs(
    scenario: Scenario, controller: ArmController
) -> Callable[[float, np.ndarray], np.ndarray]:
    """``f(t, x)`` of ``[q, θ, q̇, θ̇, x_c]`` on the scenario's true arm."""
    arm, n = scenario.true_arm, scenario.n
    H, G, Ic = arm.dynamics_coefficients()
    K, I = arm.stiffness, arm.rotor_inertia  # noqa: E741 - the model's symbol

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        q, theta, q1, theta1, xc = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:4 * n], x[4 * n:]
        r = np.array([ref.evaluate(t)[:, 0] for ref in scenario.references])
        tau = controller.torque(xc, q, theta, r)
        w = controller.inputs(q, theta, tau, r, xc)
        eps = np.array([d.time_signals(np.array([t]))[:, 0] for d in scenario.joint_disturbances])
        spring = K * (q - theta)
        q2 = link_accelerations(q, q1, eps[:, 0] - spring, H, G, Ic, arm.g)
        return np.concatenate([q1, theta1, q2, (spring + tau + eps[:, 1]) / I,
                               controller.A @ xc + controller.B @ w])

    return rhs
