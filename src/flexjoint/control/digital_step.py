"""The compiled sample update of a digital controller.

One source for both users: :class:`~flexjoint.control.digital.DigitalController`
calls it once per ``step`` from Python, and the sampled-data engine calls it
inside its compiled loop, so the simulated controller is the deployed one.
"""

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


@numba.njit(cache=True, error_model="numpy")
def digital_step(
    q, theta, row, block, xi, scratch, tables, law, law_params, limits, memory
):  # pragma: no cover
    """Advance the controller by one sample; return the torque command, N·m.

    Parameters
    ----------
    q, theta : float
        Readings of the link and motor angles, rad; a non-finite one, or one
        beyond ``limits[MEASUREMENT_BOUND]``, is replaced by the last good one.
    row : int
        Row of ``tables`` for this sample.
    block : ndarray, shape (n + 4, n + m + 2)
        ``[[Φ, Γ_y, Γ_τ, Γ_w], [C_d, D_y, 0, 0]]`` on ``[ξ; y; τ; deficit]`` with
        ``y = [q, θ, sin q][:m]`` (a digital controller reads no velocities, so a
        third measured column is the ``sin_q`` feature).
    xi, scratch : ndarray, shape (n,)
        Discrete state (updated in place) and work space.
    tables : tuple
        ``(drive, out, ref)``: ``Γ_r r`` (·, n), the reference's part of the
        outputs (·, 4) and the reference with its derivatives (·, 5).
    law, law_params
        The torque law (:class:`~flexjoint.control.laws.TorqueLaw` value).
    limits : ndarray
        ``[torque limit, rate limit · Ts, measurement bound, delay (0 or 1),
        first, last]``: states ``first:last`` keep their value at a sample whose
        command was limited (empty range: none).
    memory : ndarray
        Held readings, last command and deficit, event counters, last outputs.
    """
    drive, out, ref = tables
    n = xi.shape[0]
    m = block.shape[1] - n - 2
    bound = limits[MEASUREMENT_BOUND]
    if abs(q) <= bound:  # False for NaN too
        memory[HELD_Q] = q
    else:
        memory[BAD_Q] += 1.0
    if abs(theta) <= bound:
        memory[HELD_THETA] = theta
    else:
        memory[BAD_THETA] += 1.0
    y0 = memory[HELD_Q]
    y1 = memory[HELD_THETA]
    y2 = np.sin(y0) if m > 2 else 0.0
    for r in range(4):
        acc = out[row, r]
        for c in range(n):
            acc += block[n + r, c] * xi[c]
        if m > 0:
            acc += block[n + r, n] * y0
        if m > 1:
            acc += block[n + r, n + 1] * y1
        if m > 2:
            acc += block[n + r, n + 2] * y2
        memory[OUTPUTS + r] = acc
    demanded = torque_law(
        law,
        memory[OUTPUTS],
        memory[OUTPUTS + 1],
        memory[OUTPUTS + 2],
        memory[OUTPUTS + 3],
        y0,
        y1,
        0.0,
        0.0,
        ref[row, 0],
        ref[row, 1],
        ref[row, 2],
        ref[row, 3],
        ref[row, 4],
        law_params,
    )
    previous = memory[LAST_COMMAND]
    if not np.isfinite(demanded):
        memory[FAULTS] += 1.0
        demanded = previous
    step = limits[RATE_STEP]
    command = min(max(demanded, previous - step), previous + step)
    command = min(max(command, -limits[TORQUE_LIMIT]), limits[TORQUE_LIMIT])
    if command != demanded:
        memory[LIMITED] += 1.0
    deficit = demanded - command
    # the torque acting until the next sample: this command, or the last with a delay
    if limits[DELAY] > 0.0:
        held_tau = previous
        held_deficit = memory[LAST_DEFICIT]
    else:
        held_tau = command
        held_deficit = deficit
    memory[LAST_COMMAND] = command
    memory[LAST_DEFICIT] = deficit
    for r in range(n):
        acc = drive[row, r] + block[r, n + m] * held_tau + block[r, n + m + 1] * held_deficit
        for c in range(n):
            acc += block[r, c] * xi[c]
        if m > 0:
            acc += block[r, n] * y0
        if m > 1:
            acc += block[r, n + 1] * y1
        if m > 2:
            acc += block[r, n + 2] * y2
        scratch[r] = acc
    first = int(limits[FROZEN_FIRST])
    last = int(limits[FROZEN_LAST])
    if deficit != 0.0 and last > first:
        # hold the estimate only where its update would push the demand (v0)
        # further past the limit: the sign rule of conditional integration
        push = 0.0
        for r in range(first, last):
            push += block[n, r] * (scratch[r] - xi[r])
        if push * deficit > 0.0:
            for r in range(first, last):
                scratch[r] = xi[r]
    for r in range(n):
        xi[r] = scratch[r]
    return command
