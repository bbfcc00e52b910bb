"""The compiled sample update of an arm's digital controller.

One source for every user: :meth:`ArmDigitalController.step
<flexjoint.control.arm_digital.ArmDigitalController.step>` calls it once per
sample, the sampled-data arm engine inside its loop, and the C export writes
the same operations in the same order. Per sample: readings that are not
finite or beyond the bound are replaced by the last good ones; the sampled
inputs ``s`` (per joint q, θ, the reference, ``g̃(q)``) give the continuous
state ``x = M ξ + S s``; the law (:func:`~flexjoint.control.arm_law_kernel.arm_torque`)
gives the demanded torques and the held features; each command is limited in rate
(per joint, to the last command ± rate limit · Ts), then in magnitude, as a single
link's; the state advances with the torque that acts until the next sample and,
under the applied-input anti-windup rule, with the input deficit the limits left.
"""

from __future__ import annotations

import numba
import numpy as np

from .._compiled import inline_leaf_jit
from ..model.arm_dynamics import inverse_dynamics_into
from .arm_base import ACCELERATION, JERK
from .arm_kernel_records import ArmDiscreteParts, SparseRows
from .arm_law_kernel import (
    BIAS,
    FACTOR,
    INPUTS,
    LAW_M,
    QDD,
    RHS,
    SCRATCH,
    TAU,
    ZERO,
    any_nonzero,
    arm_torque,
    cholesky_solve,
    fill_trig,
    row_dot,
    trig_tables,
)

SAMPLED_PER_JOINT = 8
"""``[q, θ, r0..r4, g̃]`` per joint: :data:`flexjoint.control.arm_digital.SAMPLED`."""
Q_HELD, THETA_HELD, COMMAND, DEFICIT, BAD_Q, BAD_THETA = range(6)
"""Rows of the held state: the last good q and θ, the command in flight, the input
deficit in flight (applied-input rule) and, in column 0, the replaced readings' counts."""
HELD_ROWS = 6
TORQUE_LIMIT, RATE_STEP, WINDUP = range(3)
"""Entries of ``limits``: N·m; N·m per sample (``inf``: none); 1 for the applied-input
anti-windup rule, else 0."""


