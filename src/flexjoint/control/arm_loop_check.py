"""Is an arm's coupled closed loop locally stable? Checked before a run.

Each joint's chain is certified on its own single-link model ((45)-(47), or
the Kalman chain's loop check); what that leaves out is the coupling through
``M(q)``, the gravity of the other links and the law. Here the whole loop
(nominal arm, the controller's linear part and law, no disturbances) is
linearised by central differences at frozen points of the references: the
plant on the references and their derivatives (motor side from the nominal
inverse dynamics), the tracker on the references' derivatives or the Kalman
estimates on the plant's state, every other controller state at zero. The
loop is locally stable at a point if every eigenvalue has a negative real
part.

Measured: the tracker EID of the two-link presets passes at every point (the
converter decouples the nominal arm exactly); per-joint Kalman-estimator EID
with its linear law on the same arm fails at every point (largest real part
+15 to +17 1/s), and the run leaves the references by tens of radians, while
its chains each pass on their own. As for a single link
(:mod:`flexjoint.control.loop_check`), failing at more than half of the
points is a refusal.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.arm import ArmParameters
from ..model.arm_dynamics import link_accelerations
from ..reference import Reference
from .arm_base import ArmController, ArmLaw, motor_reference

Array = NDArray[np.float64]
CHECK_POINTS = 11
"""Frozen points along the references."""
KALMAN_STATES = 4
"""The Kalman chain's first states estimate ``[q, θ, q̇, θ̇]`` of its joint."""


@dataclass(frozen=True)
class CoupledLoopVerdict:
    """The largest real part of the linearised loop's eigenvalues (1/s), when, and the
    share of points where it is not negative."""

    largest_real_part: float
    time: float
    unstable_fraction: float

    @property
    def unworkable(self) -> bool:
        """Unstable at more than half of the points."""
        return self.unstable_fraction > 0.5


def check_coupled_loop(
    controller: ArmController,
    nominal: ArmParameters,
    references: Sequence[Reference],
    duration: float,
) -> CoupledLoopVerdict:
    """The verdict of the module docstring."""
    worst, when, unstable = -np.inf, 0.0, 0
    times = np.linspace(0.0, duration, CHECK_POINTS)
    for t in times:
        real = _largest_real_part(controller, nominal, references, float(t))
        unstable += not real < 0.0
        if not real < worst:
            worst, when = real, float(t)
    return CoupledLoopVerdict(float(worst), when, unstable / len(times))


def _largest_real_part(
    c: ArmController, arm: ArmParameters, references: Sequence[Reference], t: float
) -> float:
    n = c.n
    r = np.array([ref.evaluate(t)[:, 0] for ref in references])  # (n, 5)
    motor = motor_reference(arm, r[:, :, None])[:, :, 0]
    plant0 = np.concatenate([r[:, 0], motor[0], r[:, 1], motor[1]])
    xc0 = np.zeros(c.state_size)
    for i in range(n):
        block = slice(c.chain_states * i, c.chain_states * i + 4)
        if c.law is ArmLaw.CONVERTER:
            xc0[block] = r[i, :4]  # the tracker on the reference's derivatives
        else:
            xc0[block] = plant0[[i, n + i, 2 * n + i, 3 * n + i]][:KALMAN_STATES]
    H, G, Ic = arm.dynamics_coefficients()
    K, I = arm.stiffness, arm.rotor_inertia  # noqa: E741 - the model's symbol

    def rhs(x: Array) -> Array:
        q, theta, q1, theta1 = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n : 4 * n]
        xc = x[4 * n :]
        tau = c.torque(xc, q, theta, r)
        w = c.inputs(q, theta, tau, r)
        spring = K * (q - theta)
        q2 = link_accelerations(q, q1, -spring, H, G, Ic, arm.g)
        return np.concatenate([q1, theta1, q2, (spring + tau) / I, c.A @ xc + c.B @ w])

    x0 = np.concatenate([plant0, xc0])
    J = np.empty((x0.size, x0.size))
    for j in range(x0.size):
        step = 1e-6 * max(1.0, abs(x0[j]))
        up, down = x0.copy(), x0.copy()
        up[j] += step
        down[j] -= step
        J[:, j] = (rhs(up) - rhs(down)) / (2.0 * step)
    if not np.all(np.isfinite(J)):
        return float("inf")
    return float(np.max(np.linalg.eigvals(J).real))
