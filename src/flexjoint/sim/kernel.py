"""Compiled exponential Runge–Kutta kernel of plant (4)-(5) under any :class:`Controller`.

The plant source is the function the rest of the package uses, compiled here
with numba; the controller arrives as the dense transposed block matrix
``[[A, B_y], [C, D_y]]ᵀ`` plus its torque law, and the closed loop's linear
part ``L`` as the method's coefficients (:mod:`flexjoint.sim.exponential`).
The reference, its part of the controller outputs and the time part of the
disturbances are tabulated at every half step, so any reference or
disturbance runs at compiled speed.
"""

from __future__ import annotations

import numba
import numpy as np

from ..control.law_kernel import torque_law
from ..model.plant import plant_accelerations
from .integrator import (
    PLANT_STATES,
    STAGE_FULL_STEP,
    STAGE_ROW,
    STAGE_TERM_ROW,
    STAGE_TERMS_FROM,
    STATUS_BOUND,
    STATUS_NONFINITE,
    STATUS_OK,
    driven,
    saturate,
    state_status,
    with_coulomb,
)

_FAST = {"contract", "arcp", "nsz"}
"""Fused multiply-adds; no 'nnan'/'ninf': the divergence check reads NaN."""
_plant = numba.njit(cache=True, inline="always", error_model="numpy")(plant_accelerations)

__all__ = [
    "KERNELS",
    "PLANT_STATES",
    "STATUS_BOUND",
    "STATUS_NONFINITE",
    "STATUS_OK",
    "output_torques",
]


@numba.njit(cache=True, inline="always", error_model="numpy")
def plant_derivative(x, tau, j, plant, visc, coulomb, dist_tab, out, sin_q=None):
    # pragma: no cover - compiled
    """``out[:4] = d/dt [q, θ, q̇, θ̇]`` at state ``x``, torque ``tau``, table row ``j``;
    ``coulomb`` as :attr:`~flexjoint.sim.common.ContinuousTables.coulomb` (``None``
    compiles no friction code; zero widths skip one side's);
    ``sin_q``: ``sin x[0]`` where the caller computed it, ``numpy.sin`` otherwise."""
    eps_link = dist_tab[0, j] + visc[0, 0] * x[2] + visc[0, 1] * x[3]
    eps_motor = dist_tab[1, j] + visc[1, 0] * x[2] + visc[1, 1] * x[3]
    eps_link, eps_motor = with_coulomb(coulomb, eps_link, eps_motor, x[2], x[3])
    q_ddot, theta_ddot = _plant(
        x[0], x[1], tau, eps_link, eps_motor, plant[0], plant[1], plant[2], plant[3], sin_q
    )
    out[0] = x[2]
    out[1] = x[3]
    out[2] = q_ddot
    out[3] = theta_ddot


@numba.njit(cache=True, inline="always", error_model="numpy")
def _block_product(blockT, work, n_columns, first, last, acc):  # pragma: no cover - compiled
    """Rows ``first:last`` of ``acc = blockT[:n_columns].T @ work[:n_columns]``."""
    for r in range(first, last):
        acc[r] = 0.0
    for c in range(n_columns):
        w = work[c]
        for r in range(first, last):
            acc[r] += blockT[c, r] * w


@numba.njit(cache=True, inline="always", error_model="numpy")
def _output(acc, out_drive, j, n_ctrl, k):  # pragma: no cover - compiled
    """Linear output ``v[k]`` at table row ``j`` (controllers pad to 4 outputs: a
    bounds branch here made the kernel three times slower)."""
    return acc[n_ctrl + k] + out_drive[j, k]


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def _torque(y0, y1, y2, y3, acc, out_drive, ref, j, law, ctrl):  # pragma: no cover - compiled
    """Limited torque from the block product ``acc`` (outputs in ``acc[n:n+p]``).

    Tables are indexed, never sliced: a slice costs a reference count in the loop.
    """
    n_ctrl = ctrl.n_ctrl
    tau = torque_law(
        law,
        _output(acc, out_drive, j, n_ctrl, 0),
        _output(acc, out_drive, j, n_ctrl, 1),
        _output(acc, out_drive, j, n_ctrl, 2),
        _output(acc, out_drive, j, n_ctrl, 3),
        y0,
        y1,
        y2,
        y3,
        ref[j, 0],
        ref[j, 1],
        ref[j, 2],
        ref[j, 3],
        ref[j, 4],
        ctrl.law_params,
    )
    return driven(saturate(tau, ctrl.tau_limit), y3, ctrl.motor)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _load(x, work, n_ctrl, n_meas, n_feat):  # pragma: no cover - compiled
    """``work = [x_c; y]``: controller states, the measured plant signals, then
    the features (``sin q``) if the controller takes them."""
    for i in range(n_ctrl):
        work[i] = x[PLANT_STATES + i]
    for i in range(n_meas):
        work[n_ctrl + i] = x[i]
    if n_feat > 0:
        work[n_ctrl + n_meas] = np.sin(x[0])


