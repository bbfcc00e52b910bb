"""Performance metrics of a closed-loop run."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .._html import html_table
from .._validation import in_range, non_negative
from ..errors import ParameterError

if TYPE_CHECKING:  # a leaf: results call metrics, never the other way
    from ..sim.result import SimulationResult

METRIC_UNITS = {
    "settling_time": "s",
    "overshoot": "%",
    "steady_state_error": "rad",
    "max_error_after": "rad",
    "iae": "rad·s",
    "ise": "rad²·s",
    "itae": "rad·s²",
    "rms_error": "rad",
    "peak_torque": "N·m",
    "rms_torque": "N·m",
    "peak_deflection": "rad",
    "after": "s",
}
"""The unit of each :class:`Metrics` field, as written beside the numbers."""

METRIC_LABELS = {
    "settling_time": "settling time",
    "overshoot": "overshoot (of the move)",
    "steady_state_error": "steady-state |e| (last 1 s)",
    "max_error_after": "max |e| after the window start",
    "iae": "IAE ∫|e|dt",
    "ise": "ISE ∫e²dt",
    "itae": "ITAE ∫t|e|dt",
    "rms_error": "RMS e after the window start",
    "peak_torque": "peak |τ|",
    "rms_torque": "RMS τ",
    "peak_deflection": "peak spring deflection |q − θ|",
    "after": "window start",
}
"""A reader's name of each :class:`Metrics` field, for tables."""


@dataclass(frozen=True)
class Metrics:
    """Scalar measures of one run (NaN where a measure is undefined).

    Attributes
    ----------
    settling_time : float
        First time after which ``|e| ≤ band`` for the rest of the run, s
        (``inf`` if never). Band: ``settling_band · |q_d(end) − q(0)|``, the move
        (for no move, ``settling_band`` rad). Defined only for a
        reference that comes to rest (constant over the final window of
        ``steady_state_error``); NaN for a reference still moving at the end,
        where "settling" has no meaning.
    overshoot : float
        Largest excursion beyond the final reference in the direction of the move,
        in % of the move (a set-point, or a monotone move that comes to rest such as
        a rest-to-rest reference; else NaN).
    steady_state_error : float
        ``|mean(e)|`` over the last second (or the last 10 % if shorter), rad.
    max_error_after : float
        ``max |e(t)|`` for ``t ≥ after``, rad.
    iae, ise, itae : float
        ``∫|e|dt`` (rad·s), ``∫e²dt`` (rad²·s), ``∫t|e|dt`` (rad·s²).
    rms_error : float
        RMS of e over ``t ≥ after``, rad.
    peak_torque, rms_torque : float
        ``max|τ|`` and RMS of τ over the run, N·m.
    peak_deflection : float
        ``max|q − θ|``, spring deflection (vibration), rad.
    after : float
        Start of the "after" window, s.
    """

    settling_time: float
    overshoot: float
    steady_state_error: float
    max_error_after: float
    iae: float
    ise: float
    itae: float
    rms_error: float
    peak_torque: float
    rms_torque: float
    peak_deflection: float
    after: float

    def as_dict(self) -> dict[str, float | None]:
        """JSON-ready mapping; NaN and inf become ``None``."""
        return {k: (v if math.isfinite(v) else None) for k, v in asdict(self).items()}

    def table_rows(self) -> list[tuple[str, str, str, str]]:
        """``(key, label, unit, value)`` per metric that applies to the run, for a report.

        A metric that does not apply (NaN, e.g. overshoot of a moving
        reference) is left out; one never reached (``inf``) reads ``never``.
        Labels are markdown-safe (``|`` escaped).
        """
        rows = []
        for key, value in asdict(self).items():
            if math.isnan(value):
                continue
            text = "never" if math.isinf(value) else f"{value:.5g}"
            label = METRIC_LABELS[key].replace("the window start", f"{self.after:g} s")
            label = label.replace("|", "\\|")
            rows.append((key, label, METRIC_UNITS[key], text))
        return rows

    def _repr_html_(self) -> str:
        """The metrics that apply, with units, as a table (for notebooks)."""
        rows = [(label.replace("\\|", "|"), value, unit)
                for _, label, unit, value in self.table_rows()]  # fmt: skip
        return html_table("metrics", rows, ("", "value", "unit"))


METRIC_FIELDS = tuple(f.name for f in fields(Metrics) if f.name != "after")
"""The measured :class:`Metrics` fields, in order (all but the window start)."""

NOISE_WINDOW = 0.05
"""s: :func:`torque_noise` is what is left of τ after a moving average of this length."""