@inline_leaf_jit
def arm_digital_step(
    q_in, theta_in, col, xi, held, disc, ctrl, conv, ref, ff, limits, delay, bound, ws, out
):  # pragma: no cover - compiled
    """Advance the controller by one sample; the acting torques (N·m) into ``out``.

    Parameters
    ----------
    q_in, theta_in : ndarray, shape (n,)
        Readings, rad.
    col : int
        Column of the tables ``ref`` (n, 5, ·) and ``ff`` (n, ·) for this sample.
    xi : ndarray
        Discrete state, updated in place.
    held : ndarray, shape (6, n)
        Rows :data:`Q_HELD` to :data:`BAD_THETA`.
    disc : ArmDiscreteParts
        The discretised linear part.
    ctrl, conv
        The law's arguments (:func:`~flexjoint.control.arm_law_kernel.arm_torque`).
    limits : ndarray, shape (3,)
        Entries :data:`TORQUE_LIMIT`, :data:`RATE_STEP`, :data:`WINDUP`.
    delay : bool
        The command of this sample acts from the next one.
    bound : float
        rad: a reading beyond it is corrupt.
    ws : tuple
        :func:`~flexjoint.control.arm_law_kernel.workspace` plus the sampled inputs
        (``8n``), the continuous state and the held inputs.
    """
    Phi, Gs, Gh, M, S = disc.Phi, disc.Gamma_s, disc.Gamma_h, disc.M, disc.S
    scale = ctrl.gravity_scale
    work, w = ws[0], ws[2]
    s, x, h = ws[5], ws[6], ws[7]
    n = q_in.shape[0]
    for i in range(n):
        if abs(q_in[i]) <= bound:  # False for NaN too
            held[Q_HELD, i] = q_in[i]
        else:
            held[BAD_Q, 0] += 1.0
        if abs(theta_in[i]) <= bound:
            held[THETA_HELD, i] = theta_in[i]
        else:
            held[BAD_THETA, 0] += 1.0
    q, theta = held[Q_HELD], held[THETA_HELD]
    gravity = any_nonzero(scale)
    if gravity:  # the law reads the same q: it reuses the table
        fill_trig(q, work, ws[1])
        sc, pairs = trig_tables(work, ws[1])
        inverse_dynamics_into(sc, pairs, work[ZERO], work[ZERO], conv.H, conv.G, conv.Ic,
                              conv.g, work[SCRATCH])  # fmt: skip
    for i in range(n):
        s[SAMPLED_PER_JOINT * i] = q[i]
        s[SAMPLED_PER_JOINT * i + 1] = theta[i]
        for d in range(5):
            s[SAMPLED_PER_JOINT * i + 2 + d] = ref[i, d, col]
        s[SAMPLED_PER_JOINT * i + 7] = work[SCRATCH, i] * scale[i] if gravity else 0.0
    for r in range(x.shape[0]):
        x[r] = row_dot(S, r, s, row_dot(M, r, xi, 0.0))
    limit, rate = limits[TORQUE_LIMIT], limits[RATE_STEP]
    arm_torque(x, q, theta, col, ctrl, conv, ref, ff, limit, ws, gravity)
    if rate < np.inf:  # the rate first, then the magnitude, as a single link's limiter
        for i in range(n):
            last = held[COMMAND, i]
            command = min(max(work[BIAS, i], last - rate), last + rate)
            work[TAU, i] = min(max(command, -limit), limit)
    windup = limits[WINDUP] != 0.0
    if windup:  # the converter's input deficit δu = (diag(I/K) M(q))⁻¹ (τ_demanded − τ)
        for i in range(n):
            work[RHS, i] = conv.K[i] / conv.I[i] * (work[BIAS, i] - work[TAU, i])
        cholesky_solve(ws[1][LAW_M], work[RHS], ws[1][FACTOR], work[QDD])
    for i in range(n):
        out[i] = held[COMMAND, i] if delay else work[TAU, i]
        h[i] = out[i]
        held[COMMAND, i] = work[TAU, i]
    if ctrl.law == 2:  # the Kalman law's held features: every a, then every j
        for i in range(n):
            h[n + i] = w[INPUTS * i + ACCELERATION]
            h[2 * n + i] = w[INPUTS * i + JERK]
    if windup:  # the deficit acting with the torque: this sample's, or the last one's
        first = h.shape[0] - n
        for i in range(n):
            h[first + i] = held[DEFICIT, i] if delay else work[QDD, i]
            held[DEFICIT, i] = work[QDD, i]
    for r in range(xi.shape[0]):
        x[r] = row_dot(Gh, r, h, row_dot(Gs, r, s, row_dot(Phi, r, xi, 0.0)))
    for r in range(xi.shape[0]):
        xi[r] = x[r]


@numba.njit(cache=True, error_model="numpy")
def flat_disc(disc):  # pragma: no cover - compiled
    """``disc`` (:class:`~flexjoint.control.arm_kernel_records.ArmDiscreteParts`) as a
    flat tuple, for numba's parallel loops; :func:`disc_of` rebuilds it."""
    return (disc.Phi.start, disc.Phi.column, disc.Phi.value, disc.Gamma_s.start,
            disc.Gamma_s.column, disc.Gamma_s.value, disc.Gamma_h.start, disc.Gamma_h.column,
            disc.Gamma_h.value, disc.M.start, disc.M.column, disc.M.value, disc.S.start,
            disc.S.column, disc.S.value)  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def disc_of(f):  # pragma: no cover - compiled
    """The :class:`~flexjoint.control.arm_kernel_records.ArmDiscreteParts` of
    :func:`flat_disc`'s tuple."""
    return ArmDiscreteParts(SparseRows(f[0], f[1], f[2]), SparseRows(f[3], f[4], f[5]),
                            SparseRows(f[6], f[7], f[8]), SparseRows(f[9], f[10], f[11]),
                            SparseRows(f[12], f[13], f[14]))  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def arm_start_state(E, z, S, s, inverse, xi):  # pragma: no cover - compiled
    """``ξ(0) = M⁻¹ (E z − S s)``: the discrete state at reset, summed as the C export's
    ``fj_reset`` sums it."""
    x = np.zeros(xi.shape[0])
    for r in range(xi.shape[0]):
        total = 0.0
        for c in range(z.shape[0]):
            total += E[r, c] * z[c]
        x[r] = total
    for r in range(xi.shape[0]):
        total = 0.0
        for c in range(s.shape[0]):
            total += S[r, c] * s[c]
        x[r] = x[r] - total
    for r in range(xi.shape[0]):
        total = 0.0
        for c in range(xi.shape[0]):
            total += inverse[r, c] * x[c]
        xi[r] = total