@numba.njit(cache=True, inline="always", error_model="numpy")
def _dot(a, x, n):  # pragma: no cover - compiled
    total = 0.0
    for i in range(n):
        total += a[i] * x[i]
    return total


# the products are compiled functions, not inlined into the kernel: inlined, the
# kernel measured twice as slow (one huge function that LLVM optimises worse)
@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def _add_product(MT, v, m, out, n):  # pragma: no cover - compiled
    """``out[:n] += MTᵀ[:n, :m] @ v[:m]`` (``MT`` stored transposed, rows contiguous)."""
    for c in range(m):
        a = v[c]
        for r in range(n):
            out[r] += MT[c, r] * a


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def _add_stacked(MT, k, W, row, columns, out, n):  # pragma: no cover - compiled
    """``out[:n] += MT[k]ᵀ @ W[row]`` over the rows ``columns`` of ``MT[k]``, indexing
    the stacks (a slice costs a reference count)."""
    for i in range(columns.shape[0]):
        c = columns[i]
        a = W[row, c]
        for r in range(n):
            out[r] += MT[k, c, r] * a


@numba.njit(cache=True, inline="always", error_model="numpy")
def _weights(x, j, W, row, work, acc, rates, tables, law, ctrl, split):  # pragma: no cover
    """The remainder's weights ``W[row]`` at state ``x``, half-step row ``j``; returns τ.

    ``N(x, t) = R w`` (:data:`flexjoint.sim.exponential.WEIGHTS`): the link and
    motor accelerations less their rows of ``L``, the reference signals, the
    torque less its linear part and ``sin q`` less its slope.
    """
    plant, visc, dist_tab, ref_tab = tables.plant, tables.visc, tables.dist, tables.ref
    blockT, n_ctrl, n_meas, n_feat = ctrl.blockT, ctrl.n_ctrl, ctrl.n_meas, ctrl.n_feat
    n = x.shape[0]
    _load(x, work, n_ctrl, n_meas, n_feat)
    _block_product(blockT, work, n_ctrl + n_meas + n_feat, n_ctrl, blockT.shape[1], acc)
    tau = _torque(x[0], x[1], x[2], x[3], acc, tables.out_drive, ref_tab, j, law, ctrl)
    plant_derivative(x, tau, j, plant, visc, tables.coulomb, dist_tab, rates)
    W[row, 0] = rates[2] - _dot(split.L2, x, n)
    W[row, 1] = rates[3] - _dot(split.L3, x, n)
    for i in range(5):  # the weights' fixed layout, flexjoint.sim.exponential.WEIGHTS
        W[row, 2 + i] = ref_tab[j, i]
    W[row, 7] = tau - _dot(split.gradient, x, n)
    W[row, 8] = np.sin(x[0]) - split.cos_q0 * x[0]
    return tau


