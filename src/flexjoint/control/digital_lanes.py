"""The compiled sample update of a digital controller for several runs at once.

:func:`~flexjoint.control.digital_step.digital_step` for :data:`LANES` lanes: the same
controller on as many plants, its state and memory with a lane axis last. Each lane
performs :func:`digital_step`'s operations in its order, so every lane's numbers
equal a single run's bit for bit (tested); the lanes only let the runs' dependency
chains overlap, where one run's chain waits on each addition
(``benchmarks/bench_targets.py`` measures what a study gains). The batch engine
compiles it with LLVM's superword vectoriser on
(:func:`~flexjoint.sim.compilation.superword_vectorisation`), which packs the
lanes' named sums into vector registers: 12 % off a run-sample, the same numbers."""

from __future__ import annotations

import numba
import numpy as np

from .digital_layout import (
    BAD_Q,
    BAD_THETA,
    DELAY,
    FAULTS,
    FROZEN_FIRST,
    FROZEN_LAST,
    HELD_Q,
    HELD_THETA,
    LAST_COMMAND,
    LAST_DEFICIT,
    LIMITED,
    MEASUREMENT_BOUND,
    OUTPUTS,
    RATE_STEP,
    TORQUE_LIMIT,
)
from .law_kernel import torque_law

LANES = 8
"""Lanes of a call: one AVX-512 vector of doubles (two AVX2 vectors)."""
LANE_ROWS = 6
"""Rows of a lane workspace: y0, y1, y2, the held torque, the held deficit and the
deficit."""
_Y0, _Y1, _Y2, _HELD_TAU, _HELD_DEFICIT, _DEFICIT = range(LANE_ROWS)


