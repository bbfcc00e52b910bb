"""Compiled batch exponential RK: many true plants under one continuous controller.

The single-run kernel's scheme (:mod:`flexjoint.sim.kernel`: the same
exponential Runge–Kutta method, plant source and torque law) with the runs
laid side by side: runs go in blocks of :data:`LANES`, each block's states as
``(state, lane)`` so the products vectorise across the lanes, and the blocks
are spread over the threads (``numba.prange``). Each run's coefficients
depend on its motor inertia through ``s = 1/I``; a block evaluates them from
their Chebyshev expansion in ``s`` (:func:`flexjoint.sim.exponential.batch_split`).
Only the nodes are recorded (every ``record_every``-th), which is all a Monte
Carlo needs. A lane that diverges is marked and frozen; the others go on.
"""

from __future__ import annotations

import numba
import numpy as np

from ..control.law_kernel import torque_law
from ..model.plant import plant_accelerations
from .integrator import (
    STAGE_FULL_STEP,
    STAGE_ROW,
    STAGE_TERM_ROW,
    STAGE_TERMS_FROM,
    STATUS_OK,
    driven,
    saturate,
    series_sum,
    state_status,
)

LANES = 8
"""Runs side by side in a block (:func:`_product` is written for eight)."""
_FAST = {"contract", "arcp", "nsz"}
"""Fused multiply-adds and reciprocals; no 'nnan'/'ninf': the divergence check reads NaN."""
_plant = numba.njit(cache=True, inline="always", error_model="numpy")(plant_accelerations)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _weights(law, x, j, W, row, work, acc, tau, runs, C, tables, ctrl, split):  # pragma: no cover
    """The remainder's weights ``W[row]`` (m, L) of the lanes' states ``x`` (n, L) at half-step
    row ``j``, and their torques ``tau`` (``C``: the lanes' coefficients, rows as in
    :class:`~flexjoint.sim.batch.BatchSplit`)."""
    plants, visc, dist, ref = tables.plants, tables.visc, tables.dist, tables.ref
    coulomb, motor = tables.coulomb, ctrl.motor
    out_drive = tables.out_drive
    blockT, n_ctrl, n_meas = ctrl.blockT, ctrl.n_ctrl, ctrl.n_meas
    law_params, tau_limit, n_feat = ctrl.law_params, ctrl.tau_limit, ctrl.n_feat
    lanes = LANES  # a constant trip count: the lane loops vectorise
    n = x.shape[0]
    n_cols = n_ctrl + n_meas + n_feat
    rows = blockT.shape[1]
    for c in range(n_ctrl):
        for k in range(lanes):
            work[c, k] = x[4 + c, k]
    for i in range(n_meas):
        for k in range(lanes):
            work[n_ctrl + i, k] = x[i, k]
    if n_feat > 0:
        for k in range(lanes):
            work[n_ctrl + n_meas, k] = np.sin(x[0, k])
    for r in range(n_ctrl, rows):
        for k in range(lanes):
            acc[r, k] = 0.0
    for c in range(n_cols):
        for r in range(n_ctrl, rows):
            a = blockT[c, r]
            for k in range(lanes):
                acc[r, k] += a * work[c, k]
    l3 = split.l3_row
    # one pass per lane: the law, the plant and sin q read the same q, so the
    # compiler evaluates sin q and cos q once per lane rather than once per use
    for k in range(lanes):
        q = x[0, k]
        t = torque_law(
            law,
            acc[n_ctrl, k] + out_drive[j, 0],
            acc[n_ctrl + 1, k] + out_drive[j, 1],
            acc[n_ctrl + 2, k] + out_drive[j, 2],
            acc[n_ctrl + 3, k] + out_drive[j, 3],
            q,
            x[1, k],
            x[2, k],
            x[3, k],
            ref[j, 0],
            ref[j, 1],
            ref[j, 2],
            ref[j, 3],
            ref[j, 4],
            law_params,
        )
        t = driven(saturate(t, tau_limit), x[3, k], motor)
        tau[k] = t
        run = runs[k]
        d = run if dist.shape[0] > 1 else 0
        eps_link = dist[d, 0, j] + visc[run, 0, 0] * x[2, k] + visc[run, 0, 1] * x[3, k]
        eps_motor = dist[d, 1, j] + visc[run, 1, 0] * x[2, k] + visc[run, 1, 1] * x[3, k]
        if coulomb[run, 2] != 0.0:  # indexed, not sliced: see _torque of the single run
            eps_link += coulomb[run, 0] * np.tanh(x[2, k] * coulomb[run, 2])
        if coulomb[run, 3] != 0.0:
            eps_motor += coulomb[run, 1] * np.tanh(x[3, k] * coulomb[run, 3])
        p = plants[run]
        q_ddot, theta_ddot = _plant(q, x[1, k], t, eps_link, eps_motor, p[0], p[1], p[2], p[3])
        W[row, 0, k] = q_ddot
        W[row, 1, k] = theta_ddot
        W[row, 7, k] = t
        W[row, 8, k] = np.sin(q) - split.cos_q0 * q
    for c in range(n):
        a2 = split.L2[c]
        for k in range(lanes):
            W[row, 0, k] -= a2 * x[c, k]
            W[row, 1, k] -= C[l3 + c, k] * x[c, k]
    for i in range(5):  # the weights' fixed layout, flexjoint.sim.exponential.WEIGHTS
        value = ref[j, i]
        for k in range(lanes):
            W[row, 2 + i, k] = value
    for c in range(n):
        g = split.gradient[c]
        for k in range(lanes):
            W[row, 7, k] -= g * x[c, k]


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def _product(C, offset, V, row, columns, out, n):  # pragma: no cover - compiled
    """``out[r, k] += Σ_c C[offset + c·n + r, k] · V[row, c, k]`` over ``c`` in ``columns``:
    each lane's own matrix. Eight named accumulators (one per lane) measured 1.5
    times faster than the plain triple loop."""
    for r in range(n):
        a0, a1, a2, a3 = out[r, 0], out[r, 1], out[r, 2], out[r, 3]
        a4, a5, a6, a7 = out[r, 4], out[r, 5], out[r, 6], out[r, 7]
        for i in range(columns.shape[0]):
            c = columns[i]
            p = offset + c * n + r
            a0 += C[p, 0] * V[row, c, 0]
            a1 += C[p, 1] * V[row, c, 1]
            a2 += C[p, 2] * V[row, c, 2]
            a3 += C[p, 3] * V[row, c, 3]
            a4 += C[p, 4] * V[row, c, 4]
            a5 += C[p, 5] * V[row, c, 5]
            a6 += C[p, 6] * V[row, c, 6]
            a7 += C[p, 7] * V[row, c, 7]
        out[r, 0], out[r, 1], out[r, 2], out[r, 3] = a0, a1, a2, a3
        out[r, 4], out[r, 5], out[r, 6], out[r, 7] = a4, a5, a6, a7


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def _copy(src, dst, n):  # pragma: no cover - compiled
    for r in range(n):
        for k in range(LANES):
            dst[r, k] = src[r, k]


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def _lane_coefficients(first, last, split, C):  # pragma: no cover - compiled
    """``C[:, k]``: the coefficients at run ``first + k``'s ``s``."""
    column = np.empty(C.shape[0])
    for k in range(LANES):
        series_sum(
            split.cheb,
            split.unscale,
            split.s[min(first + k, last - 1)],
            split.s_low,
            split.s_high,
            column,
        )
        for p in range(C.shape[0]):
            C[p, k] = column[p]


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def _block(  # pragma: no cover - compiled
    law, first, last, X0, grid, tables, ctrl, split, Q, TH, TAU, status, valid
):
    """Integrate runs ``first:last`` (at most LANES) and record their nodes
    (``grid``: :class:`~flexjoint.sim.common.BatchGrid`)."""
    n_steps, every, bound = grid.n_steps, grid.every, grid.bound
    lanes = last - first  # the runs of this block; lanes beyond repeat the last run
    n = X0.shape[1]
    m = split.m
    nn = n * n
    node = np.int64(0)  # not a literal 0: each literal argument compiles its own callee
    e_h, e_2, mr = node, nn, 2 * nn  # offsets of e^{hL}ᵀ, e^{hL/2}ᵀ and the 11 (h·a·R)ᵀ
    mrs = m * n
    C = np.empty((split.cheb.shape[1], LANES))
    states = np.arange(n)
    active = split.active
    _lane_coefficients(first, last, split, C)
    x = np.empty((n, LANES))
    u = np.empty((n, LANES))
    ehx = np.empty((n, LANES))
    e2x = np.empty((n, LANES))
    # W rows: w1 (the node), w2, w3, w4, w5 (the stages at c = ½, ½, 1, ½), w2 + w3
    W = np.empty((6, m, LANES))
    X = np.empty((1, n, LANES))  # the state as a stack of one, for _product
    work = np.empty((ctrl.n_ctrl + ctrl.n_meas + ctrl.n_feat, LANES))
    acc = np.empty((ctrl.blockT.shape[1], LANES))
    tau = np.empty(LANES)
    runs = np.empty(LANES, dtype=np.int64)
    alive = np.ones(LANES, dtype=np.bool_)
    for k in range(LANES):
        runs[k] = min(first + k, last - 1)
        for i in range(n):
            x[i, k] = X0[runs[k], i]
    for k in range(lanes):
        status[first + k] = STATUS_OK
    _weights(law, x, node, W, node, work, acc, tau, runs, C, tables, ctrl, split)
    for k in range(lanes):
        Q[first + k, 0] = x[0, k]
        TH[first + k, 0] = x[1, k]
        TAU[first + k, 0] = tau[k]
    record = 1
    for step in range(n_steps):
        j = 2 * step
        for r in range(n):
            for k in range(LANES):
                ehx[r, k] = 0.0
                e2x[r, k] = 0.0
                X[0, r, k] = x[r, k]
        _product(C, e_h, X, node, states, ehx, n)
        _product(C, e_2, X, node, states, e2x, n)
        # the stages and then the new node, through one inlined weights evaluation
        # (as in the single-run kernel: five copies made the compile far longer)
        for e in range(5):
            _copy(ehx if STAGE_FULL_STEP[e] else e2x, u, n)
            for t in range(STAGE_TERMS_FROM[e], STAGE_TERMS_FROM[e + 1]):
                _product(C, mr + t * mrs, W, STAGE_TERM_ROW[t], active, u, n)
            if e == 4:  # the new node
                for k in range(LANES):
                    if not alive[k]:
                        continue
                    code = state_status(u[:, k], bound)
                    if code != STATUS_OK:
                        alive[k] = False
                        if k < lanes:
                            status[first + k] = code
                            valid[first + k] = record
                        for i in range(n):  # frozen at rest: no inf/NaN in the other lanes
                            u[i, k] = 0.0
                _copy(u, x, n)
            row, half_steps = STAGE_ROW[e], 1 + STAGE_FULL_STEP[e]
            _weights(law, u, j + half_steps, W, row, work, acc, tau, runs, C, tables, ctrl, split)
            if e == 1:
                for c in range(m):
                    for k in range(LANES):
                        W[5, c, k] = W[1, c, k] + W[2, c, k]
        if (step + 1) % every == 0:
            for k in range(lanes):
                Q[first + k, record] = x[0, k]
                TH[first + k, record] = x[1, k]
                TAU[first + k, record] = tau[k]
            record += 1
    for k in range(lanes):
        if alive[k]:
            valid[first + k] = record


