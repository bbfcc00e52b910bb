"""High-order time-derivative tracker (13)."""

from __future__ import annotations

from math import comb

import numpy as np
from numpy.typing import NDArray

from .._validation import positive

ORDER = 4
"""Tracker order: it estimates q and its first three derivatives."""


def tracker_matrices(gamma: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(A_z, b_z)`` with ``ż = A_z z + b_z q`` of (13).

    ``ż4 = −γ⁴(z1 − q) − C(4,3)γ³ z2 − C(4,2)γ² z3 − C(4,1)γ z4``: all four
    poles at ``−γ`` (rad/s), so ``z → [q, q̇, q̈, q⁽³⁾]`` as γ grows (14).
    """
    gamma = positive("controller.gamma", gamma)
    A = np.zeros((ORDER, ORDER))
    A[np.arange(ORDER - 1), np.arange(1, ORDER)] = 1.0
    A[ORDER - 1] = [-comb(ORDER, k) * gamma ** (ORDER - k) for k in range(ORDER)]
    b = np.zeros(ORDER)
    b[ORDER - 1] = gamma**ORDER
    return A, b


def tracker_error_maps() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(E_z, E_w)`` with the tracker's error estimate ``e_s = E_z z + E_w w``.

    ``e_s = [q − q_d, z2 − q̇_d, z3 − q̈_d, z4 − q_d⁽³⁾]`` (the y of (18)), for the
    controller inputs ``w = [q, τ, q_d, q̇_d, q̈_d, q_d⁽³⁾, q_d⁽⁴⁾]``: e1 is measured,
    e2..e4 come from the tracker (15).
    """
    E_z = np.diag([0.0, 1.0, 1.0, 1.0])
    E_w = np.zeros((ORDER, 7))
    E_w[0, 0] = 1.0
    E_w[np.arange(ORDER), np.arange(2, 6)] = -1.0
    return E_z, E_w


def tracker_start(
    q0: float, theta0: float = 0.0, reference0: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """``z(0) = [q(0), 0, 0, 0]``: the tracker starts at rest on the measured angle.

    Takes the arguments of a controller's ``start`` so tracker-only controllers use it as is.
    """
    z = np.zeros(ORDER)
    z[0] = q0
    return z