@numba.njit(cache=True, error_model="numpy")
def digital_step_lanes(
    q, theta, row, block, xi, scratch, tables, law, law_params, limits, memory, lanes, command
):  # pragma: no cover - compiled
    """Advance ``W`` copies of the controller by one sample; torque commands into
    ``command`` (W,), N·m.

    Arguments as :func:`~flexjoint.control.digital_step.digital_step`'s with a lane axis
    last, ``W =`` :data:`LANES`: ``q``, ``theta`` (W,) readings, ``xi`` and ``scratch`` (n, W),
    ``memory`` (MEMORY_SIZE, W); ``lanes`` is (:data:`LANE_ROWS`, W) work space.
    """
    drive, out, ref = tables
    n = xi.shape[0]
    W = LANES
    m = block.shape[1] - n - 2
    bound = limits[MEASUREMENT_BOUND]
    for w in range(W):
        if abs(q[w]) <= bound:  # False for NaN too
            memory[HELD_Q, w] = q[w]
        else:
            memory[BAD_Q, w] += 1.0
        if abs(theta[w]) <= bound:
            memory[HELD_THETA, w] = theta[w]
        else:
            memory[BAD_THETA, w] += 1.0
        lanes[_Y0, w] = memory[HELD_Q, w]
        lanes[_Y1, w] = memory[HELD_THETA, w]
        lanes[_Y2, w] = np.sin(memory[HELD_Q, w]) if m > 2 else 0.0
    for r in range(0, 4, 2):
        _rows(block, n + r, 2, out, row, False, xi, lanes, n, m, memory, OUTPUTS + r)
    for w in range(W):
        demanded = torque_law(
            law, memory[OUTPUTS, w], memory[OUTPUTS + 1, w], memory[OUTPUTS + 2, w],
            memory[OUTPUTS + 3, w], lanes[_Y0, w], lanes[_Y1, w], 0.0, 0.0, ref[row, 0],
            ref[row, 1], ref[row, 2], ref[row, 3], ref[row, 4], law_params,
        )  # fmt: skip
        previous = memory[LAST_COMMAND, w]
        if not np.isfinite(demanded):
            memory[FAULTS, w] += 1.0
            demanded = previous
        step = limits[RATE_STEP]
        limited = min(max(demanded, previous - step), previous + step)
        limited = min(max(limited, -limits[TORQUE_LIMIT]), limits[TORQUE_LIMIT])
        if limited != demanded:
            memory[LIMITED, w] += 1.0
        deficit = demanded - limited
        if limits[DELAY] > 0.0:  # the torque acting until the next sample
            lanes[_HELD_TAU, w] = previous
            lanes[_HELD_DEFICIT, w] = memory[LAST_DEFICIT, w]
        else:
            lanes[_HELD_TAU, w] = limited
            lanes[_HELD_DEFICIT, w] = deficit
        memory[LAST_COMMAND, w] = limited
        memory[LAST_DEFICIT, w] = deficit
        lanes[_DEFICIT, w] = deficit
        command[w] = limited
    for r in range(0, n, 2):
        _rows(block, r, min(2, n - r), drive, row, True, xi, lanes, n, m, scratch, r)
    first = int(limits[FROZEN_FIRST])
    last = int(limits[FROZEN_LAST])
    for w in range(W):
        if lanes[_DEFICIT, w] != 0.0 and last > first:  # the sign rule of conditional integration
            push = 0.0
            for r in range(first, last):
                push += block[n, r] * (scratch[r, w] - xi[r, w])
            if push * lanes[_DEFICIT, w] > 0.0:
                for r in range(first, last):
                    scratch[r, w] = xi[r, w]
    for r in range(n):
        for w in range(W):
            xi[r, w] = scratch[r, w]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _rows(block, first, count, start, row, state, xi, lanes, n, m, dest, at):
    # pragma: no cover - compiled
    """``dest[at + i] = start[row, ·] + block[first + i, :n] ξ + block[first + i, n:n+m] y``
    per lane for ``count ≤ 2`` rows, summed in :func:`digital_step`'s order: an output
    row (``state`` False; rows ``n`` to ``n + 3``) starts from column ``first + i − n``
    of ``start``, a state row from column ``first + i`` plus its held torque and deficit
    terms.

    Two rows side by side, in scalars held in registers, indexing the arrays with no
    row views: a row's sum is a chain of dependent additions, and two chains overlap
    where one would wait (each row adds its terms in its own order, so the sums are the
    same numbers; the update alone 457 → 359 ns for eight lanes; four rows spilled
    registers and measured slower). With the lanes in a loop the sums went through
    memory (the compiler cannot tell the sum from ``xi``), and each view costs an
    atomic reference count; both together measured six times slower. A group of one
    computes its row twice."""
    r0, r1 = first, first + min(1, count - 1)
    a0 = _start(block, r0, start, row, r0 if state else r0 - n, state, lanes, n, m)
    a1 = _start(block, r1, start, row, r1 if state else r1 - n, state, lanes, n, m)
    for c in range(n):
        a0 = _add_lanes(a0, block[r0, c], xi, c)
        a1 = _add_lanes(a1, block[r1, c], xi, c)
    for k in range(min(m, 3)):
        a0 = _add_lanes(a0, block[r0, n + k], lanes, _Y0 + k)
        a1 = _add_lanes(a1, block[r1, n + k], lanes, _Y0 + k)
    for w in range(LANES):
        dest[at, w] = a0[w]
        if count > 1:
            dest[at + 1, w] = a1[w]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _start(block, r, start, row, column, state, lanes, n, m):  # pragma: no cover - compiled
    """Row ``r``'s first term per lane: ``start[row, column]``, then for a state row
    ``+ B_τ · held torque + B_d · held deficit`` in :func:`digital_step`'s order."""
    a = start[row, column]
    if not state:
        return (a, a, a, a, a, a, a, a)
    b, d = block[r, n + m], block[r, n + m + 1]
    t, u = _HELD_TAU, _HELD_DEFICIT
    return (a + b * lanes[t, 0] + d * lanes[u, 0], a + b * lanes[t, 1] + d * lanes[u, 1],
            a + b * lanes[t, 2] + d * lanes[u, 2], a + b * lanes[t, 3] + d * lanes[u, 3],
            a + b * lanes[t, 4] + d * lanes[u, 4], a + b * lanes[t, 5] + d * lanes[u, 5],
            a + b * lanes[t, 6] + d * lanes[u, 6], a + b * lanes[t, 7] + d * lanes[u, 7],
            )  # fmt: skip


@numba.njit(cache=True, inline="always", error_model="numpy")
def _add_lanes(a, b, v, c):  # pragma: no cover - compiled
    """``a + b · v[c]`` for the :data:`LANES` lanes, ``a`` a tuple (held in registers)."""
    return (a[0] + b * v[c, 0], a[1] + b * v[c, 1], a[2] + b * v[c, 2], a[3] + b * v[c, 3],
            a[4] + b * v[c, 4], a[5] + b * v[c, 5], a[6] + b * v[c, 6], a[7] + b * v[c, 7])
