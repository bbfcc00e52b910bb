"""The compiled pieces every engine's RK4 shares: a stage, the step's update, the
divergence check and the torque limiter (inlined into each kernel).

Each kernel keeps only its own derivative (one run, lanes of runs, or the plant
under a held torque) and the order of the four stages around it. The
sampled-data kernel, whose plant-only state has four entries, writes its stage
and update loops out and shares the check: called through these functions its
1 kHz run measured 15 % slower, interleaved with the earlier kernel.
"""

from __future__ import annotations

import numba
import numpy as np

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_BOUND = 2
PLANT_STATES = 4
"""q, θ, q̇, θ̇: the states the divergence bound applies to."""

_inline = numba.njit(cache=True, error_model="numpy")
# Compiled as functions that LLVM inlines: numba's own inlining (inline="always")
# of the stage loop made the single-run kernel twice as slow (measured).


@_inline
def stage(x, k, a, out, n):  # pragma: no cover - compiled
    """``out[:n] = x + a·k``: the argument of an RK4 stage (flat arrays; ``n`` given so
    that a caller with a constant size gets an unrolled loop)."""
    for i in range(n):
        out[i] = x[i] + a * k[i]


@_inline
def rk4_update(x, k1, k2, k3, k4, h, out, n):  # pragma: no cover - compiled
    """``out[:n] = x + h/6 (k1 + 2 k2 + 2 k3 + k4)``: classical RK4's step (flat arrays)."""
    for i in range(n):
        out[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@_inline
def state_status(x, bound):  # pragma: no cover - compiled
    """:data:`STATUS_NONFINITE` if a state is not finite, :data:`STATUS_BOUND` if a plant
    state (the first four) exceeds ``bound`` in magnitude, else :data:`STATUS_OK`."""
    status = STATUS_OK
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            status = STATUS_NONFINITE
    for i in range(PLANT_STATES):
        if status == STATUS_OK and abs(x[i]) > bound:
            status = STATUS_BOUND
    return status


@_inline
def saturate(value, limit):  # pragma: no cover - compiled
    """``value`` clipped to ``[−limit, limit]``: the actuator's torque limit."""
    return min(max(value, -limit), limit)


@numba.njit(cache=True, error_model="numpy")
def series_sum(cheb, unscale, s, low, high, out):  # pragma: no cover - compiled
    """``out = unscale · Σ_d T_d(u) cheb[d]`` at ``u = (2s − low − high)/(high − low)``:
    the step coefficients at ``s`` from their Chebyshev series. One compiled source
    (no fast-math) for the single run and every batch lane, so both read the same
    numbers to the last bit."""
    terms, size = cheb.shape
    u = 0.0 if high <= low else (2.0 * s - low - high) / (high - low)
    t_prev, t = 1.0, u
    for p in range(size):
        out[p] = cheb[0, p]
    for d in range(1, terms):
        for p in range(size):
            out[p] += t * cheb[d, p]
        t_prev, t = t, 2.0 * u * t - t_prev
    for p in range(size):
        out[p] *= unscale[p]
