"""Compiled closed loop of an n-link arm under its EID controller, classical RK4.

State ``[q, θ, q̇, θ̇, x_c]`` (n each, then the controller's states). The
reference and the disturbances' time parts are tabulated at half steps
(column ``2k`` is t = k·h); the disturbances' velocity parts are four gains
per joint. The controller's fast modes (γ, the observer) bound the step: RK4
is stable to ``h·|λ|max ≈ 2.8``.

Every derivative writes into preallocated buffers (a :class:`Workspace` per
run): the model's functions of :mod:`flexjoint.model.arm_dynamics` in their
``*_into`` forms and a small Cholesky solve written out, since numba's
``np.linalg.solve`` allocates and calls LAPACK on 2 × 2 systems. Measured: 4 µs
an evaluation with allocating calls, well under 1 µs without.
"""

from __future__ import annotations

import numba
import numpy as np

from ..control.arm_base import ACCELERATION, CHAIN_INPUTS, D1_RATE, GRAVITY, Q_DOT, THETA_DOT
from ..control.arm_base import JERK as JERK_IN
from ..model.arm_dynamics import (
    absolute_into,
    inverse_dynamics_into,
    jerk_terms_into,
    mass_matrix_into,
    static_rate_into,
)
from .integrator import STATUS_BOUND, STATUS_NONFINITE, STATUS_OK

_jit = numba.njit(cache=True, error_model="numpy")

INPUTS = CHAIN_INPUTS
"""Per joint ``[q, θ, τ, r0..r4, g̃, a, j]``, as :data:`flexjoint.control.arm_base.CHAIN_INPUTS`."""
FEATURE = GRAVITY

# rows of the per-run work array (n columns each)
PHI, W, ACC, JERK, XI, REST, TAU, BIAS, ZERO, RHS, QDD, SCRATCH = range(12)
WORK_ROWS = 12


@_jit
def workspace(n, states):  # pragma: no cover - compiled
    """Buffers of one run: work rows, three n × n matrices, the inputs w, the outputs v
    and the four RK stages."""
    return (
        np.zeros((WORK_ROWS, n)),
        np.zeros((3, n, n)),
        np.zeros(INPUTS * n),
        np.zeros(4 * n),
        np.zeros((5, states)),
    )


@_jit
def cholesky_solve(M, b, L, out):  # pragma: no cover - compiled
    """``out = M⁻¹ b`` for a symmetric positive definite ``M`` (n small), ``L`` scratch.

    A non-positive pivot gives NaN, which the integrator reports as divergence."""
    n = b.shape[0]
    for i in range(n):
        for j in range(i + 1):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = np.sqrt(s) if s > 0.0 else np.nan
            else:
                L[i, j] = s / L[j, j]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@_jit
def affine(P, x, Q, u, out, offset):  # pragma: no cover - compiled
    """``out[offset:offset + rows] = P x + Q u`` (loops: the matrices are small)."""
    for r in range(P.shape[0]):
        total = 0.0
        for c in range(x.shape[0]):
            total += P[r, c] * x[c]
        for c in range(u.shape[0]):
            total += Q[r, c] * u[c]
        out[offset + r] = total


