"""The compiled pieces the engines share: the divergence check, the torque limiter and
the sum of the step coefficients' Chebyshev series.

The single-run and batch kernels step the exponential Runge–Kutta method of
:mod:`flexjoint.sim.exponential`; the sampled-data kernel steps the plant alone
(four states, a held torque) by classical RK4 with its stage loops written out.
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
# compiled as functions that LLVM inlines: numba's own inlining (inline="always")
# made the kernels slower to run and to compile (measured)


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
