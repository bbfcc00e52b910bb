"""Compiled closed loop of an n-link arm under its EID controller, classical RK4.

State ``[q, θ, q̇, θ̇, x_c]`` (n each, then the controller's states). The
reference and the disturbances' time parts are tabulated at half steps
(column ``2k`` is t = k·h); the disturbances' velocity parts are four gains
per joint. The controller's fast modes (γ, the observer) bound the step: RK4
is stable to ``h·|λ|max ≈ 2.8``.

Every derivative writes into preallocated buffers (a workspace per run); the
controller's torque law is :func:`~flexjoint.control.arm_law_kernel.arm_torque`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from .._compiled import inline_leaf_jit, jit, leaf_jit
from ..control.arm_kernel_records import ArmPlant
from ..control.arm_law_kernel import (
    BIAS,
    FACTOR,
    INPUTS,
    PLANT_M,
    QDD,
    RHS,
    TAU,
    ZERO,
    W,
    affine,
    arm_torque,
    cholesky_solve,
    fill_trig,
    flat_law,
    law_of,
    trig_tables,
    workspace,
)
from ..model.arm import ArmParameters
from ..model.arm_dynamics import absolute_into, inverse_dynamics_into, mass_matrix_into
from ..model.disturbance import Disturbances
from .common import disturbance_table
from .integrator import STATUS_BOUND, STATUS_NONFINITE, STATUS_OK, driven, with_coulomb

Array = NDArray[np.float64]


class ArmDisturbanceTables(NamedTuple):
    """ε1, ε2 of (4) per joint: time parts at the half steps, velocity gains."""

    eps1: Array
    """(n, ·) time part of ε1, N·m."""
    eps2: Array
    """(n, ·) time part of ε2, N·m."""
    gains: Array
    """(n, 4): ε1's gains on q̇, θ̇, then ε2's."""
    coulomb: Array | None
    """(n, 4): each joint's Coulomb friction ``[c_link, c_motor, 1/w_link, 1/w_motor]``
    (:meth:`~flexjoint.model.disturbance.Disturbances.coulomb_vector`), ``None`` when no
    joint has any: the kernels then compile no friction code
    (:func:`~flexjoint.sim.integrator.with_coulomb`)."""


class ArmReferenceTables(NamedTuple):
    """The references at the half steps."""

    ref: Array
    """(n, 5, ·): q_d and its four derivatives."""
    ff: Array
    """(n, ·): the controller's feedforward torque."""


class ArmGrid(NamedTuple):
    """The continuous arm kernel's grid and limits."""

    h: float
    """RK4 step, s."""
    steps: int
    """Steps of the run."""
    every: int
    """Steps between two recorded rows."""
    torque_limit: float
    """Per-joint |τ| limit, N·m."""
    bound: float
    """A run stops beyond this angle or velocity."""
    motor: Array
    """``[on, b, a·V_max, T_f]`` of every joint's DC-motor drive (zeros: none;
    :func:`~flexjoint.sim.integrator.driven`)."""


def plant_of(arm: ArmParameters) -> ArmPlant:
    """The kernel's record of an :class:`~flexjoint.model.arm.ArmParameters`."""
    H, G, Ic = arm.dynamics_coefficients()
    return ArmPlant(H, G, Ic, arm.g, arm.stiffness, arm.rotor_inertia)


def stacked_plants(arms: Sequence[ArmParameters]) -> ArmPlant:
    """The batch kernels' record of ``arms`` (one ``g``): each array with a run axis."""
    each = [plant_of(arm) for arm in arms]
    return ArmPlant(H=np.stack([p.H for p in each]), G=np.stack([p.G for p in each]),
                    Ic=np.stack([p.Ic for p in each]), g=arms[0].g,
                    K=np.stack([p.K for p in each]), I=np.stack([p.I for p in each]))


GAIN_COLUMNS = 4
"""Columns of :attr:`ArmDisturbanceTables.gains`: four viscous gains."""


def quiet_disturbances(n: int, columns: int) -> ArmDisturbanceTables:
    """No disturbance on ``n`` joints over ``columns`` half-step columns (every table
    the kernels read, at its full width: the kernels do not check bounds)."""
    zero = np.zeros((n, columns))
    return ArmDisturbanceTables(zero, zero, np.zeros((n, GAIN_COLUMNS)), None)


def friction_rate(arms: Sequence[ArmParameters], disturbances: Sequence[Disturbances]) -> float:
    """The fastest Coulomb friction rate over ``arms``' joints, 1/s: each joint's
    :meth:`~flexjoint.model.disturbance.Disturbances.friction_rate` on its link's
    ``M_ii`` of the straight arm and its rotor inertia (0 without friction)."""
    if not any(d.coulomb_vector()[2:].any() for d in disturbances):
        return 0.0
    return max(
        d.friction_rate(arm.mass_matrix(np.zeros(arm.n))[i, i], arm.rotor_inertia[i])
        for arm in arms
        for i, d in enumerate(disturbances)
    )


