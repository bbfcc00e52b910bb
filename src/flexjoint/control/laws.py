"""Torque laws: the static map from a controller's linear outputs to motor torque.

Every controller in flexjoint is a linear part plus one of these maps (see
:class:`~flexjoint.control.base.Controller`). The maps themselves are compiled
in :mod:`flexjoint.control.law_kernel`, one source for the simulation kernels
and the Python-level controller; this module names them without loading numba.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

Values = Sequence[float] | NDArray[np.float64]


class TorqueLaw(IntEnum):
    """Which static map turns the linear outputs ``v`` into torque.

    ``p`` starts with the converter constants ``[IJ/K, K, I, mgL/J]`` of the
    nominal model for every law but ``LINEAR``.
    """

    LINEAR = 0
    """``τ = v[0]`` (PD, ESO/ADRC)."""
    CONVERTER = 1
    """Converter (15) with ``u_e = v[0]``, ``z2 = v[1]``, ``z3 = v[2]`` (EID, FL with tracker)."""
    SLIDING = 2
    """``u_e = v[0] − p[4]·sat(v[3]/p[5])`` (boundary layer p[5]), then the converter."""
    ORACLE = 3
    """Exact feedback linearisation from the measured q, θ, q̇, θ̇ (nominal model):
    ``u_e = p[4:8]·e`` with the exact error derivatives, then the converter;
    ``p[8] = mgL/J``, ``p[9] = K/J``."""
    ESTIMATED = 4
    """A flat chain estimated by a Kalman filter: ``v0..v2 = q̂, q̇̂, q̈̂`` and ``v3``
    the linear part of q⁽³⁾, to which ``−p[8] cos(q̂) q̇̂`` is added; on its error e,
    ``u_e = p[4:8]·e − p[10]·sat(p[12:16]·e / p[11])``, then the converter (fl and smc
    on Kalman derivatives; ``p[10] = 0`` is feedback linearisation)."""


def operating_outputs(law: int, r: Values, params: Values) -> list[float]:
    """The outputs ``v0..v3`` a loop's linear part gives when it is on its reference
    ``r = [q_d, q̇_d, q̈_d, q_d⁽³⁾, q_d⁽⁴⁾]`` with no error: where a linearisation of the
    law is taken (:mod:`flexjoint.control.loop_check`).

    The converter laws' ``u_e`` and sliding surface are then 0 and their ``z2, z3`` the
    reference's q̇_d, q̈_d; an estimated chain (``ESTIMATED``) is the reference itself,
    its ``v3`` without the gravity rate ``−p[8] cos(q_d) q̇_d`` that the law adds. The
    linear and oracle laws do not read ``v`` at this point (0).
    """
    if law == TorqueLaw.ESTIMATED:
        q, v, a, j = (float(r[i]) for i in range(4))
        return [q, v, a, j + float(params[8]) * math.cos(q) * v]
    if law in (TorqueLaw.CONVERTER, TorqueLaw.SLIDING):
        return [0.0, float(r[1]), float(r[2]), 0.0]
    return [0.0, 0.0, 0.0, 0.0]