@_jit
def arm_torque(xc, q, theta, col, ctrl, conv, ref, ff, limit, ws):  # pragma: no cover
    """Torques (limited) of the controller's law into ``work[TAU]``, with ``w`` filled.

    ``ctrl = (A, B, C, D, chain_states, law, gravity_scale)``: law 0 is ``τ = v0 + ff``,
    law 1 the converter, law 2 the converter on Kalman derivatives
    (:mod:`flexjoint.control.arm_base`); ``g̃`` is filled when ``gravity_scale`` is not
    all zero, ``a`` and ``j`` under law 2."""
    C, D, cs, law, scale = ctrl[2], ctrl[3], ctrl[4], ctrl[5], ctrl[6]
    H, G, Ic, g, K, I, Dd = conv  # noqa: E741 - the model's symbol
    work, mats, w, v = ws[0], ws[1], ws[2], ws[3]
    n = q.shape[0]
    for i in range(n):
        w[INPUTS * i] = q[i]
        w[INPUTS * i + 1] = theta[i]
        w[INPUTS * i + 2] = 0.0
        for d in range(5):
            w[INPUTS * i + 3 + d] = ref[i, d, col]
    if np.any(scale != 0.0):
        absolute_into(q, work[PHI])
        inverse_dynamics_into(work[PHI], work[ZERO], work[ZERO], H, G, Ic, g, work[SCRATCH])
        for i in range(n):
            w[INPUTS * i + FEATURE] = work[SCRATCH, i] * scale[i]
    if law == 2:
        _link_features(xc, q, theta, cs, H, G, Ic, g, K, work, mats, w)
    affine(C, xc, D, w, v, 0)
    if law == 0:
        for i in range(n):
            tau = min(max(v[4 * i] + ff[i, col], -limit), limit)
            work[TAU, i] = tau
            w[INPUTS * i + 2] = tau
        return
    # the tracker's derivative estimates z2, z3 (outputs) and z4 (a state), per joint
    for i in range(n):
        work[SCRATCH, i] = v[4 * i + 1]
        work[REST, i] = v[4 * i + 2]
        if law == 2:
            work[RHS, i] = w[INPUTS * i + JERK_IN] + xc[cs * i + D1_RATE] * Dd[i] / K[i]
        else:
            work[RHS, i] = xc[cs * i + 3]
    absolute_into(q, work[PHI])
    absolute_into(work[SCRATCH], work[W])
    absolute_into(work[REST], work[ACC])
    absolute_into(work[RHS], work[JERK])
    M = mats[0]
    if law != 2:  # law 2: _link_features left M(q) there
        mass_matrix_into(work[PHI], H, Ic, M)
    jerk_terms_into(work[PHI], work[W], work[ACC], work[JERK], H, G, g, work[XI])
    for i in range(n):
        work[REST, i] = v[4 * i + 2] - ref[i, 2, col]  # ë estimate
    for i in range(n):
        total = work[XI, i] + K[i] * (ref[i, 2, col] + work[REST, i])
        for m in range(n):
            total += M[i, m] * (v[4 * m] + ref[m, 4, col] - Dd[m] * work[REST, m])
        tau = I[i] * total / K[i] - K[i] * (q[i] - theta[i])
        tau = min(max(tau, -limit), limit)
        work[TAU, i] = tau
        w[INPUTS * i + 2] = tau


@_jit
def _link_features(xc, q, theta, cs, H, G, Ic, g, K, work, mats, w):  # pragma: no cover
    """``a = M⁻¹(K(θ − q) − g(q))`` and its rate ``j`` along the Kalman chains' velocity
    estimates into the inputs ``w`` (:data:`flexjoint.control.arm_base.ARM_FEATURES`)."""
    n = q.shape[0]
    M = mats[0]
    absolute_into(q, work[PHI])
    mass_matrix_into(work[PHI], H, Ic, M)
    inverse_dynamics_into(work[PHI], work[ZERO], work[ZERO], H, G, Ic, g, work[SCRATCH])
    for i in range(n):
        work[RHS, i] = K[i] * (theta[i] - q[i]) - work[SCRATCH, i]
    cholesky_solve(M, work[RHS], mats[2], work[ACC])
    for i in range(n):
        w[INPUTS * i + ACCELERATION] = work[ACC, i]
        work[SCRATCH, i] = xc[cs * i + Q_DOT]
    absolute_into(work[SCRATCH], work[W])
    absolute_into(work[ACC], work[JERK])
    static_rate_into(work[PHI], work[W], work[JERK], H, G, g, work[REST])
    for i in range(n):
        work[RHS, i] = K[i] * (xc[cs * i + THETA_DOT] - xc[cs * i + Q_DOT]) - work[REST, i]
    cholesky_solve(M, work[RHS], mats[2], work[QDD])
    for i in range(n):
        w[INPUTS * i + JERK_IN] = work[QDD, i]


