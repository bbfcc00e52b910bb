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

import numba
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
_jit = numba.njit(cache=True, error_model="numpy")


@_jit
def absolute_into(q: Array, out: Array) -> None:
    """``out = S q``: absolute link angles from relative joint angles (cumulative sum)."""
    total = 0.0
    for k in range(q.shape[0]):
        total += q[k]
        out[k] = total


@_jit
def absolute(q: Array) -> Array:
    """``φ = S q``: absolute link angles from relative joint angles (cumulative sum)."""
    out = np.empty_like(q)
    absolute_into(q, out)
    return out


@_jit
def to_joints_inplace(Q: Array) -> None:
    """``Q ← Sᵀ Q``: generalised forces on absolute angles to joint torques."""
    total = 0.0
    for k in range(Q.shape[0] - 1, -1, -1):
        total += Q[k]
        Q[k] = total


@_jit
def to_joints(Q: Array) -> Array:
    """``Sᵀ Q``: generalised forces on absolute angles to joint torques (reverse cumulative sum)."""
    out = Q.copy()
    to_joints_inplace(out)
    return out


@_jit
def mass_matrix_into(phi: Array, H: Array, Ic: Array, out: Array) -> None:
    """``out = M = Sᵀ M_φ S``, kg·m², at absolute angles ``phi``, with
    ``M_φ,kn = H_kn cos(φ_k − φ_n) + δ_kn Ic_k``."""
    n = phi.shape[0]
    for k in range(n):
        for m in range(n):
            out[k, m] = H[k, m] * np.cos(phi[k] - phi[m])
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


@_jit
def mass_matrix(q: Array, H: Array, Ic: Array) -> Array:
    """``M(q)``, kg·m², at joint angles ``q`` (rad)."""
    n = q.shape[0]
    out = np.empty((n, n))
    mass_matrix_into(absolute(q), H, Ic, out)
    return out


@_jit
def inverse_dynamics_into(
    phi: Array, w: Array, a: Array, H: Array, G: Array, Ic: Array, g: float, out: Array
) -> None:
    """``out = h``, N·m, from absolute angles, velocities and accelerations ``φ, φ̇, φ̈``."""
    n = phi.shape[0]
    for k in range(n):
        total = Ic[k] * a[k] + g * G[k] * np.sin(phi[k])
        for m in range(n):
            d = phi[k] - phi[m]
            total += H[k, m] * (np.cos(d) * a[m] + np.sin(d) * w[m] * w[m])
        out[k] = total
    to_joints_inplace(out)


@_jit
def inverse_dynamics(
    q: Array, q1: Array, q2: Array, H: Array, G: Array, Ic: Array, g: float
) -> Array:
    """``h = M(q) q̈ + c(q, q̇) + g(q)``, N·m: joint torques that produce ``q̈``."""
    out = np.empty_like(q)
    inverse_dynamics_into(absolute(q), absolute(q1), absolute(q2), H, G, Ic, g, out)
    return out


@_jit
def inverse_dynamics_rate_into(
    phi: Array, w: Array, a: Array, j: Array, H: Array, G: Array, Ic: Array, g: float,
    out: Array,
) -> None:
    """``out = dh/dt``, N·m/s, from the absolute angles and their first three derivatives."""
    n = phi.shape[0]
    for k in range(n):
        total = Ic[k] * j[k] + g * G[k] * np.cos(phi[k]) * w[k]
        for m in range(n):
            d = phi[k] - phi[m]
            d1 = w[k] - w[m]
            sd, cd = np.sin(d), np.cos(d)
            total += H[k, m] * (
                -sd * d1 * a[m] + cd * j[m] + cd * d1 * w[m] * w[m] + 2.0 * sd * w[m] * a[m]
            )
        out[k] = total
    to_joints_inplace(out)


@_jit
def inverse_dynamics_rate(
    q: Array, q1: Array, q2: Array, q3: Array, H: Array, G: Array, Ic: Array, g: float
) -> Array:
    """``dh/dt``, N·m/s, along a motion with derivatives ``q̇, q̈, q⁽³⁾``: what the
    motor-angle feed-forward ``θ̇_d = q̇_d + K⁻¹ ḣ`` needs."""
    out = np.empty_like(q)
    inverse_dynamics_rate_into(absolute(q), absolute(q1), absolute(q2), absolute(q3), H, G, Ic,
                               g, out)
    return out


@_jit
def static_rate_into(
    phi: Array, w: Array, a: Array, H: Array, G: Array, g: float, out: Array
) -> None:
    """``out = d/dt [M(q) q̈ + g(q)]`` along ``φ̇ = w`` with the accelerations ``a`` held,
    N·m/s, from absolute angles, velocities and accelerations (no Coriolis terms)."""
    n = phi.shape[0]
    for k in range(n):
        total = g * G[k] * np.cos(phi[k]) * w[k]
        for m in range(n):
            total -= H[k, m] * np.sin(phi[k] - phi[m]) * (w[k] - w[m]) * a[m]
        out[k] = total
    to_joints_inplace(out)


@_jit
def static_rate(q: Array, q1: Array, q2: Array, H: Array, G: Array, g: float) -> Array:
    """``d/dt [M(q) q̈ + g(q)]`` at joint angles ``q``, velocities ``q̇`` and accelerations
    ``q̈`` held fixed, N·m/s: what the rate of ``M⁻¹(K(θ − q) − g)`` needs."""
    out = np.empty_like(q)
    static_rate_into(absolute(q), absolute(q1), absolute(q2), H, G, g, out)
    return out


@_jit
def jerk_terms_into(
    phi: Array, w: Array, a: Array, j: Array, H: Array, G: Array, g: float, out: Array
) -> None:
    """``out = Ξ``, N·m, from the absolute angles and their first three derivatives."""
    n = phi.shape[0]
    for k in range(n):
        s, c = np.sin(phi[k]), np.cos(phi[k])
        total = g * G[k] * (c * a[k] - s * w[k] * w[k])
        for m in range(n):
            d = phi[k] - phi[m]
            d1 = w[k] - w[m]
            d2 = a[k] - a[m]
            sd, cd = np.sin(d), np.cos(d)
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


@_jit
def jerk_terms(
    q: Array, q1: Array, q2: Array, q3: Array, H: Array, G: Array, g: float
) -> Array:
    """``Ξ = d²h/dt² − M(q) q⁽⁴⁾``, N·m: the part of ``ḧ`` that ``q⁽⁴⁾`` does not enter.

    The arm's analogue of the paper's ``−J ξ`` in (15): for one link it is
    ``mgL(q̈ cos q − q̇² sin q)``. Needs q̇, q̈ and q⁽³⁾ (the tracker's z2..z4).
    """
    out = np.empty_like(q)
    jerk_terms_into(absolute(q), absolute(q1), absolute(q2), absolute(q3), H, G, g, out)
    return out


@_jit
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
