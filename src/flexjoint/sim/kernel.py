"""Compiled fixed-step RK4 kernel of plant (4)-(5) + a "linear part + converter" controller.

The plant and converter sources are the same functions the rest of the
package uses, compiled here with numba; the controller's linear part arrives
as the dense transposed block matrix ``[[A, B], [C, 0]]ᵀ``. The reference's
contribution to the controller derivative and the time part of the
disturbances are tabulated at every half step, so any reference or
disturbance runs at compiled speed.
"""

from __future__ import annotations

import numba
import numpy as np

from ..control.converter import converter_torque
from ..model.plant import plant_accelerations

_plant = numba.njit(cache=True, inline="always", error_model="numpy")(plant_accelerations)
_converter = numba.njit(cache=True, inline="always", error_model="numpy")(converter_torque)

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_BOUND = 2

PLANT_STATES = 4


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
def _derivative(x, j, out, work, model):  # pragma: no cover - compiled
    """Closed-loop derivative at state ``x`` and half-step index ``j`` into ``out``."""
    plant, visc, dist_tab, ref_tab, drive, blockT, acc, n_ctrl, conv, tau_limit = model
    q = x[0]
    theta = x[1]
    q_dot = x[2]
    theta_dot = x[3]
    for i in range(n_ctrl):
        work[i] = x[PLANT_STATES + i]
    work[n_ctrl] = q  # the controller reads the measured angle only
    # acc = blockT.T @ work: rows 0..n_ctrl-1 are the controller derivative, then
    # u_e, z2, z3, δ̃
    _block_product(blockT, work, n_ctrl + 1, 0, n_ctrl + 3, acc)
    for row in range(n_ctrl):
        out[PLANT_STATES + row] = acc[row] + drive[j, row]
    tau = _converter(
        acc[n_ctrl],
        q,
        theta,
        acc[n_ctrl + 1],
        acc[n_ctrl + 2],
        ref_tab[0, j],
        ref_tab[1, j],
        conv[0],
        conv[1],
        conv[2],
        conv[3],
    )
    tau = min(max(tau, -tau_limit), tau_limit)
    eps_link = dist_tab[0, j] + visc[0, 0] * q_dot + visc[0, 1] * theta_dot
    eps_motor = dist_tab[1, j] + visc[1, 0] * q_dot + visc[1, 1] * theta_dot
    q_ddot, theta_ddot = _plant(
        q, theta, tau, eps_link, eps_motor, plant[0], plant[1], plant[2], plant[3]
    )
    out[0] = q_dot
    out[1] = theta_dot
    out[2] = q_ddot
    out[3] = theta_ddot


@numba.njit(cache=True, inline="always", error_model="numpy")
def _emit(o, ref_out, Y, TAU, DTIL, blockT, acc, n_ctrl, conv, tau_limit):
    """Complete output sample ``o`` from its state ``Y[o]``: torque and δ̃."""
    # output rows read controller states only: the state columns suffice
    _block_product(blockT, Y[o, PLANT_STATES:], n_ctrl, n_ctrl, n_ctrl + 4, acc)
    tau = _converter(
        acc[n_ctrl],
        Y[o, 0],
        Y[o, 1],
        acc[n_ctrl + 1],
        acc[n_ctrl + 2],
        ref_out[0, o],
        ref_out[1, o],
        conv[0],
        conv[1],
        conv[2],
        conv[3],
    )
    TAU[o] = min(max(tau, -tau_limit), tau_limit)
    DTIL[o] = acc[n_ctrl + 3]


@numba.njit(cache=True, error_model="numpy")
def integrate(
    x0,
    h,
    n_steps,
    up,
    down,
    n_out,
    plant,
    visc,
    dist_tab,
    ref_tab,
    drive,
    ref_out,
    blockT,
    n_ctrl,
    conv,
    tau_limit,
    bound,
):  # pragma: no cover - compiled
    """Classical RK4 with step ``h``; outputs on the grid ``o · h · down / up``.

    ``dist_tab`` and ``ref_tab`` (rows q̈_d, q_d⁽⁴⁾) hold the time-only inputs at
    the half steps ``j·h/2``, ``drive[j]`` the reference's contribution ``B_r r(t_j)`` to the
    controller derivative (so the kernel multiplies only the ``[x; q]`` columns
    of ``blockT``); ``ref_out`` holds q̈_d, q_d⁽⁴⁾ at the output samples. Between RK4
    nodes the outputs are cubic Hermite interpolants (exact at the nodes).

    Returns ``(Y, TAU, DTIL, status, n_emitted)``: states, torque and δ̃ at the
    output samples, the status code, and how many samples are valid.
    """
    n = x0.shape[0]
    Y = np.empty((n_out + 1, n))
    TAU = np.empty(n_out + 1)
    DTIL = np.empty(n_out + 1)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    x_new = np.empty(n)
    work = np.empty(n_ctrl + 1)
    acc = np.empty(blockT.shape[1])
    x = x0.copy()
    model = (plant, visc, dist_tab, ref_tab, drive, blockT, acc, n_ctrl, conv, tau_limit)
    _derivative(x, 0, k1, work, model)
    for i in range(n):
        Y[0, i] = x[i]
    _emit(0, ref_out, Y, TAU, DTIL, blockT, acc, n_ctrl, conv, tau_limit)
    o = 1
    half = 0.5 * h
    for step in range(n_steps):
        j = 2 * step
        for i in range(n):
            tmp[i] = x[i] + half * k1[i]
        _derivative(tmp, j + 1, k2, work, model)
        for i in range(n):
            tmp[i] = x[i] + half * k2[i]
        _derivative(tmp, j + 1, k3, work, model)
        for i in range(n):
            tmp[i] = x[i] + h * k3[i]
        _derivative(tmp, j + 2, k4, work, model)
        status = STATUS_OK
        for i in range(n):
            x_new[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
            if not np.isfinite(x_new[i]):
                status = STATUS_NONFINITE
        for i in range(PLANT_STATES):
            if status == STATUS_OK and abs(x_new[i]) > bound:
                status = STATUS_BOUND
        if status != STATUS_OK:
            return Y, TAU, DTIL, status, o
        _derivative(x_new, j + 2, k4, work, model)  # k4 now holds f at the new node
        # outputs in (t_k, t_k+1]: o·down/up in units of h, s = position inside the step
        while o <= n_out and o * down <= (step + 1) * up:
            s = (o * down - step * up) / up
            h00 = (1.0 + 2.0 * s) * (1.0 - s) ** 2
            h10 = s * (1.0 - s) ** 2 * h
            h01 = s * s * (3.0 - 2.0 * s)
            h11 = s * s * (s - 1.0) * h
            for i in range(n):
                Y[o, i] = h00 * x[i] + h10 * k1[i] + h01 * x_new[i] + h11 * k4[i]
            _emit(o, ref_out, Y, TAU, DTIL, blockT, acc, n_ctrl, conv, tau_limit)
            o += 1
        for i in range(n):
            x[i] = x_new[i]
            k1[i] = k4[i]
    return Y, TAU, DTIL, STATUS_OK, o
