"""The compiled torque laws of :class:`~flexjoint.control.laws.TorqueLaw`.

One compiled source serves the simulation kernels (each compiled with the law
as a constant) and the Python-level controller (one dispatch, well under a µs).
"""

from __future__ import annotations

import numba
import numpy as np

from .converter import converter_torque

_jit = numba.njit(cache=True, inline="always", error_model="numpy")
_converter = _jit(converter_torque)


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
    elif law == 4:  # the flat chain of a Kalman estimate, its gravity rate added here
        z3 = v2
        q_dddot = v3 - p[8] * np.cos(v0) * v1
        e0, e1, e2, e3 = v0 - r0, v1 - r1, v2 - r2, q_dddot - r3
        u_e = p[4] * e0 + p[5] * e1 + p[6] * e2 + p[7] * e3
        s = p[12] * e0 + p[13] * e1 + p[14] * e2 + p[15] * e3
        u_e -= p[10] * min(max(s / p[11], -1.0), 1.0)
    elif law == 3:
        z2 = q_dot
        z3 = -p[9] * (q - theta) - p[8] * np.sin(q)
        q_dddot = -p[9] * (q_dot - theta_dot) - p[8] * np.cos(q) * q_dot
        u_e = p[4] * (q - r0) + p[5] * (z2 - r1) + p[6] * (z3 - r2) + p[7] * (q_dddot - r3)
    return _converter(u_e, q, theta, z2, z3, r2, r4, p[0], p[1], p[2], p[3])
