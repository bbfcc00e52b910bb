"""The converter (15): from the error-system input u_e to motor torque τ.

Written once with plain arithmetic so the same source serves numpy arrays
(post-processing) and the compiled simulation kernel (``numba.njit``).
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

Value = TypeVar("Value", float, NDArray[np.float64])


def converter_torque(
    u_e: Value,
    q: Value,
    theta: Value,
    z2: Value,
    z3: Value,
    r2: Value,
    r4: Value,
    IJ_over_K: float,
    K: float,
    I: float,  # noqa: E741 - the paper's symbol
    mgL_over_J: float,
) -> Value:
    """Motor torque of the converter (15), N·m.

    ``τ = (IJ/K)(u_e + q_d⁽⁴⁾ − ξ_s) − K(q − θ) + I q̈_d`` with
    ``ξ_s = (mgL/J)(ż_s² sin q − z̈_s cos q)``, all from the *nominal* model.

    Parameters
    ----------
    u_e : array_like
        Error-system input (35), rad/s⁴.
    q, theta : array_like
        Measured link and motor angles, rad.
    z2, z3 : array_like
        Tracker estimates of q̇ (rad/s) and q̈ (rad/s²), (13).
    r2, r4 : array_like
        Reference q̈_d (rad/s²) and q_d⁽⁴⁾ (rad/s⁴).
    IJ_over_K, K, I, mgL_over_J : float
        Nominal I·J/K (N·m·s⁴/rad), K (N·m/rad), I (kg·m²),
        m·g·L/J (1/s²).
    """
    xi_s = mgL_over_J * (z2 * z2 * np.sin(q) - z3 * np.cos(q))
    return IJ_over_K * (u_e + r4 - xi_s) - K * (q - theta) + I * r2
