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

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.arm import ArmParameters
from ..model.arm_dynamics import link_accelerations
from ..reference import Reference
from .arm_base import ArmController, motor_reference

Array = NDArray[np.float64]
CHECK_POINTS = 11
"""Frozen points along the references."""


class FrozenPointVerdict:
    """What a check at frozen points of the references found: refused when unstable at
    more than half of them (``unstable_fraction``)."""

    unstable_fraction: float

    @property
    def unworkable(self) -> bool:
        """Unstable at more than half of the points."""
        return self.unstable_fraction > 0.5


def scan_frozen_points(
    margin: Callable[[float], float], duration: float, bound: float
) -> tuple[float, float, float]:
    """``(worst margin, its time, share of points with margin not below bound)`` over
    :data:`CHECK_POINTS` times from 0 to ``duration``; a NaN margin counts as unstable."""
    worst, when, unstable = -np.inf, 0.0, 0
    times = np.linspace(0.0, duration, CHECK_POINTS)
    for t in times:
        value = margin(float(t))
        unstable += not value < bound
        if not value < worst:
            worst, when = value, float(t)
    return float(worst), when, unstable / len(times)


@dataclass(frozen=True)
class CoupledLoopVerdict(FrozenPointVerdict):
    """The largest real part of the linearised loop's eigenvalues (1/s), when, and the
    share of points where it is not negative."""

    largest_real_part: float
    time: float
    unstable_fraction: float


def check_coupled_loop(
    controller: ArmController,
    nominal: ArmParameters,
    references: Sequence[Reference],
    duration: float,
) -> CoupledLoopVerdict:
    """The verdict of the module docstring."""
    worst, when, fraction = scan_frozen_points(
        lambda t: _largest_real_part(controller, nominal, references, t), duration, 0.0
    )
    return CoupledLoopVerdict(largest_real_part=worst, time=when, unstable_fraction=fraction)


OPERATING_STATES = {
    "z1": ("ref", 0), "z2": ("ref", 1), "z3": ("ref", 2), "z4": ("ref", 3),
    "q_hat": ("plant", 0), "theta_hat": ("plant", 1),
    "q_dot_hat": ("plant", 2), "theta_dot_hat": ("plant", 3),
    "theta_filter": ("plant", 1),
}
"""Controller states set at an operating point, by label: the tracker on the reference's
derivatives, a state estimate or filtered angle on the plant's; every other state 0."""


def operating_point(
    c: ArmController, arm: ArmParameters, r: Array
) -> tuple[Array, Array]:
    """``(plant [q, θ, q̇, θ̇], controller state)`` frozen on references ``r`` (n, 5): the
    plant on them (motor side from the nominal inverse dynamics), the controller per
    :data:`OPERATING_STATES`."""
    motor = motor_reference(arm, r[:, :, None])[:, :, 0]
    plant = np.stack([r[:, 0], motor[0], r[:, 1], motor[1]])  # (4, n)
    xc = np.zeros(c.state_size)
    for i, chain in enumerate(c.chains):
        for k, label in enumerate(chain.linear.states):
            source = OPERATING_STATES.get(label)
            if source is not None:
                kind, index = source
                xc[c.chain_states * i + k] = r[i, index] if kind == "ref" else plant[index, i]
    return plant.ravel(), xc


def central_jacobian(f: Callable[[Array], Array], x0: Array) -> Array:
    """``∂f/∂x`` at ``x0`` by central differences, step ``1e-6·max(1, |x_j|)``."""
    J = np.empty((x0.size, x0.size))
    for j in range(x0.size):
        step = 1e-6 * max(1.0, abs(x0[j]))
        up, down = x0.copy(), x0.copy()
        up[j] += step
        down[j] -= step
        J[:, j] = (f(up) - f(down)) / (2.0 * step)
    return J


def _largest_real_part(
    c: ArmController, arm: ArmParameters, references: Sequence[Reference], t: float
) -> float:
    n = c.n
    r = np.array([ref.evaluate(t)[:, 0] for ref in references])  # (n, 5)
    plant0, xc0 = operating_point(c, arm, r)
    H, G, Ic = arm.dynamics_coefficients()
    K, I = arm.stiffness, arm.rotor_inertia  # noqa: E741 - the model's symbol

    def rhs(x: Array) -> Array:
        q, theta, q1, theta1 = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n : 4 * n]
        xc = x[4 * n :]
        tau = c.torque(xc, q, theta, r)
        w = c.inputs(q, theta, tau, r, xc)
        spring = K * (q - theta)
        q2 = link_accelerations(q, q1, -spring, H, G, Ic, arm.g)
        return np.concatenate([q1, theta1, q2, (spring + tau) / I, c.A @ xc + c.B @ w])

    J = central_jacobian(rhs, np.concatenate([plant0, xc0]))
    if not np.all(np.isfinite(J)):
        return float("inf")
    return float(np.max(np.linalg.eigvals(J).real))