def disturbance_tables(
    disturbances: Sequence[Disturbances],
    times: Array,
    back_emf: float = 0.0,
    key: tuple[object, ...] | None = None,
) -> ArmDisturbanceTables:
    """Every joint's ε1, ε2 at ``times`` (s), their velocity gains and Coulomb friction;
    ``back_emf`` (N·m·s/rad) is a held-voltage DC motor's ``−b·θ̇`` on every ε2. With
    ``key`` (naming the grid ``times``) each joint's time parts are kept between runs,
    as a single link's are (:func:`~flexjoint.sim.common.disturbance_table`)."""
    eps = [d.time_signals(times) if key is None else disturbance_table(d, key, times)
           for d in disturbances]  # fmt: skip
    gains = np.array([d.velocity_matrix().ravel() for d in disturbances])
    if back_emf:
        gains[:, 3] -= back_emf
    return ArmDisturbanceTables(
        np.ascontiguousarray(np.stack([e[0] for e in eps])),
        np.ascontiguousarray(np.stack([e[1] for e in eps])),
        gains,
        coulomb_table(disturbances),
    )


def coulomb_table(disturbances: Sequence[Disturbances]) -> Array | None:
    """:attr:`ArmDisturbanceTables.coulomb`: each joint's Coulomb friction, ``None``
    when no joint has any."""
    coulomb = np.array([d.coulomb_vector() for d in disturbances])
    return coulomb if coulomb[:, 2:].any() else None


@inline_leaf_jit
def arm_derivative(x, col, ctrl, conv, plant, dist, refs, limit, motor, ws, dx):
    # pragma: no cover - compiled
    """``dx = ẋ`` of the closed loop at table column ``col``; torques in ``work[TAU]``
    (through the DC-motor drive ``motor``, if any)."""
    work, mats, w = ws[0], ws[1], ws[2]
    n = plant.K.shape[0]
    q, theta = x[:n], x[n : 2 * n]
    xc = x[4 * n :]
    fill_trig(q, work, mats)  # the law reads the true q: one table for both
    arm_torque(xc, q, theta, col, ctrl, conv, refs.ref, refs.ff, limit, ws, True)
    if motor[0] != 0.0:  # the controller reads the torque applied, as a single link's does
        for i in range(n):
            work[TAU, i] = driven(work[TAU, i], x[3 * n + i], motor)
            w[INPUTS * i + 2] = work[TAU, i]
    _plant_rate(x, col, work[TAU], plant, dist, work, mats, dx, True)
    affine(ctrl.A, xc, ctrl.B, w, dx, 4 * n)


@leaf_jit
def _status(x, n, bound):  # pragma: no cover - compiled
    status = STATUS_OK
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            status = STATUS_NONFINITE
    for i in range(4 * n):
        if status == STATUS_OK and abs(x[i]) > bound:
            status = STATUS_BOUND
    return status


@jit
def integrate_arm_into(x0, grid, ctrl, conv, plant, dist, refs, states, torques):
    # pragma: no cover - compiled
    """RK4 on ``grid`` (:class:`ArmGrid`), writing a row every ``grid.every`` steps into
    ``states`` (the first ``states.shape[1]`` states: ``2n`` keeps q and θ only) and
    ``torques``; returns ``(rows written, status, failed step)``."""
    h, steps, every, limit, bound, motor = grid
    n = plant.K.shape[0]
    ws = workspace(n, x0.shape[0])
    stages = ws[4]
    k1, k2, k3, k4, y = stages[0], stages[1], stages[2], stages[3], stages[4]
    work = ws[0]
    x = x0.copy()
    row = 0
    half = 0.5 * h
    for k in range(steps + 1):
        col = 2 * k
        # the four stages through one call of the (inlined) derivative: four inlined
        # copies compiled twice as long
        for e in range(4):
            point = x if e == 0 else y
            arm_derivative(point, col + (e + 1) // 2, ctrl, conv, plant, dist, refs, limit,
                           motor, ws, stages[e])  # fmt: skip
            if e == 0:
                if k % every == 0:
                    for i in range(states.shape[1]):
                        states[row, i] = x[i]
                    torques[row] = work[TAU]
                    row += 1
                if k == steps:
                    break
            if e < 3:  # the next stage's point: x + h/2 k1, x + h/2 k2, x + h k3
                step_to = h if e == 2 else half
                for i in range(x.shape[0]):
                    y[i] = x[i] + step_to * stages[e, i]
        if k == steps:
            break
        for i in range(x.shape[0]):
            x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        status = _status(x, n, bound)
        if status != STATUS_OK:
            return row, status, k + 1
    return row, STATUS_OK, steps


