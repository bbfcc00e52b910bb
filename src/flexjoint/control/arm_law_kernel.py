"""The compiled torque law of an arm controller, for one instant.

One source for every user: the continuous arm engine (:mod:`flexjoint.sim.arm_kernel`)
evaluates it inside its RK4 stages, the arm's digital controller
(:mod:`flexjoint.control.arm_digital_step`) once per sample, and the C export
writes the same operations in the same order. The model's functions of
:mod:`flexjoint.model.arm_dynamics` are called in their ``*_into`` forms on
preallocated buffers, with a small Cholesky solve written out, since numba's
``np.linalg.solve`` allocates and calls LAPACK on 2 × 2 systems (measured: 4 µs
an evaluation with allocating calls, well under 1 µs without).
"""

from __future__ import annotations

import numba
import numpy as np

from ..model.arm_dynamics import (
    absolute_into,
    inverse_dynamics_into,
    jerk_terms_into,
    mass_matrix_into,
    static_rate_into,
)
from .arm_base import ACCELERATION, CHAIN_INPUTS, D1_RATE, GRAVITY, Q_DOT, THETA_DOT
from .arm_base import JERK as JERK_IN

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
def any_nonzero(a):  # pragma: no cover - compiled
    """Whether an entry of ``a`` is not 0 (a loop: ``np.any(a != 0)`` allocates per call)."""
    for i in range(a.shape[0]):  # noqa: SIM110 - a generator is not compiled by numba here
        if a[i] != 0.0:
            return True
    return False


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

    ``ctrl`` is an :class:`~flexjoint.control.arm_kernel_records.ArmLawParts`: law 0 is
    ``τ = v0 + ff``, law 1 the converter, law 2 the converter on Kalman derivatives, law
    3 the converter with each joint's sliding term (:mod:`flexjoint.control.arm_base`);
    ``g̃`` is filled when ``gravity_scale`` is not all zero, ``a`` and ``j`` under law 2.
    ``conv`` is the nominal :class:`~flexjoint.control.arm_kernel_records.ArmPlant`."""
    C, D, cs, law, scale = ctrl.C, ctrl.D, ctrl.chain_states, ctrl.law, ctrl.gravity_scale
    H, G, Ic, g, K, I = conv  # noqa: E741 - the model's symbol
    Dd = ctrl.decoupling
    work, mats, w, v = ws[0], ws[1], ws[2], ws[3]
    n = q.shape[0]
    for i in range(n):
        w[INPUTS * i] = q[i]
        w[INPUTS * i + 1] = theta[i]
        w[INPUTS * i + 2] = 0.0
        for d in range(5):
            w[INPUTS * i + 3 + d] = ref[i, d, col]
    if any_nonzero(scale):
        absolute_into(q, work[PHI])
        inverse_dynamics_into(work[PHI], work[ZERO], work[ZERO], H, G, Ic, g, work[SCRATCH])
        for i in range(n):
            w[INPUTS * i + FEATURE] = work[SCRATCH, i] * scale[i]
    if law == 2:
        link_features_into(xc, q, theta, cs, H, G, Ic, g, K, work, mats, w)
    affine(C, xc, D, w, v, 0)
    if law == 0:
        for i in range(n):
            tau = min(max(v[4 * i] + ff[i, col], -limit), limit)
            work[TAU, i] = tau
            w[INPUTS * i + 2] = tau
        return
    if law == 3:  # each joint's sliding term on its surface s = v3 (boundary layer φ)
        for i in range(n):
            k, phi = ctrl.sliding[i, 0], ctrl.sliding[i, 1]
            v[4 * i] -= k * min(max(v[4 * i + 3] / phi, -1.0), 1.0)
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
    if law != 2:  # law 2: link_features_into left M(q) there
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
def link_features_into(xc, q, theta, cs, H, G, Ic, g, K, work, mats, w):  # pragma: no cover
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
