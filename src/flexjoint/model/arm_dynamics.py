"""Closed-form dynamics of the planar n-link arm in absolute link angles.

With ``φ = S q`` (``S`` lower-triangular ones: ``φ_k = q_1 + … + q_k``) and
the constants ``(H, G, Ic)`` of :meth:`ArmParameters.dynamics_coefficients`,
Lagrange's equations in φ are

    Q_k = Σ_n [H_kn cos(φ_k − φ_n) φ̈_n + H_kn sin(φ_k − φ_n) φ̇_n²]
          + Ic_k φ̈_k + g G_k sin φ_k,

and the joint torques are ``Sᵀ Q``. So ``M(q) = Sᵀ M_φ(φ) S`` and the inverse
dynamics ``h(q, q̇, q̈) = M q̈ + c + g`` is one pass over the pairs (k, n).
Written as plain loops so one source serves numpy callers and the compiled
kernels (``numba.njit``); checked against an independent symbolic
Euler–Lagrange derivation in the tests.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .._compiled import jit, leaf_jit

Array = NDArray[np.float64]


@leaf_jit
def absolute_into(q: Array, out: Array) -> None:
    """``out = S q``: absolute link angles from relative joint angles (cumulative sum)."""
    total = 0.0
    for k in range(q.shape[0]):
        total += q[k]
        out[k] = total


@jit
def absolute(q: Array) -> Array:
    """``φ = S q``: absolute link angles from relative joint angles (cumulative sum)."""
    out = np.empty_like(q)
    absolute_into(q, out)
    return out


@leaf_jit
def to_joints_inplace(Q: Array) -> None:
    """``Q ← Sᵀ Q``: generalised forces on absolute angles to joint torques."""
    total = 0.0
    for k in range(Q.shape[0] - 1, -1, -1):
        total += Q[k]
        Q[k] = total


@jit
def to_joints(Q: Array) -> Array:
    """``Sᵀ Q``: generalised forces on absolute angles to joint torques (reverse cumulative sum)."""
    out = Q.copy()
    to_joints_inplace(out)
    return out


@leaf_jit
def trig_into(phi: Array, sc: Array, pairs: Array) -> None:
    """The sines and cosines the dynamics read, at absolute angles ``phi``:
    ``sc[0] = sin φ``, ``sc[1] = cos φ``, ``pairs[0, k, m] = sin(φ_k − φ_m)``,
    ``pairs[1, k, m] = cos(φ_k − φ_m)``.

    Each pair is evaluated once, for ``k > m``, and mirrored: ``φ_m − φ_k`` is exactly
    ``−(φ_k − φ_m)`` in floating point and libm's sine and cosine are odd and even to
    the bit, so the table holds what a call per entry would return (the tests compare
    with direct evaluation). For n links: ``2n + n(n − 1)`` calls instead of up to
    ``2n + 2n²`` per function."""
    n = phi.shape[0]
    for k in range(n):
        sc[0, k] = np.sin(phi[k])
        sc[1, k] = np.cos(phi[k])
        pairs[0, k, k] = 0.0
        pairs[1, k, k] = 1.0
        for m in range(k):
            d = phi[k] - phi[m]
            sd, cd = np.sin(d), np.cos(d)
            pairs[0, k, m] = sd
            pairs[0, m, k] = -sd
            pairs[1, k, m] = cd
            pairs[1, m, k] = cd


@jit
def trig(q: Array) -> tuple[Array, Array]:
    """:func:`trig_into`'s tables at joint angles ``q`` (rad): ``(sc, pairs)``."""
    n = q.shape[0]
    sc = np.empty((2, n))
    pairs = np.empty((2, n, n))
    trig_into(absolute(q), sc, pairs)
    return sc, pairs


