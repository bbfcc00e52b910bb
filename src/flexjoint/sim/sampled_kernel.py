"""Compiled sampled-data loop: encoder readings, the digital controller, held torque.

Per sample k: the encoders read the true angles (bias, noise, quantisation,
dropouts and corrupt values from pre-drawn tables); the controller's compiled
step (the very function :meth:`DigitalController.step` calls) gives the
command; the plant (4)-(5) is integrated over the sample by ``n_sub`` RK4
steps with the torque held, through the motor lag if any, its ``sin q`` from
:func:`~flexjoint.model.sine.sine` (as the batch's lanes compute it). A DC-motor drive
turns the command into a held voltage from the backward difference of the motor
readings, smoothed by the first-order low-pass of ``[actuator] velocity_filter``,
and its back-EMF acts on the plant as motor-side damping (in the viscous gains the
engine passes).
"""

from __future__ import annotations

import numba
import numpy as np

from ..control.digital_layout import HELD_Q, HELD_THETA
from ..control.digital_step import digital_step
from ..model.sine import sine
from .integrator import STATUS_OK, saturate, state_status
from .kernel import plant_derivative as _accelerations


@numba.njit(cache=True, inline="always", error_model="numpy")
def _reading(value, bias, noise, quantum, kind, corrupt):  # pragma: no cover - compiled
    """One encoder reading (see :mod:`flexjoint.model.sensors`)."""
    if kind == 1:
        return np.nan
    if kind == 2:
        return corrupt
    y = value + bias + noise
    if quantum > 0.0:
        y = np.round(y / quantum) * quantum
    return y


@numba.njit(cache=True, error_model="numpy")
def run_sampled(x0, grid, model, sensor, lag, controller):  # pragma: no cover - compiled
    """Simulate ``n_samples`` samples; return the records and the status.

    ``grid = (n_samples, n_sub, h, bound)``; ``model = (plant, visc, coulomb,
    dist_tab)`` with ``dist_tab`` at the half steps ``j·h/2``; ``sensor = (bias (2,),
    noise (N+1, 2), kind (N+1, 2), corrupt (N+1, 2), quantum)``; ``lag =
    (tau0, factors, motor)`` with ``factors[j] = exp(−(j·h/2)/T_m)`` (all 0 without a
    lag) and ``motor = [on, b, a·V_max, T_f]`` of a DC-motor drive (zeros: none);
    ``controller`` is :meth:`DigitalController.kernel_arguments`.

    Returns ``(X, TAU, XI, READ, COMMAND, status, n_valid)``: plant state, motor
    torque just after each sample (less the back-EMF ``b·θ̇`` with a DC motor),
    the controller's discrete state before each
    update, the readings it used, its command, the status code and the number
    of valid samples.
    """
    n_samples, n_sub, h, bound = grid
    plant, visc, coulomb, dist_tab = model
    bias, noise, kind, corrupt, quantum = sensor
    tau_m, factors, motor = lag
    driven = motor[0] != 0.0
    Ts = n_sub * h
    smoothing = Ts / (motor[3] + Ts)  # the drive's velocity low-pass, 1 for none
    omega = 0.0  # the drive's motor-velocity estimate
    block, xi, scratch, tables, law, law_params, limits, memory = controller
    delay = limits[3] > 0.0
    X = np.empty((n_samples + 1, 4))
    TAU = np.empty(n_samples + 1)
    XI = np.empty((n_samples + 1, xi.shape[0]))
    READ = np.empty((n_samples + 1, 2))
    COMMAND = np.empty(n_samples + 1)
    x = x0.copy()
    tmp = np.empty(4)
    k1 = np.empty(4)
    k2 = np.empty(4)
    k3 = np.empty(4)
    k4 = np.empty(4)
    acting = 0.0  # command acting before the first sample (motor at rest)
    theta_before = 0.0
    for k in range(n_samples + 1):
        for i in range(4):
            X[k, i] = x[i]
        for i in range(xi.shape[0]):
            XI[k, i] = xi[i]
        q_read = _reading(x[0], bias[0], noise[k, 0], quantum, kind[k, 0], corrupt[k, 0])
        theta_read = _reading(x[1], bias[1], noise[k, 1], quantum, kind[k, 1], corrupt[k, 1])
        command = digital_step(
            q_read, theta_read, k, block, xi, scratch, tables, law, law_params, limits, memory
        )
        READ[k, 0] = memory[HELD_Q]
        READ[k, 1] = memory[HELD_THETA]
        COMMAND[k] = command
        if not delay:
            acting = command
        held = acting
        if driven:  # V = (τ + b·ω̂)/a clipped, ω̂ the readings' filtered difference
            if k > 0:
                omega += smoothing * ((READ[k, 1] - theta_before) / Ts - omega)
            held = saturate(acting + motor[1] * omega, motor[2])
            theta_before = READ[k, 1]
        # motor torque over the sample: tau_m(s) = held + (tau_m0 − held)·factors
        gap = tau_m - held
        TAU[k] = held + gap * factors[0]
        if driven:
            TAU[k] -= motor[1] * x[3]
        if k == n_samples:
            break
        base = 2 * n_sub * k
        for sub in range(n_sub):
            j = 2 * sub
            tau_start = held + gap * factors[j]
            _accelerations(x, tau_start, base + j, plant, visc, coulomb, dist_tab, k1,
                           sine(x[0]))  # fmt: skip
            for i in range(4):
                tmp[i] = x[i] + 0.5 * h * k1[i]
            tau_half = held + gap * factors[j + 1]
            _accelerations(tmp, tau_half, base + j + 1, plant, visc, coulomb, dist_tab, k2,
                           sine(tmp[0]))  # fmt: skip
            for i in range(4):
                tmp[i] = x[i] + 0.5 * h * k2[i]
            _accelerations(tmp, tau_half, base + j + 1, plant, visc, coulomb, dist_tab, k3,
                           sine(tmp[0]))  # fmt: skip
            for i in range(4):
                tmp[i] = x[i] + h * k3[i]
            tau_end = held + gap * factors[j + 2]
            _accelerations(tmp, tau_end, base + j + 2, plant, visc, coulomb, dist_tab, k4,
                           sine(tmp[0]))  # fmt: skip
            for i in range(4):
                x[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        tau_m = held + gap * factors[2 * n_sub]
        if delay:
            acting = command
        status = state_status(x, bound)
        if status != STATUS_OK:
            return X, TAU, XI, READ, COMMAND, status, k + 1
    return X, TAU, XI, READ, COMMAND, STATUS_OK, n_samples + 1
