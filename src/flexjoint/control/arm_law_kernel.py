"""The compiled torque law of an arm controller, for one instant.

One source for every user: the continuous arm engine (:mod:`flexjoint.sim.arm_kernel`)
evaluates it inside its RK4 stages, the arm's digital controller
(:mod:`flexjoint.control.arm_digital_step`) once per sample, and the C export
writes the same arithmetic (it calls sin and cos per entry, which the tables below
equal). The model's functions of :mod:`flexjoint.model.arm_dynamics` are called in
their ``*_into`` forms on preallocated buffers, with a small Cholesky solve written
out, since numba's ``np.linalg.solve`` allocates and calls LAPACK on 2 × 2 systems
(measured: 4 µs an evaluation with allocating calls, well under 1 µs without).

Three things keep an evaluation short (two links: 2.9 µs → 1.1 µs for the whole
closed-loop derivative): the functions compile without numba's reference counting
(:data:`flexjoint._compiled.leaf_jit`), which was most of the time; the sines and
cosines of the angles are tabulated once per evaluation and shared by the law and,
in the continuous engine, the plant (:func:`fill_trig`); and the linear part's
matrices are multiplied by their nonzero entries only
(:class:`~flexjoint.control.arm_kernel_records.SparseRows`).
"""

from __future__ import annotations

import numpy as np

from .._compiled import jit, leaf_jit
from ..model.arm_dynamics import (
    absolute_into,
    inverse_dynamics_into,
    jerk_terms_into,
    mass_matrix_into,
    static_rate_into,
    trig_into,
)
from .arm_base import ACCELERATION, CHAIN_INPUTS, D1_RATE, GRAVITY, Q_DOT, THETA_DOT
from .arm_base import JERK as JERK_IN
from .arm_kernel_records import ArmLawParts, SparseRows

INPUTS = CHAIN_INPUTS
"""Per joint ``[q, θ, τ, r0..r4, g̃, a, j]``, as :data:`flexjoint.control.arm_base.CHAIN_INPUTS`."""
FEATURE = GRAVITY

# rows of the per-run work array (n columns each)
PHI, W, ACC, JERK, XI, REST, TAU, BIAS, ZERO, RHS, QDD, SCRATCH, SIN, COS = range(14)
WORK_ROWS = 14
# the n × n matrices: the law's M(q), the plant's M, a Cholesky factor, then the
# sines and cosines of the angle differences (model.arm_dynamics.trig_into)
LAW_M, PLANT_M, FACTOR, PAIRS = 0, 1, 2, 3
MATRICES = 5


@leaf_jit
def trig_tables(work, mats):  # pragma: no cover - compiled
    """The views ``(sc, pairs)`` of :func:`~flexjoint.model.arm_dynamics.trig_into`
    inside a workspace's rows ``SIN, COS`` and matrices ``PAIRS, PAIRS + 1``."""
    return work[SIN : COS + 1], mats[PAIRS : PAIRS + 2]


@leaf_jit
def fill_trig(q, work, mats):  # pragma: no cover - compiled
    """The workspace's trigonometric tables at joint angles ``q`` (rad)."""
    sc, pairs = trig_tables(work, mats)
    absolute_into(q, work[PHI])
    trig_into(work[PHI], sc, pairs)


@jit
def workspace(n, states):  # pragma: no cover - compiled
    """Buffers of one run: work rows, the n × n matrices, the inputs w, the outputs v
    and the four RK stages."""
    return (
        np.zeros((WORK_ROWS, n)),
        np.zeros((MATRICES, n, n)),
        np.zeros(INPUTS * n),
        np.zeros(4 * n),
        np.zeros((5, states)),
    )


@leaf_jit
def any_nonzero(a):  # pragma: no cover - compiled
    """Whether an entry of ``a`` is not 0 (a loop: ``np.any(a != 0)`` allocates per call)."""
    for i in range(a.shape[0]):  # noqa: SIM110 - a generator is not compiled by numba here
        if a[i] != 0.0:
            return True
    return False


@leaf_jit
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


@jit
def flat_law(ctrl):  # pragma: no cover - compiled
    """``ctrl`` (:class:`~flexjoint.control.arm_kernel_records.ArmLawParts`) as a flat
    tuple: numba's parallel loops take no nested records; :func:`law_of` rebuilds it."""
    A, B, C, D = ctrl.A, ctrl.B, ctrl.C, ctrl.D
    return (A.start, A.column, A.value, B.start, B.column, B.value, C.start, C.column,
            C.value, D.start, D.column, D.value, ctrl.chain_states, ctrl.law,
            ctrl.gravity_scale, ctrl.sliding, ctrl.decoupling)  # fmt: skip


@jit
def law_of(f):  # pragma: no cover - compiled
    """The :class:`~flexjoint.control.arm_kernel_records.ArmLawParts` of
    :func:`flat_law`'s tuple."""
    return ArmLawParts(SparseRows(f[0], f[1], f[2]), SparseRows(f[3], f[4], f[5]),
                       SparseRows(f[6], f[7], f[8]), SparseRows(f[9], f[10], f[11]),
                       f[12], f[13], f[14], f[15], f[16])  # fmt: skip


@leaf_jit
def row_dot(P, r, x, total):  # pragma: no cover - compiled
    """``total + P[r] x`` for :class:`~flexjoint.control.arm_kernel_records.SparseRows`
    ``P``, summed in column order as a dense loop would."""
    for e in range(P.start[r], P.start[r + 1]):
        total += P.value[e] * x[P.column[e]]
    return total


