"""Compiled sampled-data loop of a single link for many plants: runs in lanes.

:func:`~flexjoint.sim.sampled_kernel.run_sampled` for :data:`LANES` plants at once
in one thread: every state has a lane axis last, the controller advances all lanes
in one call (:func:`~flexjoint.control.digital_lanes.digital_step_lanes`) and each RK4
stage evaluates every lane's plant before the next stage. Each lane performs a
single run's operations in its order, so a batch row equals the single run bit for
bit; what the lanes buy is that independent runs fill the vector units and the
pipeline, where one run waits on each dependent addition and sine. Only the
recorded samples are stored.
"""

from __future__ import annotations

import numba
import numpy as np

from ..control.digital_lanes import LANE_ROWS, LANES, digital_step_lanes
from ..control.digital_layout import HELD_THETA, MEMORY_SIZE
from ..model.sine import REDUCED, reduced_sine
from .integrator import (
    PLANT_STATES,
    STATUS_BOUND,
    STATUS_NONFINITE,
    STATUS_OK,
    coulomb_link,
    coulomb_motor,
    saturate,
)
from .kernel import _plant
from .sampled_kernel import _reading


@numba.njit(cache=True, error_model="numpy")
def run_sampled_lanes(
    x0, grid, models, sensor, lag, controller, every, first, records
):  # pragma: no cover - compiled
    """Runs ``first`` to ``first + LANES − 1`` (those that exist) of a batch.

    Arguments as :func:`run_sampled_lane_batch`'s; ``records`` is ``(Q, TH, TAU,
    status, valid)``, written for these runs only. A lane past the
    last run repeats the last run's plant and is not recorded.
    """
    plants, visc, coulomb, dist = models
    Q, TH, TAU, status, valid = records
    runs = plants.shape[0]
    W = LANES
    live = min(LANES, runs - first)  # lanes past it repeat the last run, unrecorded
    n_samples, n_sub, h, bound = grid
    bias, noise, kind, corrupt, quantum = sensor
    tau0, factors, motor = lag
    driven = motor[0] != 0.0
    Ts = n_sub * h
    smoothing = Ts / (motor[3] + Ts)
    block, xi0, scratch0, tables, law, law_params, limits, memory0 = controller
    delay = limits[3] > 0.0
    n = xi0.shape[0]
    xi = np.empty((n, W))
    scratch = np.empty((n, W))
    memory = np.empty((MEMORY_SIZE, W))
    for w in range(W):
        for r in range(n):
            xi[r, w] = xi0[r]
            scratch[r, w] = scratch0[r]
        for r in range(MEMORY_SIZE):
            memory[r, w] = memory0[r]
    lanes = np.zeros((LANE_ROWS, W))
    x = np.empty((PLANT_STATES, W))
    tmp = np.empty((PLANT_STATES, W))
    k1 = np.empty((PLANT_STATES, W))
    k2 = np.empty((PLANT_STATES, W))
    k3 = np.empty((PLANT_STATES, W))
    k4 = np.empty((PLANT_STATES, W))
    run_of = np.empty(W, dtype=np.uint64)  # unsigned: indexing skips the negative test
    d_of = np.empty(W, dtype=np.uint64)
    lane_plants = np.empty((8, W))
    sines = np.empty(W)
    friction = False
    for w in range(W):
        r = first + min(w, live - 1)
        run_of[w] = r
        d_of[w] = r if dist.shape[0] > 1 else 0
        for i in range(PLANT_STATES):
            x[i, w] = x0[i]
            lane_plants[i, w] = plants[r, i]
            lane_plants[4 + i, w] = visc[r, i // 2, i % 2]
        friction = friction or coulomb[r, 2] != 0.0 or coulomb[r, 3] != 0.0
    lane_coulomb = np.empty((W if friction else 0, 4))  # no rows: the stages skip friction
    for w in range(lane_coulomb.shape[0]):
        for i in range(4):
            lane_coulomb[w, i] = coulomb[run_of[w], i]
    q_read, th_read, command = np.empty(W), np.empty(W), np.empty(W)
    acting, held, gap = np.zeros(W), np.empty(W), np.empty(W)
    tau_m = np.full(W, tau0)
    omega, theta_before = np.zeros(W), np.zeros(W)
    alive = np.zeros(W, dtype=np.bool_)
    alive[:live] = True
    left = live
    for k in range(n_samples + 1):
        for w in range(W):
            q_read[w] = _reading(x[0, w], bias[0], noise[k, 0], quantum, kind[k, 0],
                                 corrupt[k, 0])  # fmt: skip
            th_read[w] = _reading(x[1, w], bias[1], noise[k, 1], quantum, kind[k, 1],
                                  corrupt[k, 1])  # fmt: skip
        digital_step_lanes(q_read, th_read, k, block, xi, scratch, tables, law, law_params,
                           limits, memory, lanes, command)  # fmt: skip
        for w in range(W):
            if not delay:
                acting[w] = command[w]
            held[w] = acting[w]
            if driven:  # the drive's voltage from the readings' filtered difference
                if k > 0:
                    omega[w] += smoothing * ((memory[HELD_THETA, w] - theta_before[w]) / Ts
                                             - omega[w])  # fmt: skip
                held[w] = saturate(acting[w] + motor[1] * omega[w], motor[2])
                theta_before[w] = memory[HELD_THETA, w]
            gap[w] = tau_m[w] - held[w]
        if k % every == 0:
            row = k // every
            for w in range(W):
                if alive[w]:
                    tau = held[w] + gap[w] * factors[0]
                    if driven:
                        tau -= motor[1] * x[3, w]
                    Q[run_of[w], row] = x[0, w]
                    TH[run_of[w], row] = x[1, w]
                    TAU[run_of[w], row] = tau
        if k == n_samples:
            break
        base = 2 * n_sub * k
        for sub in range(n_sub):
            j = 2 * sub
            _rates(x, held, gap, factors[j], base + j, lane_plants, lane_coulomb, dist, d_of,
                   sines, k1)  # fmt: skip
            _stage(x, k1, 0.5 * h, tmp)
            _rates(tmp, held, gap, factors[j + 1], base + j + 1, lane_plants, lane_coulomb, dist,
                   d_of, sines, k2)  # fmt: skip
            _stage(x, k2, 0.5 * h, tmp)
            _rates(tmp, held, gap, factors[j + 1], base + j + 1, lane_plants, lane_coulomb, dist,
                   d_of, sines, k3)  # fmt: skip
            _stage(x, k3, h, tmp)
            _rates(tmp, held, gap, factors[j + 2], base + j + 2, lane_plants, lane_coulomb, dist,
                   d_of, sines, k4)  # fmt: skip
            for i in range(PLANT_STATES):
                for w in range(W):
                    x[i, w] += h / 6.0 * (k1[i, w] + 2.0 * (k2[i, w] + k3[i, w]) + k4[i, w])
        for w in range(W):
            tau_m[w] = held[w] + gap[w] * factors[2 * n_sub]
            if delay:
                acting[w] = command[w]
            if alive[w]:
                code = _status(x, w, bound)
                if code != STATUS_OK:
                    alive[w] = False
                    left -= 1
                    status[run_of[w]] = code
                    valid[run_of[w]] = k // every + 1
        if left == 0:
            return
    for w in range(W):
        if alive[w]:
            status[run_of[w]] = STATUS_OK
            valid[run_of[w]] = n_samples // every + 1


@numba.njit(cache=True, inline="always", error_model="numpy")
def _stage(x, k, scale, out):  # pragma: no cover - compiled
    """``out = x + scale · k`` per lane (RK4's stage point)."""
    for i in range(x.shape[0]):
        for w in range(x.shape[1]):
            out[i, w] = x[i, w] + scale * k[i, w]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _rates(x, held, gap, factor, j, lane_plants, coulomb, dist, d_of, sines, out):
    # pragma: no cover - compiled
    """Every lane's plant rate at torque ``held + gap · factor`` and table column ``j``,
    as :func:`~flexjoint.sim.kernel.plant_derivative` computes it (the model's
    :func:`~flexjoint.model.plant.plant_accelerations` with the sampled engines'
    :func:`~flexjoint.model.sine.sine`); ``lane_plants`` (8, W) holds each lane's ``mgL,
    I, J, K`` and viscous gains, ``sines`` (W,) is work space."""
    _lane_sines(x, sines)
    for w in range(x.shape[1]):
        q1, th1 = x[2, w], x[3, w]
        d = d_of[w]
        eps_link = dist[d, 0, j] + lane_plants[4, w] * q1 + lane_plants[5, w] * th1
        eps_motor = dist[d, 1, j] + lane_plants[6, w] * q1 + lane_plants[7, w] * th1
        if coulomb.shape[0] > 0:
            if coulomb[w, 2] != 0.0:
                eps_link += coulomb_link(coulomb[w], q1)
            if coulomb[w, 3] != 0.0:
                eps_motor += coulomb_motor(coulomb[w], th1)
        out[0, w] = q1
        out[1, w] = th1
        out[2, w], out[3, w] = _plant(x[0, w], x[1, w], held[w] + gap[w] * factor, eps_link,
                                      eps_motor, lane_plants[0, w], lane_plants[1, w],
                                      lane_plants[2, w], lane_plants[3, w], sines[w])  # fmt: skip


@numba.njit(cache=True, inline="always", error_model="numpy")
def _lane_sines(x, out):  # pragma: no cover - compiled
    """``out[w] = sine(x[0, w])`` for the :data:`LANES` lanes, in vector registers: the
    angles are read into a tuple before any store (the compiler cannot tell ``out``
    from ``x``, so a loop would keep the lanes apart); past
    :data:`~flexjoint.model.sine.REDUCED`, :func:`~flexjoint.model.sine.sine`'s
    ``numpy.sin``."""
    a = (x[0, 0], x[0, 1], x[0, 2], x[0, 3], x[0, 4], x[0, 5], x[0, 6], x[0, 7])
    s = (reduced_sine(a[0]), reduced_sine(a[1]), reduced_sine(a[2]), reduced_sine(a[3]),
         reduced_sine(a[4]), reduced_sine(a[5]), reduced_sine(a[6]),
         reduced_sine(a[7]))  # fmt: skip
    for w in range(LANES):
        out[w] = s[w]
    for w in range(LANES):  # apart: a call in the loop above would keep it scalar
        if not abs(a[w]) <= REDUCED:
            out[w] = np.sin(a[w])


@numba.njit(cache=True, inline="always", error_model="numpy")
def _status(x, w, bound):  # pragma: no cover - compiled
    """:func:`~flexjoint.sim.integrator.state_status` of lane ``w``."""
    code = STATUS_OK
    for i in range(PLANT_STATES):
        if not np.isfinite(x[i, w]):
            code = STATUS_NONFINITE
    for i in range(PLANT_STATES):
        if code == STATUS_OK and abs(x[i, w]) > bound:
            code = STATUS_BOUND
    return code


@numba.njit(cache=True, parallel=True, error_model="numpy")
def run_sampled_lane_batch(x0, grid, models, sensor, lag, controller, every):
    # pragma: no cover - compiled
    """:func:`~flexjoint.sim.sampled_kernel.run_sampled` for N plants, samples ``::every``
    recorded: :func:`run_sampled_lanes` over every group of :data:`LANES` runs, one
    thread per group.

    ``models = (plants (N, 4), visc (N, 2, 2), coulomb (N, 4), dist (1 or N, 2, M))``;
    the other arguments are :func:`run_sampled`'s, and every run starts from a copy of
    the controller's reset state. Returns ``(Q, TH, TAU, status, n_valid)`` with
    ``n_valid`` counted in recorded samples.
    """
    # numba's parallel loop takes arrays and scalars, not tuples: each is taken apart
    # here and built again inside it
    plants, visc, coulomb, dist = models
    bias, noise, kind, corrupt, quantum = sensor
    tau0, factors, motor = lag
    block, xi0, scratch0, tables, law, law_params, limits, memory0 = controller
    drive, out, ref = tables
    n_samples, n_sub, h, bound = grid
    runs = plants.shape[0]
    n_rec = n_samples // every + 1
    Q = np.zeros((runs, n_rec))
    TH = np.zeros((runs, n_rec))
    TAU = np.zeros((runs, n_rec))
    status = np.zeros(runs, dtype=np.int64)
    valid = np.zeros(runs, dtype=np.int64)
    groups = -(-runs // LANES)
    for g in numba.prange(groups):
        run_sampled_lanes(
            x0, (n_samples, n_sub, h, bound), (plants, visc, coulomb, dist),
            (bias, noise, kind, corrupt, quantum), (tau0, factors, motor),
            (block, xi0, scratch0, (drive, out, ref), law, law_params, limits, memory0),
            every, np.int64(g) * LANES, (Q, TH, TAU, status, valid),
        )  # fmt: skip
    return Q, TH, TAU, status, valid
