"""The linearised closed loop of a plant and a linear controller, sampled or continuous.

Used by the certificate of the Kalman-estimator EID design: the nominal
plant (4)-(5) linearised at an angle, the controller's linear part read at
the samples and discretised by a zero-order hold (the digital loop's
default), the torque held over each sample and optionally applied one
sample late. From the one-step map follow its spectral radius (< 1: the
sampled loop is locally exponentially stable at that angle) and the RMS
torque that white reading noise causes (the noise gain).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..errors import ParameterError

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class LinearController:
    """``ẋ = A x + B_y y + b_τ τ``, ``τ_cmd = c x + d_y y`` with ``y = [q, θ, sin q]``."""

    A: Array
    B_y: Array
    b_tau: Array
    c: Array
    d_y: Array
    _held: dict[float, tuple[Array, Array]] = field(default_factory=dict, repr=False)

    def held(self, sample_time: float) -> tuple[Array, Array]:
        """``(Φ_c, Γ_c)`` with ``[y, τ]`` held over ``sample_time`` s: the same for every
        plant a robustness search closes the loop with, so computed once per Ts."""
        if sample_time not in self._held:
            inputs = np.column_stack([self.B_y, self.b_tau])
            self._held[sample_time] = zoh(self.A, inputs, sample_time)
        return self._held[sample_time]


def zoh(A: Array, B: Array, Ts: float) -> tuple[Array, Array]:
    """Exact ``(Φ, Γ)`` of ``ẋ = A x + B u`` with ``u`` held over ``Ts``."""
    n, m = A.shape[0], B.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A * Ts
    block[:n, n:] = B * Ts
    E = scipy.linalg.expm(block)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True, eq=False)
class SampledLoop:
    """``z[k+1] = A z[k] + B n[k]``, ``τ[k] = c z[k] + d n[k]``; n: reading errors of q, θ."""

    A: Array
    B: Array
    c: Array
    d: Array

    def __post_init__(self) -> None:
        if not all(np.all(np.isfinite(part)) for part in (self.A, self.B, self.c, self.d)):
            raise ParameterError(
                "the linearised sampled loop overflows (inf or NaN): the plant's parameters "
                "and the controller's gains must keep the loop's coefficients within "
                "floating point (magnitudes below about 1e308)"
            )

    @property
    def spectral_radius(self) -> float:
        """Largest |eigenvalue| of the one-step map."""
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))

    def torque_rms(self, noise_std: float) -> float:
        """Stationary RMS torque, N·m, for independent white reading errors of std ``noise_std``.

        ``inf`` if the loop is not stable.
        """
        if self.spectral_radius >= 1.0:
            return math.inf
        P = scipy.linalg.solve_discrete_lyapunov(self.A, self.B @ self.B.T)
        variance = self.c @ P @ self.c + self.d @ self.d
        return float(noise_std * math.sqrt(max(variance, 0.0)))


def sampled_loop(
    plant: tuple[Array, Array],
    controller: LinearController,
    angle: float,
    sample_time: float,
    delay: bool,
) -> SampledLoop:
    """The one-step map of plant ``(A_p, b_p)`` (linearised at ``angle``) under ``controller``.

    State ``z = [x_p, x_c]`` plus the torque in flight under a one-sample
    ``delay``.
    """
    A_p, b_p = plant
    Phi_p, Gam_p = zoh(A_p, b_p[:, None], sample_time)
    ctrl = controller
    Phi_c, Gam_c = ctrl.held(sample_time)
    cos = math.cos(angle)
    M_y = np.zeros((3, 4))  # y = [q, θ, sin q] linearised at the angle
    M_y[0, 0], M_y[1, 1], M_y[2, 0] = 1.0, 1.0, cos
    N_y = np.array([[1.0, 0.0], [0.0, 1.0], [cos, 0.0]])  # reading errors of q, θ
    return close_loop(
        (Phi_p, Gam_p[:, 0]),
        (Phi_c, Gam_c[:, :3], Gam_c[:, 3]),
        (M_y, N_y),
        (ctrl.d_y @ M_y, ctrl.c, ctrl.d_y @ N_y),
        delay,
    )


def close_loop(
    plant: tuple[Array, Array],
    controller: tuple[Array, Array, Array],
    measurement: tuple[Array, Array],
    command: tuple[Array, Array, Array],
    delay: bool,
) -> SampledLoop:
    """The one-step map of a sampled plant and a discrete controller.

    ``plant = (Φ_p, γ_p)``: ``x⁺ = Φ_p x + γ_p τ_acting``; ``controller =
    (Φ, Γ_y, γ_τ)``: ``ξ⁺ = Φ ξ + Γ_y y + γ_τ τ_acting``; ``measurement = (M, N)``:
    ``y = M x + N n``; ``command = (c_x, c_ξ, d_n)``: ``τ = c_x x + c_ξ ξ + d_n n``.
    Under a one-sample ``delay`` the torque acting is the last command, a state.
    """
    Phi_p, gam_p = plant
    Phi_c, Gam_y, gam_tau = controller
    M_y, N_y = measurement
    c_x, c_xi, d_n = command
    n_c = Phi_c.shape[0]
    c_z = np.concatenate([c_x, c_xi])
    n = 4 + n_c + (1 if delay else 0)
    A = np.zeros((n, n))
    B = np.zeros((n, N_y.shape[1]))
    A[:4, :4] = Phi_p
    A[4 : 4 + n_c, :4] = Gam_y @ M_y
    A[4 : 4 + n_c, 4 : 4 + n_c] = Phi_c
    B[4 : 4 + n_c] = Gam_y @ N_y
    if delay:  # the command of sample k acts over [k+1, k+2)
        A[:4, -1] = gam_p
        A[4 : 4 + n_c, -1] = gam_tau
        A[-1, : 4 + n_c] = c_z
        B[-1] = d_n
        c = np.zeros(n)
        c[: 4 + n_c] = c_z
        return SampledLoop(A, B, c, d_n)
    A[:4, : 4 + n_c] += np.outer(gam_p, c_z)
    A[4 : 4 + n_c, : 4 + n_c] += np.outer(gam_tau, c_z)
    B[:4] += np.outer(gam_p, d_n)
    B[4 : 4 + n_c] += np.outer(gam_tau, d_n)
    return SampledLoop(A, B, c_z, d_n)


def continuous_loop(
    plant: tuple[Array, Array], controller: LinearController, angle: float
) -> Array:
    """The continuous closed-loop matrix on ``[x_p, x_c]`` at ``angle``."""
    A_p, b_p = plant
    ctrl = controller
    n_c = ctrl.A.shape[0]
    M_y = np.zeros((3, 4))
    M_y[0, 0], M_y[1, 1], M_y[2, 0] = 1.0, 1.0, math.cos(angle)
    c_z = np.concatenate([ctrl.d_y @ M_y, ctrl.c])
    A = np.zeros((4 + n_c, 4 + n_c))
    A[:4, :4] = A_p
    A[4:, :4] = ctrl.B_y @ M_y
    A[4:, 4:] = ctrl.A
    A[:4] += np.outer(b_p, c_z)
    A[4:] += np.outer(ctrl.b_tau, c_z)
    return A
