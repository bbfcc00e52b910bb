"""Local stability of a closed loop: the Jacobian at an equilibrium, by differences.

Any controller in the :class:`~flexjoint.control.base.Controller` form closes
the loop with the plant (4)-(5); at a set-point equilibrium its eigenvalues
decide local asymptotic stability (Lyapunov's indirect method).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..control.base import Controller
from ..model.params import PlantParameters
from ..model.plant import plant_accelerations
from ..sim.result import SimulationResult


def closed_loop_derivative(
    x: NDArray[np.float64],
    plant: PlantParameters,
    controller: Controller,
    reference: NDArray[np.float64],
) -> NDArray[np.float64]:
    """``ẋ`` of plant + controller at state ``x = [q, θ, q̇, θ̇, x_c]``, no disturbance."""
    y, xc = x[:4], x[4:]
    tau = controller.torque(xc, y, reference)
    q_ddot, theta_ddot = plant_accelerations(
        y[0], y[1], tau, 0.0, 0.0, plant.mgL, plant.I, plant.J, plant.K
    )
    return np.concatenate(
        ([y[2], y[3], q_ddot, theta_ddot], controller.derivative(xc, y, tau, reference))
    )


def closed_loop_jacobian(
    x: NDArray[np.float64],
    plant: PlantParameters,
    controller: Controller,
    reference: NDArray[np.float64],
    step: float = 1e-6,
) -> NDArray[np.float64]:
    """Central-difference Jacobian of :func:`closed_loop_derivative` at ``x``.

    The step is ``step · max(1, |x_i|)``; the truncation error is O(step²)
    relative to the second derivatives, far below the eigenvalue margins
    the tests check.
    """
    n = x.size
    jac = np.empty((n, n))
    for i in range(n):
        h = step * max(1.0, abs(float(x[i])))
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        jac[:, i] = (
            closed_loop_derivative(up, plant, controller, reference)
            - closed_loop_derivative(down, plant, controller, reference)
        ) / (2.0 * h)
    return jac


def final_state_poles(
    result: SimulationResult, plant: PlantParameters, controller: Controller
) -> NDArray[np.complex128]:
    """Closed-loop eigenvalues at the last sample of a set-point run, 1/s.

    For a run that has settled the last sample is (to the run's accuracy) the
    equilibrium; all real parts negative means the set-point is locally
    asymptotically stable. A limit cycle shows up as a pole in the right half.
    """
    x = np.concatenate(
        (
            [result.q[-1], result.theta[-1], result.q_dot[-1], result.theta_dot[-1]],
            result.controller_states[-1],
        )
    )
    jac = closed_loop_jacobian(x, plant, controller, result.reference[:, -1])
    return np.asarray(np.linalg.eigvals(jac))
