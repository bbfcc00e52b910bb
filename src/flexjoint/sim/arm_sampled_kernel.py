"""Compiled sampled-data loop of an arm: encoders, the digital controller's compiled
update and the plant between samples, with no Python per sample."""

from __future__ import annotations

import numba

from ..control.arm_digital_step import arm_digital_step
from .arm_kernel import plant_held
from .integrator import STATUS_OK
from .sampled_kernel import _reading


@numba.njit(cache=True, error_model="numpy")
def run_arm_sampled(
    x, first, last, m, h, plant, eps1, eps2, gains, plant_work, bound, sensor, step_args,
    states, torques, readings,
):  # pragma: no cover - compiled
    """Samples ``first`` to ``last`` (inclusive) of a run, ``x = [q, θ, q̇, θ̇]`` in place.

    At sample k the encoders read ``x`` (``sensor = (bias (2,), noise (·, n, 2), kind,
    corrupt, quantum)``), the controller (``step_args``: the arguments of
    :func:`~flexjoint.control.arm_digital_step.arm_digital_step` after the readings
    and the column) gives the acting torques, row k of ``states`` and ``torques`` is
    written, and the plant runs ``m`` RK4 steps of ``h`` s under them (not after
    the run's last sample, ``last == states.shape[0] − 1``). Returns ``(status, rows
    written)``.
    """
    xi, held, disc, ctrl, conv, ref, ff, limit, delay, mbound, ws, out = step_args
    bias, noise, kind, corrupt, quantum = sensor
    n = out.shape[0]
    for k in range(first, last + 1):
        for i in range(n):
            readings[0, i] = _reading(x[i], bias[0], noise[k, i, 0], quantum, kind[k, i, 0],
                                      corrupt[k, i, 0])  # fmt: skip
            readings[1, i] = _reading(x[n + i], bias[1], noise[k, i, 1], quantum,
                                      kind[k, i, 1], corrupt[k, i, 1])  # fmt: skip
        arm_digital_step(readings[0], readings[1], k, xi, held, disc, ctrl, conv, ref, ff,
                         limit, delay, mbound, ws, out)  # fmt: skip
        for i in range(4 * n):
            states[k, i] = x[i]
        for i in range(n):
            torques[k, i] = out[i]
        if k == states.shape[0] - 1:
            return STATUS_OK, k + 1
        status = plant_held(x, out, 2 * m * k, m, h, plant, eps1, eps2, gains, plant_work,
                            bound)  # fmt: skip
        if status != STATUS_OK:
            return status, k + 1
    return STATUS_OK, last + 1
