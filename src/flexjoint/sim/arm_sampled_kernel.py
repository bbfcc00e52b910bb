"""Compiled sampled-data loop of an arm: encoders, the digital controller's compiled
update and the plant between samples, with no Python per sample."""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from ..control.arm_digital_step import arm_digital_step
from .arm_kernel import plant_held
from .integrator import STATUS_OK
from .sampled_kernel import _reading


class ArmEncoders(NamedTuple):
    """Every joint's two encoders at every sample (:mod:`flexjoint.model.sensors`)."""

    bias: NDArray[np.float64]
    """(2,): the q and θ encoders' bias, rad."""
    noise: NDArray[np.float64]
    """(samples, n, 2) noise, rad."""
    kind: NDArray[np.int8]
    """(samples, n, 2): 0 a good reading, 1 lost (NaN), 2 corrupt."""
    corrupt: NDArray[np.float64]
    """(samples, n, 2): the value a corrupt reading gives."""
    quantum: float
    """One count, rad (0: no quantisation)."""


class HeldPlant(NamedTuple):
    """The plant between samples: ``substeps`` RK4 steps of ``h`` s under held torques."""

    substeps: int
    h: float
    """s."""
    bound: float
    """A run stops beyond this angle or velocity."""


@numba.njit(cache=True, error_model="numpy")
def run_arm_sampled(
    x, first, last, held_plant, plant, dist, encoders, step, plant_work, states, torques,
    readings,
):  # pragma: no cover - compiled
    """Samples ``first`` to ``last`` (inclusive) of a run, ``x = [q, θ, q̇, θ̇]`` in place.

    At sample k the encoders (:class:`ArmEncoders`) read ``x``, the controller
    (``step``: :class:`~flexjoint.control.arm_kernel_records.ArmStepArguments`) gives
    the acting torques, row k of ``states`` and ``torques`` is written, and the plant
    (:class:`~flexjoint.sim.arm_kernel.ArmPlant`, disturbances ``dist``) runs
    ``held_plant`` (:class:`HeldPlant`) under them (not after the run's last sample,
    ``last == states.shape[0] − 1``). Returns ``(status, rows written)``.
    """
    m, h, bound = held_plant
    bias, noise, kind, corrupt, quantum = encoders
    out = step.out
    n = out.shape[0]
    for k in range(first, last + 1):
        for i in range(n):
            readings[0, i] = _reading(x[i], bias[0], noise[k, i, 0], quantum, kind[k, i, 0],
                                      corrupt[k, i, 0])  # fmt: skip
            readings[1, i] = _reading(x[n + i], bias[1], noise[k, i, 1], quantum,
                                      kind[k, i, 1], corrupt[k, i, 1])  # fmt: skip
        arm_digital_step(readings[0], readings[1], k, step.xi, step.held, step.disc, step.ctrl,
                         step.conv, step.ref, step.ff, step.limit, step.delay, step.bound,
                         step.ws, out)  # fmt: skip
        for i in range(4 * n):
            states[k, i] = x[i]
        for i in range(n):
            torques[k, i] = out[i]
        if k == states.shape[0] - 1:
            return STATUS_OK, k + 1
        status = plant_held(x, out, 2 * m * k, m, h, plant, dist, plant_work, bound)
        if status != STATUS_OK:
            return status, k + 1
    return STATUS_OK, last + 1
