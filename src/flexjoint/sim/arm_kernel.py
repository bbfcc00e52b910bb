"""Compiled closed loop of an n-link arm under its EID controller, classical RK4.

State ``[q, θ, q̇, θ̇, x_c]`` (n each, then the controller's states). The
reference and the disturbances' time parts are tabulated at half steps
(column ``2k`` is t = k·h); the disturbances' velocity parts are four gains
per joint. The controller's fast modes (γ) bound the step: RK4 is stable to
about 2.8/|λ|max, 9 ms at γ = 300.
"""

from __future__ import annotations

import numba
import numpy as np

from ..model.arm_dynamics import jerk_terms, link_accelerations, mass_matrix
from .integrator import STATUS_BOUND, STATUS_NONFINITE, STATUS_OK

_jit = numba.njit(cache=True, error_model="numpy")


@_jit
def arm_torque(xc, q, theta, j, ctrl, conv, ref, limit):  # pragma: no cover - compiled
    """Converter torque (limited) and the controller inputs ``w`` at table column ``j``."""
    C, D, cs = ctrl[2], ctrl[3], ctrl[4]
    H, G, Ic, g, K, I, Dd = conv  # noqa: E741 - the model's symbol
    n = q.shape[0]
    w = np.zeros(7 * n)
    for i in range(n):
        w[7 * i] = q[i]
        for d in range(5):
            w[7 * i + 2 + d] = ref[i, d, j]
    v = C @ xc + D @ w
    u_e = np.empty(n)
    z2 = np.empty(n)
    z3 = np.empty(n)
    z4 = np.empty(n)
    for i in range(n):
        u_e[i] = v[4 * i]
        z2[i] = v[4 * i + 1]
        z3[i] = v[4 * i + 2]
        z4[i] = xc[cs * i + 3]
    M = mass_matrix(q, H, Ic)
    xi = jerk_terms(q, z2, z3, z4, H, G, g)
    rest = np.empty(n)
    a = np.empty(n)
    for i in range(n):
        rest[i] = z3[i] - ref[i, 2, j]
        a[i] = u_e[i] + ref[i, 4, j]
    rhs = M @ a + xi - M @ (Dd * rest)
    tau = np.empty(n)
    for i in range(n):
        total = rhs[i] + K[i] * (ref[i, 2, j] + rest[i])
        tau[i] = min(max(I[i] * total / K[i] - K[i] * (q[i] - theta[i]), -limit), limit)
        w[7 * i + 1] = tau[i]
    return tau, w


@_jit
def arm_derivative(x, j, ctrl, conv, plant, eps1, eps2, gains, ref, limit):  # pragma: no cover
    """``ẋ`` of the closed loop and the applied torque at table column ``j``."""
    A, B = ctrl[0], ctrl[1]
    Ht, Gt, Ict, gt, Kt, It = plant
    n = Kt.shape[0]
    q, theta = x[:n], x[n : 2 * n]
    q1, theta1 = x[2 * n : 3 * n], x[3 * n : 4 * n]
    xc = x[4 * n :]
    tau, w = arm_torque(xc, q, theta, j, ctrl, conv, ref, limit)
    dx = np.empty_like(x)
    spring = Kt * (q - theta)
    e1 = eps1[:, j] + gains[:, 0] * q1 + gains[:, 1] * theta1
    e2 = eps2[:, j] + gains[:, 2] * q1 + gains[:, 3] * theta1
    dx[:n] = q1
    dx[n : 2 * n] = theta1
    dx[2 * n : 3 * n] = link_accelerations(q, q1, e1 - spring, Ht, Gt, Ict, gt)
    dx[3 * n : 4 * n] = (spring + tau + e2) / It
    dx[4 * n :] = A @ xc + B @ w
    return dx, tau


@_jit
def integrate_arm(
    x0, h, steps, every, ctrl, conv, plant, eps1, eps2, gains, ref, limit, bound
):  # pragma: no cover - compiled
    """RK4 over ``steps`` steps of ``h`` s; outputs every ``every`` steps.

    Returns ``(states, torques, status, failed_step)``: rows at t = 0, every·h, …
    up to the last finite sample, the integrator status and the step it failed at.
    """
    n = plant[4].shape[0]
    outputs = steps // every + 1
    states = np.empty((outputs, x0.shape[0]))
    torques = np.empty((outputs, n))
    x = x0.copy()
    row = 0
    for k in range(steps + 1):
        j = 2 * k
        if k % every == 0:
            _, tau = arm_derivative(x, j, ctrl, conv, plant, eps1, eps2, gains, ref, limit)
            states[row] = x
            torques[row] = tau
            row += 1
        if k == steps:
            break
        k1, _ = arm_derivative(x, j, ctrl, conv, plant, eps1, eps2, gains, ref, limit)
        k2, _ = arm_derivative(x + 0.5 * h * k1, j + 1, ctrl, conv, plant, eps1, eps2, gains,
                               ref, limit)
        k3, _ = arm_derivative(x + 0.5 * h * k2, j + 1, ctrl, conv, plant, eps1, eps2, gains,
                               ref, limit)
        k4, _ = arm_derivative(x + h * k3, j + 2, ctrl, conv, plant, eps1, eps2, gains, ref,
                               limit)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        status = STATUS_OK
        for i in range(x.shape[0]):
            if not np.isfinite(x[i]):
                status = STATUS_NONFINITE
        for i in range(4 * n):
            if status == STATUS_OK and abs(x[i]) > bound:
                status = STATUS_BOUND
        if status != STATUS_OK:
            return states[:row], torques[:row], status, k + 1
    return states[:row], torques[:row], STATUS_OK, steps
