"""Is a digital controller's loop stable at its sample time? Checked when it is built.

The nominal plant (4)-(5) is linearised at the reference, discretised by an
exact zero-order hold (the torque is held), and closed with the controller's
own discrete update (the same matrices :func:`digital_step` runs, for zoh,
foh or tustin) and its torque law linearised by central differences at the
operating point (the tracker at the reference's derivatives, u_e = 0). With
a one-sample delay the torque in flight is a state. The loop is locally
stable at that point if the one-step map's spectral radius is below 1; a
moving reference is checked at samples along it (frozen points: necessary,
not sufficient).

A discretisation that cannot work at its sample time fails at every point
(measured: zoh on the tracking preset at γ·Ts = 1, ρ ≈ 1.006 at 100 % of the
points). A loop that passes through a locally unstable region, such as
feedback linearisation where the link crosses the horizontal, fails at some
points only (36 % for fl with foh) and still completes. So more than half
failing is a refusal, fewer a warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..design.observer_eid import linearized_plant
from ..design.sampled_loop import close_loop, zoh
from ..errors import ParameterError
from ..model.params import PlantParameters
from .base import Controller, motor_reference
from .digital import DigitalController
from .law_kernel import torque_law
from .laws import operating_outputs

Array = NDArray[np.float64]
CHECK_POINTS = 51
"""Samples of a moving reference at which the loop is checked."""


@dataclass(frozen=True)
class LoopVerdict:
    """The largest spectral radius found, where, and at what share of the points."""

    spectral_radius: float
    time: float
    angle: float
    unstable_fraction: float

    @property
    def stable(self) -> bool:
        """Spectral radius below 1 at every point checked."""
        return self.spectral_radius < 1.0

    @property
    def unworkable(self) -> bool:
        """Unstable at more than half of the points: the discretisation cannot work."""
        return self.unstable_fraction > 0.5


_VERDICTS: dict[tuple[object, ...], LoopVerdict] = {}
CACHE_SIZE = 64
"""Verdicts kept: a Monte Carlo study builds the same controller for every chunk."""


def check_loop(ctrl: DigitalController, nominal: PlantParameters, duration: float) -> LoopVerdict:
    """The loop of ``ctrl`` on the ``nominal`` plant, at the set-point or along
    ``duration`` s of reference; remembered by value for the same numbers."""
    c = ctrl.controller
    key = (
        ctrl.block.tobytes(), ctrl.limits.tobytes(), int(c.law), c.law_params.tobytes(),
        c.n_meas, c.n_features, ctrl.sample_time, repr(ctrl.reference), repr(nominal), duration,
    )  # fmt: skip
    if key not in _VERDICTS:
        if len(_VERDICTS) >= CACHE_SIZE:
            _VERDICTS.pop(next(iter(_VERDICTS)))
        try:
            _VERDICTS[key] = _check(ctrl, nominal, duration)
        except ParameterError as exc:  # name the numbers the loop was built from
            p = nominal
            raise ParameterError(
                f"{exc}; the nominal plant here: m = {p.m:g}, L = {p.L:g}, I = {p.I:g}, "
                f"J = {p.J:g}, K = {p.K:g}"
            ) from None
    return _VERDICTS[key]


def _check(ctrl: DigitalController, nominal: PlantParameters, duration: float) -> LoopVerdict:
    times = np.linspace(0.0, duration, CHECK_POINTS)
    samples = ctrl.reference.evaluate(times)
    if float(np.ptp(samples[0])) < 1e-12 and not np.any(samples[1:]):
        times, samples = times[-1:], samples[:, -1:]
    radii = np.array([_radius(ctrl, nominal, samples[:, k]) for k in range(times.size)])
    k = int(np.argmax(radii))
    return LoopVerdict(
        float(radii[k]), float(times[k]), float(samples[0, k]), float(np.mean(radii >= 1.0))
    )


def _radius(ctrl: DigitalController, nominal: PlantParameters, r: Array) -> float:
    c = ctrl.controller
    n, m = c.state_size, c.n_inputs
    block = ctrl.block
    q, theta = float(r[0]), float(motor_reference(nominal, r[:, None])[0, 0])
    A_p, b_p = linearized_plant(nominal, q)
    Phi_p, Gam_p = zoh(A_p, b_p[:, None], ctrl.sample_time)
    # measured inputs [q, θ, sin q][:m] linearised: y = M x_p
    rows = [[1.0, 0, 0, 0], [0, 1.0, 0, 0]][: c.n_meas] + [[math.cos(q), 0, 0, 0]] * c.n_features
    M = np.array(rows, dtype=float).reshape(m, 4)
    at = np.array(operating_outputs(int(c.law), r, c.law_params), dtype=float)
    J_v, J_q, J_theta = _law_jacobian(c, at, q, theta, r)
    c_x = J_v @ block[n : n + 4, n : n + m] @ M
    c_x[0] += J_q
    c_x[1] += J_theta
    loop = close_loop(
        (Phi_p, Gam_p[:, 0]),
        (block[:n, :n], block[:n, n : n + m], block[:n, n + m]),
        (M, np.zeros((m, 1))),
        (c_x, J_v @ block[n : n + 4, :n], np.zeros(1)),
        bool(ctrl.limits[3] > 0.0),
    )
    return loop.spectral_radius


def _law_jacobian(
    controller: Controller, v: Array, q: float, theta: float, r: Array
) -> tuple[Array, float, float]:
    """∂τ/∂v (4,), ∂τ/∂q, ∂τ/∂θ of the torque law at the operating point (central differences)."""
    law = int(controller.law)
    params = controller.law_params

    def tau(vv: Array, qq: float, tt: float) -> float:
        value: float = torque_law(  # type: ignore[call-arg]  # a numba dispatcher
            law, *map(float, vv), qq, tt, 0.0, 0.0, *map(float, r), params
        )
        return value

    grad_v = np.zeros(4)
    for i in range(4):
        h = 1e-6 * max(1.0, abs(v[i]))
        up, down = v.copy(), v.copy()
        up[i] += h
        down[i] -= h
        grad_v[i] = (tau(up, q, theta) - tau(down, q, theta)) / (2 * h)
    hq = 1e-6 * max(1.0, abs(q))
    ht = 1e-6 * max(1.0, abs(theta))
    d_q = (tau(v, q + hq, theta) - tau(v, q - hq, theta)) / (2 * hq)
    d_t = (tau(v, q, theta + ht) - tau(v, q, theta - ht)) / (2 * ht)
    return grad_v, d_q, d_t
