"""The compiled pieces the engines share: the divergence check, the torque limiter and
the sum of the step coefficients' Chebyshev series.

The single-run and batch kernels step the exponential Runge–Kutta method of
:mod:`flexjoint.sim.exponential`; the sampled-data kernel steps the plant alone
(four states, a held torque) by classical RK4 with its stage loops written out.
"""

from __future__ import annotations

import numba
import numba.extending
import numpy as np

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_BOUND = 2
PLANT_STATES = 4
"""q, θ, q̇, θ̇: the states the divergence bound applies to."""

# The stages of an exponential RK step (Hochbruck–Ostermann, five stages; the
# fifth is the new node), as both kernels step it: stage e starts from e^{hL}x
# (STAGE_FULL_STEP[e] = 1, at c = 1) or e^{hL/2}x (at c = ½), adds the terms
# (h·a_t·R)ᵀ W[STAGE_TERM_ROW[t]] for t in STAGE_TERMS_FROM[e]:STAGE_TERMS_FROM[e + 1],
# and its weights go to W row STAGE_ROW[e]. W rows: w1 (the node), w2, w3, w4, w5,
# w2 + w3. Tables, not branches with constant indices: numba compiles a callee
# once per constant argument (eleven products instead of one).
STAGE_FULL_STEP = (0, 0, 1, 0, 1)
STAGE_ROW = (1, 2, 3, 4, 0)
STAGE_TERMS_FROM = (0, 1, 3, 5, 8, 11)
STAGE_TERM_ROW = (0, 0, 1, 0, 5, 0, 5, 3, 0, 3, 4)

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


@numba.njit(cache=True, inline="always", error_model="numpy")
def driven(tau, theta_dot, motor):  # pragma: no cover - compiled
    """The torque a DC-motor drive applies for the command ``tau`` at motor velocity
    ``theta_dot`` (known exactly here: the continuous engines' sensors are ideal):
    ``clip(τ + b·θ̇, ±a·V_max) − b·θ̇`` with ``motor = [on, b, a·V_max, T_f]``
    (:class:`~flexjoint.model.actuator.DCMotor`); ``tau`` itself without a motor."""
    if motor[0] == 0.0:
        return tau
    emf = motor[1] * theta_dot
    return saturate(tau + emf, motor[2]) - emf


@numba.njit(cache=True, inline="always", error_model="numpy")
def coulomb_link(coulomb, q_dot):  # pragma: no cover - compiled
    """ε1's Coulomb friction ``c·tanh(q̇/w)`` of ``coulomb = [c_link, c_motor, 1/w_link,
    1/w_motor]`` (:meth:`~flexjoint.model.disturbance.Disturbances.coulomb_vector`)."""
    return coulomb[0] * np.tanh(q_dot * coulomb[2])


@numba.njit(cache=True, inline="always", error_model="numpy")
def coulomb_motor(coulomb, theta_dot):  # pragma: no cover - compiled
    """ε2's Coulomb friction ``c·tanh(θ̇/w)``, as :func:`coulomb_link`."""
    return coulomb[1] * np.tanh(theta_dot * coulomb[3])


def with_coulomb(coulomb, eps_link, eps_motor, q_dot, theta_dot, row=0):  # pragma: no cover
    """``(ε1, ε2)`` plus the Coulomb friction of ``coulomb`` (as :func:`coulomb_link`; an
    arm's (n, 4) table at joint ``row``), or unchanged for ``coulomb=None``: compiled
    only (:func:`_with_coulomb`)."""
    raise NotImplementedError("with_coulomb is compiled only: call it from a kernel")


@numba.extending.overload(with_coulomb, inline="always")
def _with_coulomb(coulomb, eps_link, eps_motor, q_dot, theta_dot, row=0):  # pragma: no cover
    # A plant without Coulomb friction passes None and compiles no friction code at all:
    # a branch on zero widths, never taken, made the single-run kernel 2.6 times slower
    # (0.95 against 0.37 ms a paper-position run, measured), though batches did not slow.
    if isinstance(coulomb, numba.types.NoneType):
        return lambda coulomb, eps_link, eps_motor, q_dot, theta_dot, row=0: (eps_link,
                                                                              eps_motor)
    if coulomb.ndim == 2:  # an arm's joints, one row each (indexed: a slice costs a count)

        def joint(coulomb, eps_link, eps_motor, q_dot, theta_dot, row=0):
            if coulomb[row, 2] != 0.0:
                eps_link += coulomb[row, 0] * np.tanh(q_dot * coulomb[row, 2])
            if coulomb[row, 3] != 0.0:
                eps_motor += coulomb[row, 1] * np.tanh(theta_dot * coulomb[row, 3])
            return eps_link, eps_motor

        return joint

    def friction(coulomb, eps_link, eps_motor, q_dot, theta_dot, row=0):
        if coulomb[2] != 0.0:
            eps_link += coulomb_link(coulomb, q_dot)
        if coulomb[3] != 0.0:
            eps_motor += coulomb_motor(coulomb, theta_dot)
        return eps_link, eps_motor

    return friction


# fastmath=False said explicitly: numba compiles a callee with its caller's fast-math
# flags unless the callee sets its own, so the batch kernel's contract flag would give
# it fused multiply-adds, and whichever caller compiled it first would decide the
# single run's numbers too (measured: q of paper-position 1.4e-12 rad apart)
@numba.njit(cache=True, error_model="numpy", fastmath=False)
def series_sum(cheb, unscale, s, low, high, out):  # pragma: no cover - compiled
    """``out = unscale · Σ_d T_d(u) cheb[d]`` at ``u = (2s − low − high)/(high − low)``:
    the step coefficients at ``s`` from their Chebyshev series. One compiled source
    (no fast-math, whoever calls it first) for the single run and every batch lane, so
    both read the same numbers to the last bit."""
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
