"""The result of a simulation: labelled time series and a status."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .._html import html_table

if TYPE_CHECKING:
    from collections.abc import Sequence

    import pandas as pd
    from matplotlib.figure import Figure

    from ..analysis.metrics import Metrics


class Status(Enum):
    """How a simulation ended."""

    OK = "ok"
    DIVERGED = "diverged"
    """The states blew up; the series stop at the last finite sample."""
    REFUSED = "refused"
    """The design failed its stability certificate and no override was given."""
    DEGRADED = "degraded"
    """The run completed, but the sensors delivered too little to trust it: more
    than half of one angle's readings were replaced (dropouts, corrupt values)."""


REFERENCE_LABELS = ("q_ref", "q_ref_d1", "q_ref_d2", "q_ref_d3", "q_ref_d4")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Time series of one closed-loop run.

    Attributes
    ----------
    t : ndarray
        Sample times, s.
    q, theta : ndarray
        Link and motor angles, rad.
    q_dot, theta_dot : ndarray
        Link and motor velocities, rad/s (plant truth; the controller never sees them).
    tau : ndarray
        Applied motor torque, N·m.
    reference : ndarray, shape (5, n)
        ``q_d`` and its first four derivatives.
    controller_states : ndarray, shape (n, n_c)
        Tracker z, observer ê and filter states, labelled by ``controller_labels``.
    delta_tilde : ndarray
        Filtered EID estimate δ̃ of (33), rad/s⁴.
    status : Status
    message : str
        Why the run ended (empty when OK).
    failure_time : float or None
        Time at which a diverged run was stopped, s.
    sample_times : ndarray or None
        Sample instants of a digital controller, s (``None`` for a continuous one).
    extra : dict
        Further series by label (a sampled-data run: the readings the controller
        used and its torque command).
    events : dict
        Event counts (a sampled-data run: held readings, limited commands, faults).

    Notes
    -----
    The series are views of the engine's arrays. A continuous run's ``t`` and
    ``reference`` are shared with every run on the same grid and reference, and
    read-only: copy them (``np.array(result.t)``) to change them.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    theta: NDArray[np.float64]
    q_dot: NDArray[np.float64]
    theta_dot: NDArray[np.float64]
    tau: NDArray[np.float64]
    reference: NDArray[np.float64]
    controller_states: NDArray[np.float64]
    controller_labels: tuple[str, ...]
    delta_tilde: NDArray[np.float64]
    status: Status = Status.OK
    message: str = ""
    failure_time: float | None = None
    name: str = field(default="")
    sample_times: NDArray[np.float64] | None = None
    extra: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    events: dict[str, int] = field(default_factory=dict)

    @classmethod
    def refused(cls, message: str, name: str = "") -> SimulationResult:
        """An empty result carrying the reason a design was refused."""
        empty = np.zeros(0)
        return cls(
            t=empty,
            q=empty,
            theta=empty,
            q_dot=empty,
            theta_dot=empty,
            tau=empty,
            reference=np.zeros((5, 0)),
            controller_states=np.zeros((0, 0)),
            controller_labels=(),
            delta_tilde=empty,
            status=Status.REFUSED,
            message=message,
            name=name,
        )

    @property
    def ok(self) -> bool:
        """True if the run completed."""
        return self.status is Status.OK

    @property
    def q_ref(self) -> NDArray[np.float64]:
        """Desired link angle q_d, rad."""
        return self.reference[0]

    @property
    def q_ref_dot(self) -> NDArray[np.float64]:
        """Desired link velocity q̇_d, rad/s."""
        return self.reference[1]

    @property
    def error(self) -> NDArray[np.float64]:
        """Tracking error ``e1 = q − q_d``, rad."""
        return self.q - self.q_ref

    def signals(self) -> dict[str, NDArray[np.float64]]:
        """All series by label, in the column order of :meth:`to_csv`."""
        out = {
            "t": self.t,
            "q": self.q,
            "theta": self.theta,
            "q_dot": self.q_dot,
            "theta_dot": self.theta_dot,
            "tau": self.tau,
        }
        out.update(zip(REFERENCE_LABELS, self.reference, strict=True))
        out["error"] = self.error
        for k, label in enumerate(self.controller_labels):
            out[label] = self.controller_states[:, k]
        out["delta_tilde"] = self.delta_tilde
        out.update(self.extra)
        return out

    def to_pandas(self) -> pd.DataFrame:
        """The series as a DataFrame indexed by nothing, one column per label."""
        import pandas as pd

        return pd.DataFrame(self.signals())

    def to_csv(self, path: str | Path) -> Path:
        """Write all series to ``path`` (header ``t,q,theta,q_dot,theta_dot,tau,q_ref,...``)."""
        path = Path(path)
        signals = self.signals()
        data = np.column_stack(list(signals.values())) if self.t.size else np.zeros((0, 0))
        np.savetxt(path, data, delimiter=",", header=",".join(signals), comments="", fmt="%.10g")
        return path

    def _repr_html_(self) -> str:
        """Status, samples and the metrics (window from 5 s, 2 % band), for notebooks."""
        span = "none"
        if self.t.size:
            span = f"{self.t[0]:g} to {self.t[-1]:g} s, {self.t.size} samples"
        rows = [("status", self.status.value), ("samples", span)]
        if self.message:
            rows.append(("message", self.message))
        if self.sample_times is not None:
            rows.append(("events", ", ".join(f"{k} {v}" for k, v in self.events.items())))
        table = html_table(f"simulation {self.name}".strip(), rows)
        return table + (self.metrics()._repr_html_() if self.t.size >= 2 else "")

    def metrics(self, after: float = 5.0, band: float = 0.02) -> Metrics:
        """Performance metrics; see :func:`flexjoint.analysis.compute_metrics`."""
        from ..analysis.metrics import compute_metrics

        return compute_metrics(self, after=after, band=band)

    def plot(self, velocities: bool | None = None, title: str | None = None) -> Figure:
        """Angles, error(s) and torque against time (:mod:`flexjoint.report.figures`)."""
        from ..report.figures import plot_result

        return plot_result(self, velocities=velocities, title=title)


