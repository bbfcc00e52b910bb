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