@leaf_jit
def affine(P, x, Q, u, out, offset):  # pragma: no cover - compiled
    """``out[offset:offset + rows] = P x + Q u`` for sparse rows ``P``, ``Q``."""
    for r in range(P.start.shape[0] - 1):
        out[offset + r] = row_dot(Q, r, u, row_dot(P, r, x, 0.0))


@leaf_jit
def arm_torque(xc, q, theta, col, ctrl, conv, ref, ff, limit, ws, ready):  # pragma: no cover
    """Torques (limited) of the controller's law into ``work[TAU]`` and before the limit
    into ``work[BIAS]`` (the plant's row: free while the law runs), with ``w`` filled.

    ``ready``: the workspace's trigonometric tables (:func:`fill_trig`) already hold
    ``q``'s; else the law fills them where it reads them.

    ``ctrl`` is an :class:`~flexjoint.control.arm_kernel_records.ArmLawParts`: law 0 is
    ``τ = v0 + ff``, law 1 the converter, law 2 the converter on Kalman derivatives, law
    3 the converter with each joint's sliding term (:mod:`flexjoint.control.arm_base`);
    ``g̃`` is filled when ``gravity_scale`` is not all zero, ``a`` and ``j`` under law 2.
    ``conv`` is the nominal :class:`~flexjoint.control.arm_kernel_records.ArmPlant`."""
    C, D, cs, law, scale = ctrl.C, ctrl.D, ctrl.chain_states, ctrl.law, ctrl.gravity_scale
    H, G, Ic, g, K, I = conv  # noqa: E741 - the model's symbol
    Dd = ctrl.decoupling
    work, mats, w, v = ws[0], ws[1], ws[2], ws[3]
    sc, pairs = trig_tables(work, mats)
    n = q.shape[0]
    gravity = any_nonzero(scale)
    if not ready and (gravity or law != 0):
        fill_trig(q, work, mats)
    for i in range(n):
        w[INPUTS * i] = q[i]
        w[INPUTS * i + 1] = theta[i]
        w[INPUTS * i + 2] = 0.0
        for d in range(5):
            w[INPUTS * i + 3 + d] = ref[i, d, col]
    if gravity:
        inverse_dynamics_into(sc, pairs, work[ZERO], work[ZERO], H, G, Ic, g, work[SCRATCH])
        for i in range(n):
            w[INPUTS * i + FEATURE] = work[SCRATCH, i] * scale[i]
    if law == 2:
        link_features_into(xc, q, theta, cs, H, G, Ic, g, K, work, mats, w)
    affine(C, xc, D, w, v, 0)
    if law == 0:
        for i in range(n):
            work[BIAS, i] = v[4 * i] + ff[i, col]  # the demand, for a digital loop's limits
            tau = min(max(work[BIAS, i], -limit), limit)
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
    absolute_into(work[SCRATCH], work[W])
    absolute_into(work[REST], work[ACC])
    absolute_into(work[RHS], work[JERK])
    M = mats[LAW_M]
    if law != 2:  # law 2: link_features_into left M(q) there
        mass_matrix_into(pairs, H, Ic, M)
    jerk_terms_into(sc, pairs, work[W], work[ACC], work[JERK], H, G, g, work[XI])
    for i in range(n):
        work[REST, i] = v[4 * i + 2] - ref[i, 2, col]  # ë estimate
    for i in range(n):
        total = work[XI, i] + K[i] * (ref[i, 2, col] + work[REST, i])
        for m in range(n):
            total += M[i, m] * (v[4 * m] + ref[m, 4, col] - Dd[m] * work[REST, m])
        tau = I[i] * total / K[i] - K[i] * (q[i] - theta[i])
        work[BIAS, i] = tau  # the demand, for a digital loop's limits
        tau = min(max(tau, -limit), limit)
        work[TAU, i] = tau
        w[INPUTS * i + 2] = tau


@leaf_jit
def link_features_into(xc, q, theta, cs, H, G, Ic, g, K, work, mats, w):  # pragma: no cover
    """``a = M⁻¹(K(θ − q) − g(q))`` and its rate ``j`` along the Kalman chains' velocity
    estimates into the inputs ``w`` (:data:`flexjoint.control.arm_base.ARM_FEATURES`); the
    workspace's trigonometric tables hold ``q``'s."""
    n = q.shape[0]
    M = mats[LAW_M]
    sc, pairs = trig_tables(work, mats)
    mass_matrix_into(pairs, H, Ic, M)
    inverse_dynamics_into(sc, pairs, work[ZERO], work[ZERO], H, G, Ic, g, work[SCRATCH])
    for i in range(n):
        work[RHS, i] = K[i] * (theta[i] - q[i]) - work[SCRATCH, i]
    cholesky_solve(M, work[RHS], mats[FACTOR], work[ACC])
    for i in range(n):
        w[INPUTS * i + ACCELERATION] = work[ACC, i]
        work[SCRATCH, i] = xc[cs * i + Q_DOT]
    absolute_into(work[SCRATCH], work[W])
    absolute_into(work[ACC], work[JERK])
    static_rate_into(sc, pairs, work[W], work[JERK], H, G, g, work[REST])
    for i in range(n):
        work[RHS, i] = K[i] * (xc[cs * i + THETA_DOT] - xc[cs * i + Q_DOT]) - work[REST, i]
    cholesky_solve(M, work[RHS], mats[FACTOR], work[QDD])
    for i in range(n):
        w[INPUTS * i + JERK_IN] = work[QDD, i]
