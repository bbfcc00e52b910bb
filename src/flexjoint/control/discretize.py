"""Discretisation of a controller's linear part for a sample time Ts.

The linear part ``ẋ = A x + B_s s + B_h h`` has two kinds of input:

* *held* inputs ``h`` (the torque the controller commanded, and the
  anti-windup deficit): truly constant between samples in a digital loop, so
  their zero-order hold is exact whatever the method;
* *sampled* inputs ``s`` (the measured angles and the reference): continuous
  signals read at the samples, whose behaviour between samples each method
  assumes differently.

Methods (:class:`Discretization`):

``zoh``
    ``s`` held too: exact for a staircase input, a half-sample lag on a smooth one.
``foh``
    triangle hold (``s`` linear between samples, Franklin-Powell-Workman §6.3.2):
    exact for a piecewise-linear input, no half-sample lag; needs the current
    sample in the output (a feed-through), which a digital loop has.
``tustin``
    bilinear map: the same assumption as ``foh`` made by the trapezoidal rule,
    with its frequency warping. Only for controllers without held inputs (with
    them its feed-through would close an algebraic loop through the torque).

All three through :func:`scipy.signal.cont2discrete`. The discrete state ``ξ``
relates to the continuous one by ``x = M ξ + S s`` (``M = I``, ``S = 0`` for
``zoh``), which :class:`DiscreteLinearPart` carries so states stay inspectable.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import NDArray

from .._validation import positive
from ..errors import ParameterError

Array = NDArray[np.float64]


class Discretization(Enum):
    """How the sampled inputs are assumed to behave between samples."""

    ZOH = "zoh"
    FOH = "foh"
    TUSTIN = "tustin"


@dataclass(frozen=True, eq=False)
class DiscreteLinearPart:
    """``ξ[k+1] = Φ ξ[k] + Γ_s s[k] + Γ_h h[k]``, ``v[k] = C_d ξ[k] + D_d s[k]``.

    Attributes
    ----------
    Phi : ndarray, shape (n, n)
    Gamma_s : ndarray, shape (n, m_s)
        Sampled inputs (measurements then reference).
    Gamma_h : ndarray, shape (n, m_h)
        Held inputs (torque, anti-windup deficit).
    C_d : ndarray, shape (p, n)
    D_d : ndarray, shape (p, m_s)
    M, S : ndarray
        ``x = M ξ + S s``: the continuous-time state at a sample.
    sample_time : float
        Ts, s.
    method : Discretization
    """

    Phi: Array
    Gamma_s: Array
    Gamma_h: Array
    C_d: Array
    D_d: Array
    M: Array
    S: Array
    sample_time: float
    method: Discretization

    def continuous_state(self, xi: Array, s: Array) -> Array:
        """``x = M ξ + S s`` at a sample, from the discrete state and that sample's inputs."""
        return np.asarray(self.M @ xi + self.S @ s)

    def discrete_state(self, x: Array, s: Array) -> Array:
        """Inverse of :meth:`continuous_state`: ``ξ = M⁻¹(x − S s)``."""
        return np.asarray(np.linalg.solve(self.M, x - self.S @ s))


def discretize(
    A: Array,
    B_sampled: Array,
    B_held: Array,
    C: Array,
    D_sampled: Array,
    sample_time: float,
    method: Discretization = Discretization.ZOH,
) -> DiscreteLinearPart:
    """Discretise ``ẋ = A x + B_s s + B_h h``, ``v = C x + D_s s`` at ``sample_time``.

    Parameters
    ----------
    A, B_sampled, B_held, C, D_sampled : ndarray
        Continuous-time matrices; ``B_held`` columns see inputs held by the
        loop itself (no feed-through from them is allowed).
    sample_time : float
        Ts, s (> 0).
    method : Discretization
        See the module docstring.

    Raises
    ------
    ParameterError
        For a bad sample time, or ``tustin`` with non-zero held inputs.
    """
    Ts = positive("controller.sample_time", sample_time)
    if not isinstance(method, Discretization):
        allowed = ", ".join(m.value for m in Discretization)
        raise ParameterError(f"controller.discretization must be one of {allowed}, got {method!r}")
    n = A.shape[0]
    eye = np.eye(n)
    n_s = B_sampled.shape[1]
    # balance first (x = T x_b): the tracker's γ⁴ next to O(1) entries makes the
    # unbalanced matrices numerically singular for the bilinear solve
    _, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    A_b = A * (scale[None, :] / scale[:, None])
    # with C = I and D = 0 the returned output map is the state map (M, S) itself
    sys_s = (A_b, B_sampled / scale[:, None], eye, np.zeros((n, n_s)))
    sys_h = (A_b, B_held / scale[:, None], eye, np.zeros((n, B_held.shape[1])))
    if method is Discretization.TUSTIN:
        if np.any(B_held != 0.0):
            raise ParameterError(
                "controller.discretization 'tustin' needs a controller without held inputs "
                "(its own torque or anti-windup); use 'zoh' or 'foh'"
            )
        Phi, Gamma_s, M, S, _ = scipy.signal.cont2discrete(sys_s, Ts, method="bilinear")
        Gamma_h = np.zeros_like(B_held)
    else:
        Phi, Gamma_s, M, S, _ = scipy.signal.cont2discrete(sys_s, Ts, method=method.value)
        _, Gamma_h, _, _, _ = scipy.signal.cont2discrete(sys_h, Ts, method="zoh")
    # back to x: ξ = T ξ_b, so Φ = T Φ_b T⁻¹, Γ = T Γ_b, M = T M_b T⁻¹, S = T S_b
    Phi = Phi * (scale[:, None] / scale[None, :])
    M = M * (scale[:, None] / scale[None, :])
    Gamma_s, Gamma_h, S = (scale[:, None] * G for G in (Gamma_s, Gamma_h, S))
    return DiscreteLinearPart(
        Phi=np.ascontiguousarray(Phi),
        Gamma_s=np.ascontiguousarray(Gamma_s),
        Gamma_h=np.ascontiguousarray(Gamma_h),
        C_d=np.ascontiguousarray(C @ M),
        D_d=np.ascontiguousarray(D_sampled + C @ S),
        M=np.asarray(M),
        S=np.asarray(S),
        sample_time=Ts,
        method=method,
    )
