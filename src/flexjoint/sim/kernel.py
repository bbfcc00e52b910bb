"""Compiled fixed-step RK4 kernel of plant (4)-(5) under any :class:`Controller`.

The plant source is the function the rest of the package uses, compiled here
with numba; the controller arrives as the dense transposed block matrix
``[[A, B_y], [C, D_y]]ᵀ`` plus its torque law. The reference's contribution to
the controller derivative and outputs, the reference itself and the time
part of the disturbances are tabulated at every half step, so any reference
or disturbance runs at compiled speed.
"""

from __future__ import annotations

import numba
import numpy as np

from ..control.laws import torque_law
from ..model.plant import plant_accelerations
from .integrator import (
    PLANT_STATES,
    STATUS_BOUND,
    STATUS_NONFINITE,
    STATUS_OK,
    rk4_update,
    saturate,
    stage,
    state_status,
)

_plant = numba.njit(cache=True, inline="always", error_model="numpy")(plant_accelerations)

__all__ = ["KERNELS", "PLANT_STATES", "STATUS_BOUND", "STATUS_NONFINITE", "STATUS_OK"]


@numba.njit(cache=True, inline="always", error_model="numpy")
def plant_derivative(x, tau, j, plant, visc, dist_tab, out):  # pragma: no cover - compiled
    """``out[:4] = d/dt [q, θ, q̇, θ̇]`` at state ``x``, torque ``tau``, table row ``j``."""
    eps_link = dist_tab[0, j] + visc[0, 0] * x[2] + visc[0, 1] * x[3]
    eps_motor = dist_tab[1, j] + visc[1, 0] * x[2] + visc[1, 1] * x[3]
    q_ddot, theta_ddot = _plant(
        x[0], x[1], tau, eps_link, eps_motor, plant[0], plant[1], plant[2], plant[3]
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


@numba.njit(cache=True, inline="always", error_model="numpy")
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
    return saturate(tau, ctrl.tau_limit)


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
def _derivative(x, j, out, work, acc, tables, law, ctrl):  # pragma: no cover - compiled
    """Closed-loop derivative at state ``x`` and half-step index ``j`` into ``out``."""
    plant, visc, dist_tab, ref_tab = tables.plant, tables.visc, tables.dist, tables.ref
    drive, out_drive = tables.drive, tables.out_drive
    blockT, n_ctrl, n_meas, n_feat = ctrl.blockT, ctrl.n_ctrl, ctrl.n_meas, ctrl.n_feat
    b_tau = ctrl.b_tau
    _load(x, work, n_ctrl, n_meas, n_feat)
    _block_product(blockT, work, n_ctrl + n_meas + n_feat, 0, blockT.shape[1], acc)
    tau = _torque(x[0], x[1], x[2], x[3], acc, out_drive, ref_tab, j, law, ctrl)
    for row in range(n_ctrl):
        out[PLANT_STATES + row] = acc[row] + drive[j, row] + b_tau[row] * tau
    plant_derivative(x, tau, j, plant, visc, dist_tab, out)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _emit(o, Y, TAU, V, work, acc, ref_out, out_drive_out, law, ctrl):  # pragma: no cover
    """Complete output sample ``o`` from its state ``Y[o]``: torque and linear outputs."""
    blockT, n_ctrl, n_meas, n_feat = ctrl.blockT, ctrl.n_ctrl, ctrl.n_meas, ctrl.n_feat
    for i in range(n_ctrl):  # indexed, not sliced (a slice costs a reference count)
        work[i] = Y[o, PLANT_STATES + i]
    for i in range(n_meas):
        work[n_ctrl + i] = Y[o, i]
    if n_feat > 0:
        work[n_ctrl + n_meas] = np.sin(Y[o, 0])
    _block_product(blockT, work, n_ctrl + n_meas + n_feat, n_ctrl, blockT.shape[1], acc)
    TAU[o] = _torque(
        Y[o, 0], Y[o, 1], Y[o, 2], Y[o, 3], acc, out_drive_out, ref_out, o, law, ctrl
    )
    for r in range(V.shape[1]):
        V[o, r] = acc[n_ctrl + r] + out_drive_out[o, r]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _integrate(law, x0, grid, tables, ctrl):  # pragma: no cover - compiled
    """Classical RK4 with step ``h``; outputs on the grid ``o · h · down / up``.

    ``grid``, ``tables`` and ``ctrl`` are the named tuples
    :class:`~flexjoint.sim.common.ContinuousGrid`,
    :class:`~flexjoint.sim.common.ContinuousTables` and
    :class:`~flexjoint.sim.common.KernelController`. Tables at the half steps
    ``j·h/2`` (row j): ``dist`` (2, ·) the time part of ε1, ε2; ``ref`` the
    reference and its 4 derivatives; ``drive`` and ``out_drive`` the reference's
    part of the controller derivative and of its outputs. ``ref_out`` and
    ``out_drive_out`` hold the same at the output samples. Between RK4 nodes the
    outputs are cubic Hermite interpolants (exact at the nodes); torque and
    outputs are re-evaluated there.

    Returns ``(Y, TAU, V, status, n_emitted)``: states, torque and linear
    outputs at the output samples, the status code, and how many are valid.
    """
    h, n_steps, up, down, n_out, bound = (
        grid.step, grid.n_steps, grid.up, grid.down, grid.n_out, grid.bound
    )
    ref_out, out_drive_out = tables.ref_out, tables.out_drive_out
    blockT, n_ctrl, n_meas, n_feat = ctrl.blockT, ctrl.n_ctrl, ctrl.n_meas, ctrl.n_feat
    n = x0.shape[0]
    p = blockT.shape[1] - n_ctrl
    Y = np.empty((n_out + 1, n))
    TAU = np.empty(n_out + 1)
    V = np.empty((n_out + 1, p))
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    x_new = np.empty(n)
    work = np.empty(n_ctrl + n_meas + n_feat)
    acc = np.empty(blockT.shape[1])
    x = x0.copy()
    _derivative(x, 0, k1, work, acc, tables, law, ctrl)
    for i in range(n):
        Y[0, i] = x[i]
    _emit(0, Y, TAU, V, work, acc, ref_out, out_drive_out, law, ctrl)
    o = 1
    half = 0.5 * h
    for step in range(n_steps):
        j = 2 * step
        stage(x, k1, half, tmp, n)
        _derivative(tmp, j + 1, k2, work, acc, tables, law, ctrl)
        stage(x, k2, half, tmp, n)
        _derivative(tmp, j + 1, k3, work, acc, tables, law, ctrl)
        stage(x, k3, h, tmp, n)
        _derivative(tmp, j + 2, k4, work, acc, tables, law, ctrl)
        rk4_update(x, k1, k2, k3, k4, h, x_new, n)
        status = state_status(x_new, bound)
        if status != STATUS_OK:
            return Y, TAU, V, status, o
        _derivative(x_new, j + 2, k4, work, acc, tables, law, ctrl)  # k4 = f at the new node
        # outputs in (t_k, t_k+1]: o·down/up in units of h, s = position inside the step
        while o <= n_out and o * down <= (step + 1) * up:
            s = (o * down - step * up) / up
            h00 = (1.0 + 2.0 * s) * (1.0 - s) ** 2
            h10 = s * (1.0 - s) ** 2 * h
            h01 = s * s * (3.0 - 2.0 * s)
            h11 = s * s * (s - 1.0) * h
            for i in range(n):
                Y[o, i] = h00 * x[i] + h10 * k1[i] + h01 * x_new[i] + h11 * k4[i]
            _emit(o, Y, TAU, V, work, acc, ref_out, out_drive_out, law, ctrl)
            o += 1
        for i in range(n):
            x[i] = x_new[i]
            k1[i] = k4[i]
    return Y, TAU, V, STATUS_OK, o


# One compiled kernel per torque law: ``law`` is a constant inside each, so the
# other laws' branches (and unused outputs) compile away.
@numba.njit(cache=True, error_model="numpy")
def integrate_linear(x0, grid, tables, controller):  # pragma: no cover - compiled
    """:func:`_integrate` for :attr:`TorqueLaw.LINEAR`."""
    return _integrate(0, x0, grid, tables, controller)


@numba.njit(cache=True, error_model="numpy")
def integrate_converter(x0, grid, tables, controller):  # pragma: no cover - compiled
    """:func:`_integrate` for :attr:`TorqueLaw.CONVERTER`."""
    return _integrate(1, x0, grid, tables, controller)


@numba.njit(cache=True, error_model="numpy")
def integrate_sliding(x0, grid, tables, controller):  # pragma: no cover - compiled
    """:func:`_integrate` for :attr:`TorqueLaw.SLIDING`."""
    return _integrate(2, x0, grid, tables, controller)


@numba.njit(cache=True, error_model="numpy")
def integrate_oracle(x0, grid, tables, controller):  # pragma: no cover - compiled
    """:func:`_integrate` for :attr:`TorqueLaw.ORACLE`."""
    return _integrate(3, x0, grid, tables, controller)


KERNELS = (integrate_linear, integrate_converter, integrate_sliding, integrate_oracle)
"""The kernel of each :class:`~flexjoint.control.laws.TorqueLaw`, by value."""