@jit
def integrate_arm(x0, grid, ctrl, conv, plant, dist, refs):  # pragma: no cover - compiled
    """:func:`integrate_arm_into` with its own output arrays; returns
    ``(states, torques, status, failed_step)`` up to the last finite sample."""
    n = plant.K.shape[0]
    outputs = grid.steps // grid.every + 1
    states = np.empty((outputs, x0.shape[0]))
    torques = np.empty((outputs, n))
    rows, status, failed = integrate_arm_into(
        x0, grid, ctrl, conv, plant, dist, refs, states, torques
    )
    return states[:rows], torques[:rows], status, failed


@numba.njit(cache=True, error_model="numpy", parallel=True)
def integrate_arm_batch(
    x0, grid, ctrl, conv, plants, dist, refs, angles, torques, rows, status, failed
):  # pragma: no cover - compiled
    """:func:`integrate_arm_into` for many true arms (``plants``: an :class:`ArmPlant`
    whose arrays have a leading run axis, one ``g``) on numba's threads; q and θ into
    ``angles[r]``."""
    law = flat_law(ctrl)
    for r in numba.prange(plants.H.shape[0]):
        plant = ArmPlant(plants.H[r], plants.G[r], plants.Ic[r], plants.g, plants.K[r],
                         plants.I[r])  # fmt: skip
        rows[r], status[r], failed[r] = integrate_arm_into(
            x0, grid, law_of(law), conv, plant, dist, refs, angles[r], torques[r]
        )


@inline_leaf_jit
def plant_held(x, tau, first, m, h, plant, dist, work, bound):  # pragma: no cover - compiled
    """``m`` RK4 steps of ``h`` s of the plant alone (``x = [q, θ, q̇, θ̇]``, in place) under
    the held torques ``tau``, from half-step table column ``first`` of ``dist``
    (:class:`ArmDisturbanceTables`); returns the status (non-finite, or beyond ``bound``)."""
    n = plant.K.shape[0]
    stages = work[0]
    rows, mats = work[1], work[2]
    k1, k2, k3, k4, y = stages[0], stages[1], stages[2], stages[3], stages[4]
    for step in range(m):
        col = first + 2 * step
        _plant_rate(x, col, tau, plant, dist, rows, mats, k1, False)
        for i in range(4 * n):
            y[i] = x[i] + 0.5 * h * k1[i]
        _plant_rate(y, col + 1, tau, plant, dist, rows, mats, k2, False)
        for i in range(4 * n):
            y[i] = x[i] + 0.5 * h * k2[i]
        _plant_rate(y, col + 1, tau, plant, dist, rows, mats, k3, False)
        for i in range(4 * n):
            y[i] = x[i] + h * k3[i]
        _plant_rate(y, col + 2, tau, plant, dist, rows, mats, k4, False)
        for i in range(4 * n):
            x[i] += (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return _status(x, n, bound)


@leaf_jit
def _plant_rate(x, col, tau, plant, dist, work, mats, dx, ready):  # pragma: no cover
    """``dx`` of the plant under the torques ``tau``; ``ready``: the workspace's
    trigonometric tables already hold ``q``'s (:func:`fill_trig`)."""
    Kt, It = plant.K, plant.I
    eps1, eps2, gains, coulomb = dist
    n = Kt.shape[0]
    q, theta = x[:n], x[n : 2 * n]
    q1, theta1 = x[2 * n : 3 * n], x[3 * n : 4 * n]
    if not ready:
        fill_trig(q, work, mats)
    sc, pairs = trig_tables(work, mats)
    absolute_into(q1, work[W])
    inverse_dynamics_into(sc, pairs, work[W], work[ZERO], plant.H, plant.G, plant.Ic, plant.g,
                          work[BIAS])  # fmt: skip
    mass_matrix_into(pairs, plant.H, plant.Ic, mats[PLANT_M])
    for i in range(n):
        spring = Kt[i] * (q[i] - theta[i])
        e1 = eps1[i, col] + gains[i, 0] * q1[i] + gains[i, 1] * theta1[i]
        e2 = eps2[i, col] + gains[i, 2] * q1[i] + gains[i, 3] * theta1[i]
        e1, e2 = with_coulomb(coulomb, e1, e2, q1[i], theta1[i], i)
        work[RHS, i] = e1 - spring - work[BIAS, i]
        dx[i] = q1[i]
        dx[n + i] = theta1[i]
        dx[3 * n + i] = (spring + tau[i] + e2) / It[i]
    cholesky_solve(mats[PLANT_M], work[RHS], mats[FACTOR], work[QDD])
    for i in range(n):
        dx[2 * n + i] = work[QDD, i]