@_jit
def arm_derivative(x, col, ctrl, conv, plant, eps1, eps2, gains, ref, ff, limit, ws, dx):
    """``dx = ẋ`` of the closed loop at table column ``col``; torques in ``work[TAU]``."""
    A, B = ctrl[0], ctrl[1]
    Ht, Gt, Ict, gt, Kt, It = plant
    work, mats, w = ws[0], ws[1], ws[2]
    n = Kt.shape[0]
    q, theta = x[:n], x[n : 2 * n]
    xc = x[4 * n :]
    arm_torque(xc, q, theta, col, ctrl, conv, ref, ff, limit, ws)
    _plant_rate(x, col, work[TAU], Ht, Gt, Ict, gt, Kt, It, eps1, eps2, gains, work, mats, dx)
    affine(A, xc, B, w, dx, 4 * n)


@_jit
def _status(x, n, bound):  # pragma: no cover - compiled
    status = STATUS_OK
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            status = STATUS_NONFINITE
    for i in range(4 * n):
        if status == STATUS_OK and abs(x[i]) > bound:
            status = STATUS_BOUND
    return status


@_jit
def integrate_arm_into(
    x0, h, steps, every, ctrl, conv, plant, eps1, eps2, gains, ref, ff, limit, bound,
    states, torques,
):  # pragma: no cover - compiled
    """RK4 over ``steps`` steps of ``h`` s, writing rows every ``every`` steps into
    ``states`` (the first ``states.shape[1]`` states: ``2n`` keeps q and θ only) and
    ``torques``; returns ``(rows written, status, failed step)``."""
    n = plant[4].shape[0]
    ws = workspace(n, x0.shape[0])
    stages = ws[4]
    k1, k2, k3, k4, y = stages[0], stages[1], stages[2], stages[3], stages[4]
    work = ws[0]
    x = x0.copy()
    row = 0
    half = 0.5 * h
    for k in range(steps + 1):
        col = 2 * k
        arm_derivative(x, col, ctrl, conv, plant, eps1, eps2, gains, ref, ff, limit, ws, k1)
        if k % every == 0:
            for i in range(states.shape[1]):
                states[row, i] = x[i]
            torques[row] = work[TAU]
            row += 1
        if k == steps:
            break
        for i in range(x.shape[0]):
            y[i] = x[i] + half * k1[i]
        arm_derivative(y, col + 1, ctrl, conv, plant, eps1, eps2, gains, ref, ff, limit, ws, k2)
        for i in range(x.shape[0]):
            y[i] = x[i] + half * k2[i]
        arm_derivative(y, col + 1, ctrl, conv, plant, eps1, eps2, gains, ref, ff, limit, ws, k3)
        for i in range(x.shape[0]):
            y[i] = x[i] + h * k3[i]
        arm_derivative(y, col + 2, ctrl, conv, plant, eps1, eps2, gains, ref, ff, limit, ws, k4)
        for i in range(x.shape[0]):
            x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        status = _status(x, n, bound)
        if status != STATUS_OK:
            return row, status, k + 1
    return row, STATUS_OK, steps


@_jit
def integrate_arm(
    x0, h, steps, every, ctrl, conv, plant, eps1, eps2, gains, ref, ff, limit, bound
):  # pragma: no cover - compiled
    """:func:`integrate_arm_into` with its own output arrays; returns
    ``(states, torques, status, failed_step)`` up to the last finite sample."""
    n = plant[4].shape[0]
    outputs = steps // every + 1
    states = np.empty((outputs, x0.shape[0]))
    torques = np.empty((outputs, n))
    rows, status, failed = integrate_arm_into(
        x0, h, steps, every, ctrl, conv, plant, eps1, eps2, gains, ref, ff, limit, bound,
        states, torques,
    )
    return states[:rows], torques[:rows], status, failed


