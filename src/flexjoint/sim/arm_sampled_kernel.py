"""Compiled sampled-data loop of an arm: encoders, the digital controller's compiled
update and the plant between samples, with no Python per sample."""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from .._compiled import leaf_jit
from ..control.arm_digital_step import arm_digital_step, disc_of, flat_disc
from ..control.arm_kernel_records import ArmPlant, ArmStepArguments
from ..control.arm_law_kernel import MATRICES, WORK_ROWS, flat_law, law_of
from .arm_kernel import ArmDisturbanceTables, plant_held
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
    motor: NDArray[np.float64]
    """``[on, b, a·V_max, T_f]`` of every joint's DC-motor drive (zeros: none). Its
    voltage is held from the filtered backward difference of the motor readings; the
    back-EMF is in the disturbances' gains."""


@leaf_jit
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
    ``last == states.shape[0] − 1``). ``readings`` (4, n) is scratch whose last rows
    keep the previous sample's motor readings and the drive's velocity estimates
    between calls. Returns ``(status, rows written)``.
    """
    m, h, bound, motor = held_plant
    Ts = m * h
    smoothing = Ts / (motor[3] + Ts)  # the drive's velocity low-pass, 1 for none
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
                         step.conv, step.ref, step.ff, step.limits, step.delay, step.bound,
                         step.ws, out)  # fmt: skip
        if motor[0] != 0.0:  # V = (τ + b·ω̂)/a clipped, ω̂ the readings' filtered difference
            for i in range(n):
                theta_k = step.held[1, i]
                if k > 0:
                    readings[3, i] += smoothing * ((theta_k - readings[2, i]) / Ts
                                                   - readings[3, i])  # fmt: skip
                out[i] = min(max(out[i] + motor[1] * readings[3, i], -motor[2]), motor[2])
                readings[2, i] = theta_k
        for i in range(states.shape[1]):  # 4n, or 2n to keep q and θ only
            states[k, i] = x[i]
        for i in range(n):
            torques[k, i] = out[i]
            if motor[0] != 0.0:  # the torque acting: the drive's less the back-EMF
                torques[k, i] -= motor[1] * x[3 * n + i]
        if k == states.shape[0] - 1:
            return STATUS_OK, k + 1
        status = plant_held(x, out, 2 * m * k, m, h, plant, dist, plant_work, bound)
        if status != STATUS_OK:
            return status, k + 1
    return STATUS_OK, last + 1


@numba.njit(cache=True, error_model="numpy", parallel=True)
def run_arm_sampled_batch(
    x0, held_plant, plants, dist, encoders, step, angles, tau, rows, status
):  # pragma: no cover - compiled
    """:func:`run_arm_sampled` over every sample for many true arms, one thread per run.

    ``plants`` is an :class:`~flexjoint.sim.arm_kernel.ArmPlant` whose arrays have a
    leading run axis; every run starts from ``x0`` and from a copy of the controller's
    reset state in ``step``, reads the same encoder realisation and writes its q, θ and
    acting τ into ``angles[r]`` (samples, 2n: q then θ) and ``tau[r]`` (samples, n), its
    rows and status into ``rows[r]``, ``status[r]``.
    """
    n = x0.shape[0] // 4
    samples = angles.shape[1]
    # numba's parallel loop takes arrays and scalars, not records: every record is taken
    # apart here and built again inside it
    disc, law = flat_disc(step.disc), flat_law(step.ctrl)
    cH, cG, cIc, cg, cK, cI = step.conv
    eps1, eps2, gains, coulomb = dist
    bias, noise, kind, corrupt, quantum = encoders
    m, h, plant_bound, motor = held_plant
    xi0, held0, ref, ff, out0 = step.xi, step.held, step.ref, step.ff, step.out
    limits, delay, bound = step.limits, step.delay, step.bound
    ws = step.ws
    ws0, ws1, ws2, ws3, ws4, ws5, ws6, ws7 = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5], ws[6], ws[7]
    Hs, Gs_, Ics, g, Ks, Is = plants
    for run in numba.prange(Hs.shape[0]):
        r = np.int64(run)  # prange's unsigned index would unify with int64 to a float
        plant = ArmPlant(Hs[r], Gs_[r], Ics[r], g, Ks[r], Is[r])
        own_ws = (ws0.copy(), ws1.copy(), ws2.copy(), ws3.copy(), ws4.copy(), ws5.copy(),
                  ws6.copy(), ws7.copy())  # fmt: skip
        own = ArmStepArguments(
            xi0.copy(), held0.copy(), disc_of(disc), law_of(law),
            ArmPlant(cH, cG, cIc, cg, cK, cI), ref, ff, limits, delay, bound,
            own_ws, out0.copy(),
        )
        work = (np.zeros((5, 4 * n)), np.zeros((WORK_ROWS, n)), np.zeros((MATRICES, n, n)))
        x = x0.copy()
        code, written = run_arm_sampled(
            x, 0, samples - 1, HeldPlant(m, h, plant_bound, motor), plant,
            ArmDisturbanceTables(eps1, eps2, gains, coulomb),
            ArmEncoders(bias, noise, kind, corrupt, quantum), own, work, angles[r], tau[r],
            np.zeros((4, n)),
        )
        status[r], rows[r] = code, written