def torque_noise(
    t: NDArray[np.float64], tau: NDArray[np.float64], after: float, window: float = NOISE_WINDOW
) -> float:
    """RMS of ``τ`` minus its moving average over ``window`` s, after ``after`` s, N·m.

    What encoder quantisation and noise add to the torque, with the task's own slow
    torque removed; ``t`` is the uniform time grid of the samples ``tau``.
    """
    dt = t[1] - t[0]
    width = max(1, round(window / dt))
    smooth = np.convolve(tau, np.ones(width) / width, mode="same")
    keep = (t >= after) & (t <= t[-1] - window)
    return float(np.sqrt(np.mean((tau - smooth)[keep] ** 2)))


def settling_time(t: NDArray[np.float64], error: NDArray[np.float64], band: float) -> float:
    """First time after which ``|error| ≤ band`` holds to the end, s (``inf`` if never)."""
    return float(_settling_rows(t, np.abs(error)[None, :], np.array([band]))[0])


def _trapezoid_weights(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """``w`` with ``y @ w`` the trapezoidal integral of ``y`` over ``t`` (what
    ``scipy.integrate.trapezoid`` sums, as one product along every row at once)."""
    step = np.diff(t)
    weights = np.zeros(t.size)
    weights[:-1] += 0.5 * step
    weights[1:] += 0.5 * step
    return weights


def _increasing(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """``t``, checked to be increasing (the windows and the settling time read it so)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or (t.size > 1 and not np.all(np.diff(t) > 0.0)):
        raise ParameterError("t must be a 1-D array of increasing times, s")
    return t


def _settling_rows(
    t: NDArray[np.float64], abs_error: NDArray[np.float64], band: NDArray[np.float64]
) -> NDArray[np.float64]:
    """:func:`settling_time` of each row of ``abs_error`` against its ``band``."""
    outside = abs_error > band[:, None]
    last = t.size - 1 - np.argmax(outside[:, ::-1], axis=1)
    after_last = t[np.minimum(last + 1, t.size - 1)]
    return np.where(~outside.any(axis=1), t[0], np.where(last == t.size - 1, math.inf, after_last))


def compute_metrics(
    result: SimulationResult, after: float = 5.0, band: float = 0.02, joint: int | None = None
) -> Metrics:
    """Metrics of one joint of ``result``; see :class:`Metrics` for definitions and units.

    Parameters
    ----------
    result : SimulationResult
        A run with at least two samples.
    after : float
        Start of the window for ``max_error_after`` and ``rms_error``, s (>= 0).
    band : float
        Relative settling band in (0, 1), e.g. 0.02 for 2 %.
    joint : int, optional
        Which joint of an arm's result (0-based); a single link's is its only one.

    Raises
    ------
    ParameterError
        If ``result`` is an arm's and ``joint`` is not given or not one of its joints.
    """
    if joint is None:
        if result.joints > 1:
            raise ParameterError(
                f"the result holds {result.joints} joints: give joint (0 to "
                f"{result.joints - 1}), or use joint_metrics() for every joint"
            )
        joint = 0
    one = result.joint(joint)
    return metrics_from_series(
        one.t, one.q, one.theta, one.tau, one.q_ref, after=after, band=band
    )


def metrics_from_series(
    t: NDArray[np.float64],
    q: NDArray[np.float64],
    theta: NDArray[np.float64],
    tau: NDArray[np.float64],
    q_ref: NDArray[np.float64],
    after: float = 5.0,
    band: float = 0.02,
) -> Metrics:
    """:func:`compute_metrics` on bare series (times s, angles rad, torque N·m): the
    one row of :func:`metrics_of_rows` (NaN everywhere with fewer than two samples)."""
    q, theta, tau = (np.asarray(v, dtype=float)[None, :] for v in (q, theta, tau))
    valid = np.array([q.shape[1]])
    return metrics_of_rows(t, q, theta, tau, np.asarray(q_ref, dtype=float), valid, after, band)[0]


def metric_columns_of_rows(
    t: NDArray[np.float64],
    Q: NDArray[np.float64],
    TH: NDArray[np.float64],
    TAU: NDArray[np.float64],
    q_ref: NDArray[np.float64],
    n_valid: NDArray[np.int64],
    after: float = 5.0,
    band: float = 0.02,
) -> dict[str, NDArray[np.float64]]:
    """:func:`metrics_from_series` of every row of a batch, as one array per
    :class:`Metrics` field (``after`` excepted), in row order.

    One set of definitions (:func:`_metric_columns`), applied to the rows that ran
    to the end together and to a shorter row (a diverged run) alone over its valid
    samples ``n_valid[i]``. A study reads the columns as they are: building one
    :class:`Metrics` per run took half of a 500-run chunk's metrics time.
    """
    after = non_negative("after", after)
    band = in_range("band", band, 1e-9, 1.0)
    t = _increasing(t)
    columns = {name: np.full(Q.shape[0], math.nan) for name in METRIC_FIELDS}
    full = np.flatnonzero(n_valid == t.size)
    if full.size == Q.shape[0] and t.size >= 2:  # every run completed: no row copies
        columns = _metric_columns(t, Q, TH, TAU, q_ref, after, band)
    elif full.size and t.size >= 2:
        rows = _metric_columns(t, Q[full], TH[full], TAU[full], q_ref, after, band)
        for name, values in rows.items():
            columns[name][full] = values
    for i in np.flatnonzero(n_valid != t.size):
        n = int(n_valid[i])
        if n >= 2:
            one = _metric_columns(
                t[:n], Q[i, None, :n], TH[i, None, :n], TAU[i, None, :n], q_ref[:n], after, band
            )
            for name, values in one.items():
                columns[name][i] = values[0]
    return columns


def metrics_of_rows(
    t: NDArray[np.float64],
    Q: NDArray[np.float64],
    TH: NDArray[np.float64],
    TAU: NDArray[np.float64],
    q_ref: NDArray[np.float64],
    n_valid: NDArray[np.int64],
    after: float = 5.0,
    band: float = 0.02,
) -> list[Metrics]:
    """:func:`metrics_from_series` of every row of a batch, one :class:`Metrics` per
    row, from :func:`metric_columns_of_rows` (a study's chunk of 1000 runs measured
    7 times faster than one by one)."""
    columns = metric_columns_of_rows(t, Q, TH, TAU, q_ref, n_valid, after, band)
    values = zip(*(columns[name].tolist() for name in METRIC_FIELDS), strict=True)
    return [
        Metrics(**dict(zip(METRIC_FIELDS, row, strict=True)), after=float(after)) for row in values
    ]


def _metric_columns(
    t: NDArray[np.float64],
    q: NDArray[np.float64],
    theta: NDArray[np.float64],
    tau: NDArray[np.float64],
    q_ref: NDArray[np.float64],
    after: float,
    band: float,
) -> dict[str, NDArray[np.float64]]:
    """The definitions of :class:`Metrics`, along the rows of ``q``, ``theta``, ``tau``
    (at least two samples, one shared ``t`` and ``q_ref``)."""
    # few whole-array temporaries (e, |e|, e², q − θ): a chunk's arrays are megabytes
    e = q - q_ref
    # the move: from the start to where the reference comes to rest (a set-point's value)
    move = q_ref[-1] - q[:, 0]
    scale = np.where(move != 0.0, np.abs(move), 1.0)
    overshoot = np.full(q.shape[0], math.nan)
    # t is increasing: the windows are suffixes, taken as views rather than copies
    final = int(np.searchsorted(t, t[-1] - min(1.0, 0.1 * (t[-1] - t[0])), side="left"))
    travel = q_ref[-1] - q_ref[0]
    # a set-point, or a monotone move (to rounding: a polynomial's flat ends wobble by ulps)
    if np.ptp(q_ref[final:]) == 0.0 and np.all(
        np.diff(q_ref) * np.sign(travel) >= -1e-12 * abs(travel)
    ):
        beyond = e if np.ptp(q_ref) == 0.0 else q - q_ref[-1]
        moving = move != 0.0
        peak = np.where(move > 0.0, beyond.max(axis=1), -beyond.min(axis=1)) / scale
        overshoot = np.where(moving, np.maximum(0.0, peak * 100.0), math.nan)
    window = int(np.searchsorted(t, after, side="left"))
    abs_e = np.abs(e)
    squared_e = np.square(e)
    settling = np.full(q.shape[0], math.nan)
    if np.ptp(q_ref[final:]) == 0.0:  # at rest at the end
        settling = _settling_rows(t, abs_e, band * scale)
    if window < t.size:
        max_after = np.max(abs_e[:, window:], axis=1)
        rms_error = np.sqrt(np.mean(squared_e[:, window:], axis=1))
    else:
        max_after, rms_error = np.full(q.shape[0], math.nan), np.full(q.shape[0], math.nan)
    weights = _trapezoid_weights(t)
    deflection = np.subtract(q, theta)
    np.abs(deflection, out=deflection)
    return {
        "settling_time": settling,
        "overshoot": overshoot,
        "steady_state_error": np.abs(np.mean(e[:, final:], axis=1)),
        "max_error_after": max_after,
        "iae": abs_e @ weights,
        "ise": squared_e @ weights,
        "itae": abs_e @ (t * weights),
        "rms_error": rms_error,
        "peak_torque": np.maximum(tau.max(axis=1), -tau.min(axis=1)),
        "rms_torque": np.sqrt(np.einsum("ij,ij->i", tau, tau) / tau.shape[1]),
        "peak_deflection": deflection.max(axis=1),
    }