@numba.njit(cache=True, error_model="numpy", parallel=True)
def integrate_arm_batch(
    x0, h, steps, every, ctrl, conv, Hs, Gs, Ics, g, Ks, Is, eps1, eps2, gains, ref, ff,
    limit, bound, angles, torques, rows, status, failed,
):  # pragma: no cover - compiled
    """:func:`integrate_arm_into` for many true arms (run r: ``Hs[r]``, ``Gs[r]``,
    ``Ics[r]``, ``Ks[r]``, ``Is[r]``) on numba's threads; q and θ into ``angles[r]``."""
    for r in numba.prange(Hs.shape[0]):
        plant = (Hs[r], Gs[r], Ics[r], g, Ks[r], Is[r])
        rows[r], status[r], failed[r] = integrate_arm_into(
            x0, h, steps, every, ctrl, conv, plant, eps1, eps2, gains, ref, ff, limit, bound,
            angles[r], torques[r],
        )


@_jit
def plant_held(x, tau, first, m, h, plant, eps1, eps2, gains, work, bound):  # pragma: no cover
    """``m`` RK4 steps of ``h`` s of the plant alone (``x = [q, θ, q̇, θ̇]``, in place) under
    the held torques ``tau``, from half-step table column ``first``; returns the status
    (non-finite, or beyond ``bound``)."""
    Ht, Gt, Ict, gt, Kt, It = plant
    n = Kt.shape[0]
    stages = work[0]
    rows, mats = work[1], work[2]
    k1, k2, k3, k4, y = stages[0], stages[1], stages[2], stages[3], stages[4]
    for step in range(m):
        col = first + 2 * step
        _plant_rate(x, col, tau, Ht, Gt, Ict, gt, Kt, It, eps1, eps2, gains, rows, mats, k1)
        for i in range(4 * n):
            y[i] = x[i] + 0.5 * h * k1[i]
        _plant_rate(y, col + 1, tau, Ht, Gt, Ict, gt, Kt, It, eps1, eps2, gains, rows, mats, k2)
        for i in range(4 * n):
            y[i] = x[i] + 0.5 * h * k2[i]
        _plant_rate(y, col + 1, tau, Ht, Gt, Ict, gt, Kt, It, eps1, eps2, gains, rows, mats, k3)
        for i in range(4 * n):
            y[i] = x[i] + h * k3[i]
        _plant_rate(y, col + 2, tau, Ht, Gt, Ict, gt, Kt, It, eps1, eps2, gains, rows, mats, k4)
        for i in range(4 * n):
            x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return _status(x, n, bound)


@_jit
def _plant_rate(x, col, tau, Ht, Gt, Ict, gt, Kt, It, eps1, eps2, gains, work, mats, dx):
    # pragma: no cover - compiled
    n = Kt.shape[0]
    q, theta = x[:n], x[n : 2 * n]
    q1, theta1 = x[2 * n : 3 * n], x[3 * n : 4 * n]
    absolute_into(q, work[PHI])
    absolute_into(q1, work[W])
    inverse_dynamics_into(work[PHI], work[W], work[ZERO], Ht, Gt, Ict, gt, work[BIAS])
    mass_matrix_into(work[PHI], Ht, Ict, mats[1])
    for i in range(n):
        spring = Kt[i] * (q[i] - theta[i])
        e1 = eps1[i, col] + gains[i, 0] * q1[i] + gains[i, 1] * theta1[i]
        e2 = eps2[i, col] + gains[i, 2] * q1[i] + gains[i, 3] * theta1[i]
        work[RHS, i] = e1 - spring - work[BIAS, i]
        dx[i] = q1[i]
        dx[n + i] = theta1[i]
        dx[3 * n + i] = (spring + tau[i] + e2) / It[i]
    cholesky_solve(mats[1], work[RHS], mats[2], work[QDD])
    for i in range(n):
        dx[2 * n + i] = work[QDD, i]