@numba.njit(cache=True, inline="always", error_model="numpy")
def _batch(law, X0, grid, tables, ctrl, split):  # pragma: no cover - compiled
    """All runs of ``X0`` (N, n); returns ``(Q, TH, TAU, status, n_valid)``."""
    runs = X0.shape[0]
    n_steps, every = grid[1], grid[2]
    n_rec = n_steps // every + 1
    Q = np.zeros((runs, n_rec))
    TH = np.zeros((runs, n_rec))
    TAU = np.zeros((runs, n_rec))
    status = np.zeros(runs, dtype=np.int64)
    valid = np.zeros(runs, dtype=np.int64)
    blocks = (runs + LANES - 1) // LANES
    for b in numba.prange(blocks):
        first = b * LANES
        last = min(runs, first + LANES)
        _block(law, first, last, X0, grid, tables, ctrl, split, Q, TH, TAU, status, valid)
    return Q, TH, TAU, status, valid


# one compiled kernel per torque law, as in flexjoint.sim.kernel
@numba.njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def batch_linear(X0, grid, tables, ctrl, split):  # pragma: no cover - compiled
    """:func:`_batch` for :attr:`TorqueLaw.LINEAR`."""
    return _batch(0, X0, grid, tables, ctrl, split)


@numba.njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def batch_converter(X0, grid, tables, ctrl, split):  # pragma: no cover - compiled
    """:func:`_batch` for :attr:`TorqueLaw.CONVERTER`."""
    return _batch(1, X0, grid, tables, ctrl, split)


@numba.njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def batch_sliding(X0, grid, tables, ctrl, split):  # pragma: no cover - compiled
    """:func:`_batch` for :attr:`TorqueLaw.SLIDING`."""
    return _batch(2, X0, grid, tables, ctrl, split)


@numba.njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def batch_oracle(X0, grid, tables, ctrl, split):  # pragma: no cover - compiled
    """:func:`_batch` for :attr:`TorqueLaw.ORACLE`."""
    return _batch(3, X0, grid, tables, ctrl, split)


@numba.njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def batch_estimated(X0, grid, tables, ctrl, split):  # pragma: no cover - compiled
    """:func:`_batch` for :attr:`TorqueLaw.ESTIMATED`."""
    return _batch(4, X0, grid, tables, ctrl, split)


BATCH_KERNELS = (batch_linear, batch_converter, batch_sliding, batch_oracle, batch_estimated)
"""The batch kernel of each :class:`~flexjoint.control.laws.TorqueLaw`, by value."""