@leaf_jit
def mass_matrix_into(pairs: Array, H: Array, Ic: Array, out: Array) -> None:
    """``out = M = Sᵀ M_φ S``, kg·m², with ``M_φ,kn = H_kn cos(φ_k − φ_n) + δ_kn Ic_k``
    (``pairs`` of :func:`trig_into`)."""
    n = pairs.shape[1]
    cd = pairs[1]
    for k in range(n):
        for m in range(n):
            out[k, m] = H[k, m] * cd[k, m]
        out[k, k] += Ic[k]
    # Sᵀ X S: reverse cumulative sums along both axes
    for k in range(n - 2, -1, -1):
        for m in range(n):
            out[k, m] += out[k + 1, m]
    for m in range(n - 2, -1, -1):
        for k in range(n):
            out[k, m] += out[k, m + 1]
    for k in range(n):  # exactly symmetric: the two sums round differently
        for m in range(k):
            out[k, m] = out[m, k]


@jit
def mass_matrix(q: Array, H: Array, Ic: Array) -> Array:
    """``M(q)``, kg·m², at joint angles ``q`` (rad)."""
    n = q.shape[0]
    out = np.empty((n, n))
    mass_matrix_into(trig(q)[1], H, Ic, out)
    return out


@leaf_jit
def inverse_dynamics_into(
    sc: Array, pairs: Array, w: Array, a: Array, H: Array, G: Array, Ic: Array, g: float,
    out: Array,
) -> None:
    """``out = h``, N·m, from the trigonometric tables of the absolute angles
    (:func:`trig_into`) and the absolute velocities and accelerations ``φ̇, φ̈``."""
    n = w.shape[0]
    sd, cd = pairs[0], pairs[1]
    for k in range(n):
        total = Ic[k] * a[k] + g * G[k] * sc[0, k]
        for m in range(n):
            total += H[k, m] * (cd[k, m] * a[m] + sd[k, m] * w[m] * w[m])
        out[k] = total
    to_joints_inplace(out)


@jit
def inverse_dynamics(
    q: Array, q1: Array, q2: Array, H: Array, G: Array, Ic: Array, g: float
) -> Array:
    """``h = M(q) q̈ + c(q, q̇) + g(q)``, N·m: joint torques that produce ``q̈``."""
    out = np.empty_like(q)
    sc, pairs = trig(q)
    inverse_dynamics_into(sc, pairs, absolute(q1), absolute(q2), H, G, Ic, g, out)
    return out


@leaf_jit
def inverse_dynamics_rate_into(
    sc: Array, pairs: Array, w: Array, a: Array, j: Array, H: Array, G: Array, Ic: Array,
    g: float, out: Array,
) -> None:
    """``out = dh/dt``, N·m/s, from the tables of the absolute angles and their first
    three derivatives."""
    n = w.shape[0]
    for k in range(n):
        total = Ic[k] * j[k] + g * G[k] * sc[1, k] * w[k]
        for m in range(n):
            d1 = w[k] - w[m]
            sd, cd = pairs[0, k, m], pairs[1, k, m]
            total += H[k, m] * (
                -sd * d1 * a[m] + cd * j[m] + cd * d1 * w[m] * w[m] + 2.0 * sd * w[m] * a[m]
            )
        out[k] = total
    to_joints_inplace(out)


@jit
def inverse_dynamics_rate(
    q: Array, q1: Array, q2: Array, q3: Array, H: Array, G: Array, Ic: Array, g: float
) -> Array:
    """``dh/dt``, N·m/s, along a motion with derivatives ``q̇, q̈, q⁽³⁾``: what the
    motor-angle feed-forward ``θ̇_d = q̇_d + K⁻¹ ḣ`` needs."""
    out = np.empty_like(q)
    sc, pairs = trig(q)
    inverse_dynamics_rate_into(sc, pairs, absolute(q1), absolute(q2), absolute(q3), H, G, Ic,
                               g, out)
    return out


@leaf_jit
def static_rate_into(
    sc: Array, pairs: Array, w: Array, a: Array, H: Array, G: Array, g: float, out: Array
) -> None:
    """``out = d/dt [M(q) q̈ + g(q)]`` along ``φ̇ = w`` with the accelerations ``a`` held,
    N·m/s, from the tables of the absolute angles, the absolute velocities and
    accelerations (no Coriolis terms)."""
    n = w.shape[0]
    sd = pairs[0]
    for k in range(n):
        total = g * G[k] * sc[1, k] * w[k]
        for m in range(n):
            total -= H[k, m] * sd[k, m] * (w[k] - w[m]) * a[m]
        out[k] = total
    to_joints_inplace(out)


