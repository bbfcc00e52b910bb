"""Identification of the single-link model from a rig's log of angles and torque.

Positions only, offline: the recorded angles are smoothed and differentiated by
zero-phase Savitzky–Golay filters (a local polynomial fit, non-causal, so no lag),
both equations of motion

    J q̈ + b_link q̇ + mgL sin q + K(q − θ) = 0
    I θ̈ + b_motor θ̇ + c_motor s(θ̇) − K(q − θ) − τ_offset = τ

(``s(v) = tanh(v/FRICTION_WIDTH)``, a smoothed sign) are fitted by linear least
squares, and the fit is refined by output error: the model replays the recorded
torque from the recorded state at the start of every :data:`SEGMENT` s, and
scipy's ``least_squares`` fits the replayed angles to the recorded ones. Short
segments keep the replay of a lightly damped plant from drifting into another
basin of the cost; the angles' fit then decides the parameters, not the noisy
accelerations.

What is identifiable: the link equation is homogeneous, so it fixes J, b_link and
mgL only relative to K; the motor equation, whose right side is the known torque,
fixes the scale (I, K, friction, offset). m and L enter only as mgL and J: they
are not separately identifiable. Coulomb friction needs the motor to reverse;
the link's Coulomb friction is not in the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.signal import savgol_filter

from ..errors import ParameterError
from .log_file import RigLog

Array = NDArray[np.float64]
PARAMETERS = ("J", "b_link", "mgL", "K", "I", "b_motor", "coulomb_motor", "tau_offset")
"""The identified parameters, in this order."""
PARAMETER_UNITS = {
    "J": "kg·m²", "b_link": "N·m·s/rad", "mgL": "N·m", "K": "N·m/rad", "I": "kg·m²",
    "b_motor": "N·m·s/rad", "coulomb_motor": "N·m", "tau_offset": "N·m",
}
FRICTION_WIDTH = 0.05
"""rad/s: the smoothed sign ``tanh(v/FRICTION_WIDTH)`` of Coulomb friction."""
SMOOTHING = 0.15
"""s: the Savitzky–Golay window (polynomial order :data:`POLYNOMIAL_ORDER`). The
second derivative's noise falls as the window's length to the power −2.5: on
4096-count encoders at 1 kHz a 40 ms window leaves q̈ noisier than the signal
(rms 4.5 against 2.7 rad/s² on the test rig, and the link equation's fit then
halves J), 160 ms gives J within 1 % before the output-error refinement."""
POLYNOMIAL_ORDER = 5
SEGMENT = 2.0
"""s: the output-error replay restarts from the recorded state this often."""
CONDITION_LIMIT = 1e4
"""Largest condition number of the column-scaled regressor: beyond it the
excitation cannot tell a parameter from the others."""
SUBSTEP_RESOLUTION = 0.05
"""Replay RK4 step ``h ≤ 0.05/ω`` with ω the fastest mode of the fitted model."""


@dataclass(frozen=True, eq=False)
class Identification:
    """The identified model and how well it fits.

    Attributes
    ----------
    values, std : dict
        Per :data:`PARAMETERS` name, the estimate and its standard deviation (units
        :data:`PARAMETER_UNITS`), the latter from the output-error fit's Jacobian and
        residual variance.
    least_squares : dict
        The linear least-squares estimates the refinement started from.
    correlation : ndarray
        (8, 8) correlation of the estimates.
    condition_number : float
        Of the column-scaled linear regressor.
    rms : dict
        RMS of the replayed minus the recorded angle, rad, per ``q``, ``theta``.
    samples : int
        Samples used (the smoothing window's half is dropped at each end).
    t, q, theta, q_replay, theta_replay : ndarray
        The used samples and the model's replay, for the report.
    """

    values: dict[str, float]
    std: dict[str, float]
    least_squares: dict[str, float]
    correlation: Array
    condition_number: float
    rms: dict[str, float]
    samples: int
    t: Array = field(repr=False)
    q: Array = field(repr=False)
    theta: Array = field(repr=False)
    q_replay: Array = field(repr=False)
    theta_replay: Array = field(repr=False)

    def as_dict(self) -> dict[str, object]:
        """The JSON form (``identification.json``)."""
        return {
            "parameters": {k: {"value": self.values[k], "std": self.std[k],
                               "unit": PARAMETER_UNITS[k]} for k in PARAMETERS},
            "least_squares": dict(self.least_squares),
            "rms_residual": {"q": self.rms["q"], "theta": self.rms["theta"], "unit": "rad"},
            "condition_number": self.condition_number,
            "samples": self.samples,
            "correlation": {"names": list(PARAMETERS),
                            "matrix": np.round(self.correlation, 6).tolist()},
            "friction_width": FRICTION_WIDTH,
        }


def identify(log: RigLog) -> Identification:
    """Identify the model of the module docstring from ``log``.

    Raises
    ------
    ParameterError
        With fewer samples than parameters after smoothing, an excitation too
        poor to identify a parameter (condition number above
        :data:`CONDITION_LIMIT`, the parameter named), or a fit that leaves the
        physical range.
    """
    used, (q, q1, q2), (th, th1, th2) = _smoothed(log)
    initial, condition = _linear_fit(q[used], q1[used], q2[used], th[used], th1[used],
                                     th2[used], log.tau[used])
    values, std, correlation, replay = _output_error(log, initial, used, q, th, q1, th1)
    q_rec, th_rec = log.q[used], log.theta[used]
    ok = np.isfinite(replay[0])
    return Identification(
        values=dict(zip(PARAMETERS, map(float, values), strict=True)),
        std=dict(zip(PARAMETERS, map(float, std), strict=True)),
        least_squares=dict(zip(PARAMETERS, map(float, initial), strict=True)),
        correlation=correlation,
        condition_number=condition,
        rms={"q": float(np.sqrt(np.mean((replay[0][ok] - q_rec[ok]) ** 2))),
             "theta": float(np.sqrt(np.mean((replay[1][ok] - th_rec[ok]) ** 2)))},
        samples=int(q_rec.size),
        t=log.t[used], q=q_rec, theta=th_rec, q_replay=replay[0], theta_replay=replay[1],
    )


def regressor_condition(log: RigLog) -> float:
    """The condition number :func:`identify` checks, of ``log`` (no fit): what an
    experiment's excitation gives (``flexjoint excite``).

    Raises
    ------
    ParameterError
        As :func:`identify`, for too few samples or a parameter not excited.
    """
    used, (q, q1, q2), (th, th1, th2) = _smoothed(log)
    return _linear_fit(q[used], q1[used], q2[used], th[used], th1[used], th2[used],
                       log.tau[used])[1]


def _smoothed(log: RigLog) -> tuple[slice, tuple[Array, Array, Array],
                                    tuple[Array, Array, Array]]:
    """The samples kept (the window's half dropped at each end) and the smoothed q, θ
    with their first two derivatives; too few samples raise."""
    dt = log.sample_time
    window = max(2 * POLYNOMIAL_ORDER + 3, 2 * round(SMOOTHING / dt / 2) + 1)
    trim = window // 2
    if log.samples - 2 * trim < 4 * len(PARAMETERS):
        raise ParameterError(
            f"log {log.source} has {log.samples} samples: after the {SMOOTHING:g} s smoothing "
            f"window that leaves fewer than {4 * len(PARAMETERS)}, too few for "
            f"{len(PARAMETERS)} parameters"
        )

    def derivatives(x: Array) -> tuple[Array, Array, Array]:
        d0, d1, d2 = (savgol_filter(x, window, POLYNOMIAL_ORDER, deriv=d, delta=dt)
                      for d in range(3))
        return d0, d1, d2

    return slice(trim, log.samples - trim), derivatives(log.q), derivatives(log.theta)


def _linear_fit(q: Array, q1: Array, q2: Array, th: Array, th1: Array, th2: Array,
                tau: Array) -> tuple[Array, float]:
    """Linear least squares: the motor equation, then the link equation with its K; the
    condition number is that of both equations' column-scaled regressor."""
    n = q.size
    zero = np.zeros(n)
    spring = q - th
    link = np.column_stack([q2, q1, np.sin(q), spring, zero, zero, zero, zero])
    motor = np.column_stack([zero, zero, zero, -spring, th2, th1,
                             np.tanh(th1 / FRICTION_WIDTH), -np.ones(n)])
    A = np.vstack([link, motor])
    scale = np.linalg.norm(A, axis=0)
    if np.any(scale == 0.0):
        dead = PARAMETERS[int(np.flatnonzero(scale == 0.0)[0])]
        raise ParameterError(f"the log does not excite {dead}: its regressor is all zero")
    singular, vectors = np.linalg.svd(A / scale, full_matrices=False)[1:]
    condition = float(singular[0] / singular[-1])
    if not condition <= CONDITION_LIMIT:
        weakest = PARAMETERS[int(np.argmax(np.abs(vectors[-1])))]
        raise ParameterError(
            f"the excitation cannot identify {weakest}: the regressor's condition number "
            f"is {condition:.3g}, above {CONDITION_LIMIT:g}; excite the joint more richly "
            "(flexjoint excite) or over a longer log"
        )
    # the motor equation's right side is the known torque: it fixes I, K, the friction
    # and the offset; with K known the link equation fixes J, b_link and mgL
    motor_p = np.linalg.lstsq(motor[:, 3:], tau, rcond=None)[0]
    K = motor_p[0]
    link_p = np.linalg.lstsq(link[:, :3], -K * spring, rcond=None)[0]
    return np.concatenate([link_p, motor_p]), condition


def _output_error(log: RigLog, p0: Array, used: slice, q: Array, th: Array, q1: Array,
                  th1: Array) -> tuple[Array, Array, Array, tuple[Array, Array]]:
    """Refine ``p0`` by replaying the recorded torque segment by segment."""
    from ..sim.log_model_kernel import replay

    for name in ("J", "K", "I"):
        value = p0[PARAMETERS.index(name)]
        if not value > 0.0:
            raise ParameterError(f"the linear fit gives {name} = {value:.3g} <= 0: the log "
                                 "does not excite the joint enough to identify it")
    dt = log.sample_time
    first_used, stop = used.start, used.stop
    length = max(2, round(SEGMENT / dt))
    count = max(1, (stop - first_used) // length)
    length = min(length, stop - first_used)
    firsts = first_used + length * np.arange(count)
    starts = np.column_stack([q[firsts], th[firsts], q1[firsts], th1[firsts]])
    mask = np.zeros(log.samples, dtype=bool)
    for f in firsts:
        mask[f : f + length] = True
    tau = np.ascontiguousarray(log.tau)
    q_out, th_out = np.full(log.samples, np.nan), np.full(log.samples, np.nan)

    def substeps(p: Array) -> int:
        omega = math.sqrt(abs(p[3]) * (1 / abs(p[0]) + 1 / abs(p[4])) + abs(p[2]) / abs(p[0]))
        return max(1, math.ceil(dt * omega / SUBSTEP_RESOLUTION))

    m = substeps(p0)

    def residuals(p: Array) -> Array:
        finite = replay(p, tau, starts, firsts, length, dt, m, FRICTION_WIDTH, q_out, th_out)
        if not finite:
            return np.full(2 * int(mask.sum()), 1e3)
        return np.concatenate([q_out[mask] - log.q[mask], th_out[mask] - log.theta[mask]])

    lower = np.array([1e-9, 0.0, 0.0, 1e-9, 1e-9, 0.0, 0.0, -np.inf])
    start = np.maximum(p0, np.where(np.isfinite(lower), lower, p0))
    fit = least_squares(residuals, start, bounds=(lower, np.inf), x_scale="jac",
                        method="trf", xtol=1e-10, ftol=1e-12)
    p = fit.x
    jac = fit.jac
    dof = max(1, fit.fun.size - p.size)
    s2 = 2.0 * fit.cost / dof
    try:
        covariance = np.linalg.inv(jac.T @ jac) * s2
    except np.linalg.LinAlgError:
        covariance = np.linalg.pinv(jac.T @ jac) * s2
    std = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    outer = np.outer(std, std)
    correlation = np.divide(covariance, outer, out=np.zeros_like(covariance), where=outer > 0)
    residuals(p)
    return p, std, correlation, (q_out[used].copy(), th_out[used].copy())