KERNEL_STATUS = (Status.OK, Status.DIVERGED, Status.DIVERGED)
"""The :class:`Status` of each compiled-kernel code: OK, non-finite, beyond the bound."""


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Node series of N runs (rows), as the batch engines record them.

    ``q``, ``theta`` (rad) and ``tau`` (N·m) are (N, n_t) at times ``t`` (s);
    a diverged run's row is valid up to ``n_valid[i]``, its kernel ``status``
    code is non-zero and ``messages[i]`` says when and why. :attr:`statuses`
    gives the same as :class:`Status`, the single run's enum.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    theta: NDArray[np.float64]
    tau: NDArray[np.float64]
    q_ref: NDArray[np.float64]
    status: NDArray[np.int64]
    n_valid: NDArray[np.int64]
    messages: tuple[str, ...]

    @property
    def ok(self) -> NDArray[np.bool_]:
        """True for the runs that completed."""
        return np.asarray(self.status == 0)

    @property
    def statuses(self) -> tuple[Status, ...]:
        """How each run ended, as a :class:`Status`."""
        return tuple(KERNEL_STATUS[int(code)] for code in self.status)

    def metrics(self, i: int, after: float = 5.0, band: float = 0.02) -> Metrics:
        """Metrics of run ``i`` over its valid samples (as :func:`compute_metrics`)."""
        from ..analysis.metrics import metrics_from_series

        n = int(self.n_valid[i])
        return metrics_from_series(
            self.t[:n], self.q[i, :n], self.theta[i, :n], self.tau[i, :n], self.q_ref[:n],
            after=after, band=band,
        )  # fmt: skip

    def metric_columns(
        self, after: float = 5.0, band: float = 0.02
    ) -> dict[str, NDArray[np.float64]]:
        """:meth:`all_metrics` as one array per :class:`Metrics` field, in run order."""
        from ..analysis.metrics import metric_columns_of_rows

        return metric_columns_of_rows(
            self.t, self.q, self.theta, self.tau, self.q_ref, self.n_valid, after, band
        )

    def all_metrics(self, after: float = 5.0, band: float = 0.02) -> list[Metrics]:
        """:meth:`metrics` of every run, computed along the runs at once."""
        from ..analysis.metrics import metrics_of_rows

        return metrics_of_rows(
            self.t, self.q, self.theta, self.tau, self.q_ref, self.n_valid, after, band
        )

    def plot(self, runs: Sequence[int] | None = None, title: str = "") -> Figure:
        """Angle, error and torque of ``runs`` (all by default), as
        :meth:`SimulationResult.plot` draws one run (:mod:`flexjoint.report.figures`)."""
        from ..report.figures import plot_batch

        return plot_batch(self, runs, title)