@jit
def static_rate(q: Array, q1: Array, q2: Array, H: Array, G: Array, g: float) -> Array:
    """``d/dt [M(q) q̈ + g(q)]`` at joint angles ``q``, velocities ``q̇`` and accelerations
    ``q̈`` held fixed, N·m/s: what the rate of ``M⁻¹(K(θ − q) − g)`` needs."""
    out = np.empty_like(q)
    sc, pairs = trig(q)
    static_rate_into(sc, pairs, absolute(q1), absolute(q2), H, G, g, out)
    return out


@leaf_jit
def jerk_terms_into(
    sc: Array, pairs: Array, w: Array, a: Array, j: Array, H: Array, G: Array, g: float,
    out: Array,
) -> None:
    """``out = Ξ``, N·m, from the tables of the absolute angles and their first three
    derivatives."""
    n = w.shape[0]
    for k in range(n):
        s, c = sc[0, k], sc[1, k]
        total = g * G[k] * (c * a[k] - s * w[k] * w[k])
        for m in range(n):
            d1 = w[k] - w[m]
            d2 = a[k] - a[m]
            sd, cd = pairs[0, k, m], pairs[1, k, m]
            c1 = -sd * d1
            c2 = -cd * d1 * d1 - sd * d2
            s1 = cd * d1
            s2 = -sd * d1 * d1 + cd * d2
            total += H[k, m] * (
                c2 * a[m]
                + 2.0 * c1 * j[m]
                + s2 * w[m] * w[m]
                + 4.0 * s1 * w[m] * a[m]
                + sd * (2.0 * a[m] * a[m] + 2.0 * w[m] * j[m])
            )
        out[k] = total
    to_joints_inplace(out)


@jit
def jerk_terms(
    q: Array, q1: Array, q2: Array, q3: Array, H: Array, G: Array, g: float
) -> Array:
    """``Ξ = d²h/dt² − M(q) q⁽⁴⁾``, N·m: the part of ``ḧ`` that ``q⁽⁴⁾`` does not enter.

    The arm's analogue of the paper's ``−J ξ`` in (15): for one link it is
    ``mgL(q̈ cos q − q̇² sin q)``. Needs q̇, q̈ and q⁽³⁾ (the tracker's z2..z4).
    """
    out = np.empty_like(q)
    sc, pairs = trig(q)
    jerk_terms_into(sc, pairs, absolute(q1), absolute(q2), absolute(q3), H, G, g, out)
    return out


@jit
def link_accelerations(
    q: Array, q1: Array, link_torque: Array, H: Array, G: Array, Ic: Array, g: float
) -> Array:
    """``q̈ = M(q)⁻¹ (link_torque − c − g)``, rad/s², with ``link_torque = ε1 − K(q − θ)``."""
    bias = inverse_dynamics(q, q1, np.zeros_like(q), H, G, Ic, g)
    out: Array = np.linalg.solve(mass_matrix(q, H, Ic), link_torque - bias)  # type: ignore[assignment]
    return out


def arm_energy(
    q: Array, theta: Array, q1: Array, theta1: Array, H: Array, G: Array, Ic: Array,
    g: float, K: Array, I: Array,  # noqa: E741 - the model's symbol
) -> float:
    """Total energy of the free arm, J: link and rotor kinetic, gravity and spring."""
    phi, w = np.cumsum(q), np.cumsum(q1)
    Mphi = H * np.cos(phi[:, None] - phi[None, :]) + np.diag(Ic)
    kinetic = 0.5 * w @ Mphi @ w + 0.5 * np.sum(I * theta1**2)
    potential = -g * np.sum(G * np.cos(phi)) + 0.5 * np.sum(K * (q - theta) ** 2)
    return float(kinetic + potential)