@numba.njit(cache=True, inline="always", error_model="numpy")
def _integrate(law, x0, grid, tables, ctrl, split):  # pragma: no cover - compiled
    """Exponential RK (Hochbruck–Ostermann, stiff order 4) with step ``h``.

    ``grid``, ``tables``, ``ctrl`` and ``split`` are the named tuples
    :class:`~flexjoint.sim.common.ContinuousGrid`,
    :class:`~flexjoint.sim.common.ContinuousTables`,
    :class:`~flexjoint.sim.common.KernelController` and
    :class:`~flexjoint.sim.common.KernelSplit`. Tables at the half steps
    ``j·h/2`` (row j): ``dist`` (2, ·) the time part of ε1, ε2; ``ref`` the
    reference and its 4 derivatives; ``out_drive`` the reference's part of the
    controller outputs.

    Returns ``(Z, status, done)``: per step ``[x_k, w1, w4, w5]`` (the weights at
    the columns ``split.active``), the data of the step's continuous output
    (:func:`flexjoint.sim.exponential.dense_coefficients`); the status code; how
    many steps are valid.
    """
    n_steps, bound = grid.n_steps, grid.bound
    blockT, n_ctrl, n_meas, n_feat = ctrl.blockT, ctrl.n_ctrl, ctrl.n_meas, ctrl.n_feat
    Eh, E2, MR, active = split.Eh, split.E2, split.MR, split.active
    n = x0.shape[0]
    m = MR.shape[1]
    na = active.shape[0]
    Z = np.empty((n_steps, n + 3 * na))
    # W rows: w1 (the node), w2, w3, w4, w5 (the stages at c = ½, ½, 1, ½), w2 + w3
    W = np.empty((6, m))
    ehx = np.empty(n)
    e2x = np.empty(n)
    u = np.empty(n)
    work = np.empty(n_ctrl + n_meas + n_feat)
    acc = np.empty(blockT.shape[1])
    rates = np.empty(PLANT_STATES)
    x = x0.copy()
    node = np.int64(0)  # not the literal 0: that would compile a second torque
    _weights(x, node, W, node, work, acc, rates, tables, law, ctrl, split)
    status = STATUS_OK
    done = 0
    for step in range(n_steps):
        j = 2 * step
        for r in range(n):
            ehx[r] = 0.0
            e2x[r] = 0.0
        _add_product(Eh, x, n, ehx, n)
        _add_product(E2, x, n, e2x, n)
        # the stages and then the new node, through one inlined weights evaluation
        # (five inlined copies made the compile three times longer)
        for e in range(5):
            start = ehx if STAGE_FULL_STEP[e] else e2x
            for r in range(n):
                u[r] = start[r]
            for t in range(STAGE_TERMS_FROM[e], STAGE_TERMS_FROM[e + 1]):
                _add_stacked(MR, t, W, STAGE_TERM_ROW[t], active, u, n)
            if e == 4:  # the new node: check it, keep the step's output data
                status = state_status(u, bound)
                if status != STATUS_OK:
                    break
                for r in range(n):
                    Z[step, r] = x[r]
                    x[r] = u[r]
                for i in range(na):
                    Z[step, n + i] = W[0, active[i]]
                    Z[step, n + na + i] = W[3, active[i]]
                    Z[step, n + 2 * na + i] = W[4, active[i]]
                done = step + 1
            row, half_steps = STAGE_ROW[e], 1 + STAGE_FULL_STEP[e]
            _weights(u, j + half_steps, W, row, work, acc, rates, tables, law, ctrl, split)
            if e == 1:
                for c in range(m):
                    W[5, c] = W[1, c] + W[2, c]
        if status != STATUS_OK:
            break
    return Z, status, done


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def output_torques(law, out, n, feature, ref_out, out_drive_out, ctrl, tau):  # pragma: no cover
    """Complete the output samples ``out`` (rows ``[x, v_lin]``, from the continuous
    output): add the features' and the reference's part to the linear outputs
    ``v`` and put the limited torque of law ``law`` in ``tau``. One compiled loop for
    every law (``law`` a run-time value): it is cheap next to the steps.

    The four outputs the laws read are spelled out (controllers pad to four) and
    the features added in their own pass: a loop of unknown length over the outputs
    in every row measured 1.5 times slower."""
    p = out.shape[1] - n
    if ctrl.n_feat > 0:
        for o in range(out.shape[0]):
            s = np.sin(out[o, 0])
            for r in range(p):
                out[o, n + r] += feature[r] * s
    for o in range(out.shape[0]):
        v0 = out[o, n] + out_drive_out[o, 0]
        v1 = out[o, n + 1] + out_drive_out[o, 1]
        v2 = out[o, n + 2] + out_drive_out[o, 2]
        v3 = out[o, n + 3] + out_drive_out[o, 3]
        out[o, n], out[o, n + 1], out[o, n + 2], out[o, n + 3] = v0, v1, v2, v3
        for r in range(4, p):
            out[o, n + r] += out_drive_out[o, r]
        value = torque_law(
            law,
            v0,
            v1,
            v2,
            v3,
            out[o, 0],
            out[o, 1],
            out[o, 2],
            out[o, 3],
            ref_out[o, 0],
            ref_out[o, 1],
            ref_out[o, 2],
            ref_out[o, 3],
            ref_out[o, 4],
            ctrl.law_params,
        )
        tau[o] = driven(saturate(value, ctrl.tau_limit), out[o, 3], ctrl.motor)


# One compiled kernel per torque law: ``law`` is a constant inside each, so the
# other laws' branches (and unused outputs) compile away.
@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def integrate_linear(x0, grid, tables, controller, split):  # pragma: no cover - compiled
    """:func:`_integrate` for :attr:`TorqueLaw.LINEAR`."""
    return _integrate(0, x0, grid, tables, controller, split)


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def integrate_converter(x0, grid, tables, controller, split):  # pragma: no cover - compiled
    """:func:`_integrate` for :attr:`TorqueLaw.CONVERTER`."""
    return _integrate(1, x0, grid, tables, controller, split)


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def integrate_sliding(x0, grid, tables, controller, split):  # pragma: no cover - compiled
    """:func:`_integrate` for :attr:`TorqueLaw.SLIDING`."""
    return _integrate(2, x0, grid, tables, controller, split)


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def integrate_oracle(x0, grid, tables, controller, split):  # pragma: no cover - compiled
    """:func:`_integrate` for :attr:`TorqueLaw.ORACLE`."""
    return _integrate(3, x0, grid, tables, controller, split)


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST)
def integrate_estimated(x0, grid, tables, controller, split):  # pragma: no cover - compiled
    """:func:`_integrate` for :attr:`TorqueLaw.ESTIMATED`."""
    return _integrate(4, x0, grid, tables, controller, split)


KERNELS = (
    integrate_linear, integrate_converter, integrate_sliding, integrate_oracle, integrate_estimated
)
"""The kernel of each :class:`~flexjoint.control.laws.TorqueLaw`, by value."""
