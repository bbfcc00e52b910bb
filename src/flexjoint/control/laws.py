"""Torque laws: the static map from a controller's linear outputs to motor torque.

Every controller in flexjoint is a linear part plus one of these maps (see
:class:`~flexjoint.control.base.Controller`). One compiled source serves the
simulation kernels (each compiled with the law as a constant) and the
Python-level controller (one dispatch, well under a µs).
"""

from __future__ import annotations

from enum import IntEnum

import numba
import numpy as np

from .converter import converter_torque

_jit = numba.njit(cache=True, inline="always", error_model="numpy")
_converter = _jit(converter_torque)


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


@_jit
def torque_law(law, v0, v1, v2, v3, q, theta, q_dot, theta_dot, r0, r1, r2, r3, r4, p):
    """Torque of the law with :class:`TorqueLaw` value ``law``, N·m (before the limit).

    Scalars in, so the kernels never slice an array in their inner loop.

    Parameters
    ----------
    v0, v1, v2, v3 : float
        First four outputs of the controller's linear part (0 where absent).
    q, theta, q_dot, theta_dot : float
        Plant signals; position-only laws read q and θ only.
    r0, r1, r2, r3, r4 : float
        Reference q_d and its derivatives up to the 4th.
    p : ndarray
        Law parameters, see :class:`TorqueLaw`.
    """
    if law == 0:
        return v0
    u_e = v0
    z2 = v1
    z3 = v2
    if law == 2:
        u_e -= p[4] * min(max(v3 / p[5], -1.0), 1.0)
    elif law == 3:
        z2 = q_dot
        z3 = -p[9] * (q - theta) - p[8] * np.sin(q)
        q_dddot = -p[9] * (q_dot - theta_dot) - p[8] * np.cos(q) * q_dot
        u_e = p[4] * (q - r0) + p[5] * (z2 - r1) + p[6] * (z3 - r2) + p[7] * (q_dddot - r3)
    return _converter(u_e, q, theta, z2, z3, r2, r4, p[0], p[1], p[2], p[3])
