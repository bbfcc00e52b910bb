"""Compiled batch RK4: many true plants under one continuous controller design.

The single-run kernel's scheme (:mod:`flexjoint.sim.kernel`: classical RK4,
the same plant source and torque law) with the runs laid side by side: runs
go in blocks of :data:`LANES`, each block's states as ``(state, lane)`` so
the controller's shared matrix product vectorises across the lanes, and the
blocks are spread over the threads (``numba.prange``). Only the RK4 nodes
are recorded (every ``record_every``-th), which is all a Monte Carlo needs.
A lane that diverges is marked and frozen; the others go on.
"""

from __future__ import annotations

import numba
import numpy as np

from ..control.laws import torque_law
from ..model.plant import plant_accelerations
from .integrator import STATUS_OK, rk4_update, saturate, stage, state_status

LANES = 8
_FAST = {"contract", "arcp", "nsz"}
"""Fused multiply-adds and reciprocals; no 'nnan'/'ninf': the divergence check reads NaN."""
_plant = numba.njit(cache=True, inline="always", error_model="numpy")(plant_accelerations)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _derivative(law, x, j, out, work, acc, tau, runs, tables, ctrl):  # pragma: no cover
    """Closed-loop derivatives of the lanes' states ``x`` (n, L) at half-step row ``j``
    (``tables``: :class:`~flexjoint.sim.common.BatchTables`; ``ctrl``:
    :class:`~flexjoint.sim.common.KernelController`)."""
    plants, visc, dist, ref = tables.plants, tables.visc, tables.dist, tables.ref
    drive, out_drive = tables.drive, tables.out_drive
    blockT, n_ctrl, n_meas, b_tau = ctrl.blockT, ctrl.n_ctrl, ctrl.n_meas, ctrl.b_tau
    law_params, tau_limit, n_feat = ctrl.law_params, ctrl.tau_limit, ctrl.n_feat
    lanes = LANES  # a constant trip count: the lane loops vectorise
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
    for r in range(rows):
        for k in range(lanes):
            acc[r, k] = 0.0
    for c in range(n_cols):
        for r in range(rows):
            w = blockT[c, r]
            for k in range(lanes):
                acc[r, k] += w * work[c, k]
    for k in range(lanes):
        t = torque_law(
            law,
            acc[n_ctrl, k] + out_drive[j, 0],
            acc[n_ctrl + 1, k] + out_drive[j, 1],
            acc[n_ctrl + 2, k] + out_drive[j, 2],
            acc[n_ctrl + 3, k] + out_drive[j, 3],
            x[0, k],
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
        tau[k] = saturate(t, tau_limit)
    for r in range(n_ctrl):
        for k in range(lanes):
            out[4 + r, k] = acc[r, k] + drive[j, r] + b_tau[r] * tau[k]
    for k in range(lanes):
        run = runs[k]
        d = run if dist.shape[0] > 1 else 0
        eps_link = dist[d, 0, j] + visc[run, 0, 0] * x[2, k] + visc[run, 0, 1] * x[3, k]
        eps_motor = dist[d, 1, j] + visc[run, 1, 0] * x[2, k] + visc[run, 1, 1] * x[3, k]
        p = plants[run]
        q_ddot, theta_ddot = _plant(
            x[0, k], x[1, k], tau[k], eps_link, eps_motor, p[0], p[1], p[2], p[3]
        )
        out[0, k] = x[2, k]
        out[1, k] = x[3, k]
        out[2, k] = q_ddot
        out[3, k] = theta_ddot


@numba.njit(cache=True, inline="always", error_model="numpy")
def _block(law, first, last, X0, grid, tables, ctrl, Q, TH, TAU, status, valid):  # pragma: no cover
    """Integrate runs ``first:last`` (at most LANES) and record their nodes
    (``grid``: :class:`~flexjoint.sim.common.BatchGrid`)."""
    h, n_steps, every, bound = grid.step, grid.n_steps, grid.every, grid.bound
    lanes = last - first  # the runs of this block; lanes beyond repeat the last run
    n = X0.shape[1]
    rows = ctrl.blockT.shape[1]
    x = np.empty((n, LANES))
    tmp = np.empty((n, LANES))
    k1 = np.empty((n, LANES))
    k2 = np.empty((n, LANES))
    k3 = np.empty((n, LANES))
    k4 = np.empty((n, LANES))
    work = np.empty((ctrl.n_ctrl + ctrl.n_meas + ctrl.n_feat, LANES))
    acc = np.empty((rows, LANES))
    tau = np.empty(LANES)
    runs = np.empty(LANES, dtype=np.int64)
    alive = np.ones(LANES, dtype=np.bool_)
    for k in range(LANES):
        runs[k] = min(first + k, last - 1)
        for i in range(n):
            x[i, k] = X0[runs[k], i]
    for k in range(lanes):
        status[first + k] = STATUS_OK
    _derivative(law, x, 0, k1, work, acc, tau, runs, tables, ctrl)
    for k in range(lanes):
        Q[first + k, 0] = x[0, k]
        TH[first + k, 0] = x[1, k]
        TAU[first + k, 0] = tau[k]
    record = 1
    half = 0.5 * h
    # flat views of the (state, lane) arrays: the RK4 stages and update run over them
    size = n * LANES
    xf, tf = x.reshape(size), tmp.reshape(size)
    k1f, k2f, k3f, k4f = k1.reshape(size), k2.reshape(size), k3.reshape(size), k4.reshape(size)
    for step in range(n_steps):
        j = 2 * step
        stage(xf, k1f, half, tf, size)
        _derivative(law, tmp, j + 1, k2, work, acc, tau, runs, tables, ctrl)
        stage(xf, k2f, half, tf, size)
        _derivative(law, tmp, j + 1, k3, work, acc, tau, runs, tables, ctrl)
        stage(xf, k3f, h, tf, size)
        _derivative(law, tmp, j + 2, k4, work, acc, tau, runs, tables, ctrl)
        rk4_update(xf, k1f, k2f, k3f, k4f, h, xf, size)
        for k in range(LANES):
            if not alive[k]:
                continue
            code = state_status(x[:, k], bound)
            if code != STATUS_OK:
                alive[k] = False
                if k < lanes:
                    status[first + k] = code
                    valid[first + k] = record
                for i in range(n):  # frozen at rest: no inf/NaN in the other lanes' work
                    x[i, k] = 0.0
        _derivative(law, x, j + 2, k1, work, acc, tau, runs, tables, ctrl)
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
def _batch(law, X0, grid, tables, ctrl):  # pragma: no cover - compiled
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
        _block(law, first, last, X0, grid, tables, ctrl, Q, TH, TAU, status, valid)
    return Q, TH, TAU, status, valid


# one compiled kernel per torque law, as in flexjoint.sim.kernel
@numba.njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def batch_linear(X0, grid, tables, ctrl):  # pragma: no cover - compiled
    """:func:`_batch` for :attr:`TorqueLaw.LINEAR`."""
    return _batch(0, X0, grid, tables, ctrl)


@numba.njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def batch_converter(X0, grid, tables, ctrl):  # pragma: no cover - compiled
    """:func:`_batch` for :attr:`TorqueLaw.CONVERTER`."""
    return _batch(1, X0, grid, tables, ctrl)


@numba.njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def batch_sliding(X0, grid, tables, ctrl):  # pragma: no cover - compiled
    """:func:`_batch` for :attr:`TorqueLaw.SLIDING`."""
    return _batch(2, X0, grid, tables, ctrl)


@numba.njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def batch_oracle(X0, grid, tables, ctrl):  # pragma: no cover - compiled
    """:func:`_batch` for :attr:`TorqueLaw.ORACLE`."""
    return _batch(3, X0, grid, tables, ctrl)


BATCH_KERNELS = (batch_linear, batch_converter, batch_sliding, batch_oracle)
"""The batch kernel of each :class:`~flexjoint.control.laws.TorqueLaw`, by value."""
