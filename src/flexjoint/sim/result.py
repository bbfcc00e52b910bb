"""The result of a simulation: labelled time series and a status."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .._html import html_table
from ..errors import ParameterError
from .deferred import DeferredSeries, settle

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
    """Time series of one closed-loop run, of one joint or of an arm of n joints.

    One joint's series are 1-D; an arm's carry a joint axis last, one column a
    joint (as python-control squeezes a SISO response and keeps a MIMO one's
    axes). :attr:`joints` says which; :meth:`joint` gives one joint's series as a
    one-joint result.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times, s.
    q, theta : ndarray, shape (N,) or (N, n)
        Link and motor angles, rad.
    q_dot, theta_dot : ndarray, shape (N,) or (N, n)
        Link and motor velocities, rad/s (plant truth; the controller never sees them).
    tau : ndarray, shape (N,) or (N, n)
        Applied motor torque, N·m.
    reference : ndarray, shape (5, N) or (5, N, n)
        ``q_d`` and its first four derivatives.
    controller_states : ndarray, shape (N, n_c)
        Tracker z, observer ê and filter states, labelled by ``controller_labels``
        (an arm's: each joint's labels with ``_i`` appended, joint by joint).
    delta_tilde : ndarray, shape (N,) or (N, n)
        Filtered EID estimate δ̃ of (33), rad/s⁴ (NaN where the controller has none
        or the engine does not record it).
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
    read-only: copy them (``np.array(result.t)``) to change them. A continuous
    single-link run computes ``tau``, ``controller_states`` and ``delta_tilde`` when
    one of them is first read, with the values it would have stored
    (:mod:`flexjoint.sim.deferred`).
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    theta: NDArray[np.float64]
    q_dot: NDArray[np.float64]
    theta_dot: NDArray[np.float64]
    # descriptor-typed fields with no default (flexjoint.sim.deferred); mypy takes the
    # descriptor for a default, so the required fields after them are marked
    tau: DeferredSeries[NDArray[np.float64]] = DeferredSeries()  # noqa: RUF009
    reference: NDArray[np.float64]  # type: ignore[misc]
    controller_states: DeferredSeries[NDArray[np.float64]] = DeferredSeries()  # noqa: RUF009
    controller_labels: tuple[str, ...]  # type: ignore[misc]
    delta_tilde: DeferredSeries[NDArray[np.float64]] = DeferredSeries()  # noqa: RUF009
    status: Status = Status.OK
    message: str = ""
    failure_time: float | None = None
    name: str = field(default="")
    sample_times: NDArray[np.float64] | None = None
    extra: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    events: dict[str, int] = field(default_factory=dict)

    def __getstate__(self) -> dict[str, object]:
        """The state to pickle, deferred series computed (:mod:`flexjoint.sim.deferred`)."""
        return settle(self)

    @classmethod
    def refused(cls, message: str, name: str = "", joints: int = 1) -> SimulationResult:
        """An empty result carrying the reason a design was refused (``joints`` sets
        the shapes: 1-D for one joint, a joint axis for more)."""
        series = np.zeros(0) if joints == 1 else np.zeros((0, joints))
        return cls(
            t=np.zeros(0),
            q=series,
            theta=series,
            q_dot=series,
            theta_dot=series,
            tau=series,
            reference=np.zeros((5, *series.shape)),
            controller_states=np.zeros((0, 0)),
            controller_labels=(),
            delta_tilde=series,
            status=Status.REFUSED,
            message=message,
            name=name,
        )

    @property
    def joints(self) -> int:
        """Number of joints: 1 for a single link (1-D series), n for an arm."""
        return 1 if self.q.ndim == 1 else int(self.q.shape[1])

    def joint(self, i: int) -> SimulationResult:
        """Joint ``i``'s series (0-based) as a one-joint result, views of these arrays;
        the controller's states and the events stay whole. A single link's joint 0 is
        the result itself."""
        n = self.joints
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < n:
            raise ParameterError(f"joint must be an integer in [0, {n - 1}], got {i!r}")
        if self.q.ndim == 1:
            return self
        return replace(
            self,
            q=self.q[:, i],
            theta=self.theta[:, i],
            q_dot=self.q_dot[:, i],
            theta_dot=self.theta_dot[:, i],
            tau=self.tau[:, i],
            reference=self.reference[:, :, i],
            delta_tilde=self.delta_tilde[:, i],
            extra={},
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
        """All series by label, in the column order of :meth:`to_csv`; an arm's per-joint
        series are one column a joint, ``_`` and the joint's number appended (``q_1``,
        ``q_ref_d2_1``), as its controller states and a study's columns are."""
        series = {
            "q": self.q,
            "theta": self.theta,
            "q_dot": self.q_dot,
            "theta_dot": self.theta_dot,
            "tau": self.tau,
            **dict(zip(REFERENCE_LABELS, self.reference, strict=True)),
            "error": self.error,
        }
        out = {"t": self.t, **self._columns(series)}
        for k, label in enumerate(self.controller_labels):
            out[label] = self.controller_states[:, k]
        out.update(self._columns({"delta_tilde": self.delta_tilde}))
        out.update(self.extra)
        return out

    def _columns(
        self, series: dict[str, NDArray[np.float64]]
    ) -> dict[str, NDArray[np.float64]]:
        """One column per series, or per series and joint for an arm."""
        if self.q.ndim == 1:
            return series
        return {
            f"{label}_{i + 1}": values[:, i]
            for label, values in series.items()
            for i in range(self.joints)
        }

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
        """Status, samples and the metrics (window from 5 s, 2 % band), for notebooks;
        an arm's metrics one column a joint."""
        span = "none"
        if self.t.size:
            span = f"{self.t[0]:g} to {self.t[-1]:g} s, {self.t.size} samples"
        rows = [("status", self.status.value), ("samples", span)]
        if self.joints > 1:
            rows.append(("joints", str(self.joints)))
        if self.message:
            rows.append(("message", self.message))
        if self.events:
            rows.append(("events", ", ".join(f"{k} {v}" for k, v in self.events.items())))
        table = html_table(f"simulation {self.name}".strip(), rows)
        if self.t.size < 2:
            return table
        if self.joints == 1:
            return table + self.metrics()._repr_html_()
        per_joint = [m.table_rows() for m in self.joint_metrics()]
        columns = [
            (label.replace("\\|", "|"), *(joint[k][3] for joint in per_joint), unit)
            for k, (_, label, unit, _) in enumerate(per_joint[0])
        ]
        names = [f"joint {i + 1}" for i in range(self.joints)]
        return table + html_table("metrics per joint", columns, ("", *names, "unit"))

    def metrics(self, after: float = 5.0, band: float = 0.02, joint: int | None = None) -> Metrics:
        """Performance metrics of one joint; see :func:`flexjoint.analysis.compute_metrics`.

        ``joint`` (0-based) may be left out for a single link; an arm needs it, or
        :meth:`joint_metrics` for every joint.
        """
        from ..analysis.metrics import compute_metrics

        return compute_metrics(self, after=after, band=band, joint=joint)

    def joint_metrics(self, after: float = 5.0, band: float = 0.02) -> tuple[Metrics, ...]:
        """:meth:`metrics` of every joint, in joint order (one entry for a single link)."""
        return tuple(self.metrics(after, band, joint=i) for i in range(self.joints))

    def plot(self, velocities: bool | None = None, title: str | None = None) -> Figure:
        """Angles, error(s) and torque against time (:mod:`flexjoint.report.figures`);
        an arm's one column a joint."""
        from ..report.figures import plot_result

        return plot_result(self, velocities=velocities, title=title)


KERNEL_STATUS = (Status.OK, Status.DIVERGED, Status.DIVERGED)
"""The :class:`Status` of each compiled-kernel code: OK, non-finite, beyond the bound."""


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Node series of R runs (rows), as the batch engines record them, of one joint or
    of an arm of n joints.

    ``q``, ``theta`` (rad) and ``tau`` (N·m) are (R, N) at times ``t`` (s), with a
    joint axis last for an arm, (R, N, n); ``q_ref`` is (N,) or (N, n). A diverged
    run's row is valid up to ``n_valid[i]``, its kernel ``status`` code is non-zero
    and ``messages[i]`` says when and why. :attr:`statuses` gives the same as
    :class:`Status`, the single run's enum.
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

    @property
    def joints(self) -> int:
        """Number of joints: 1 for a single link, n for an arm."""
        return 1 if self.q.ndim == 2 else int(self.q.shape[2])

    def joint(self, j: int) -> BatchResult:
        """Joint ``j``'s series (0-based) of every run, views of these arrays; a single
        link's joint 0 is the batch itself."""
        n = self.joints
        if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not 0 <= j < n:
            raise ParameterError(f"joint must be an integer in [0, {n - 1}], got {j!r}")
        if self.q.ndim == 2:
            return self
        return replace(self, q=self.q[:, :, j], theta=self.theta[:, :, j],
                       tau=self.tau[:, :, j], q_ref=self.q_ref[:, j])  # fmt: skip

    def _one(self, joint: int | None) -> BatchResult:
        if joint is None and self.joints > 1:
            raise ParameterError(
                f"the batch holds {self.joints} joints: give joint (0 to {self.joints - 1})"
            )
        return self.joint(0 if joint is None else joint)

    def metrics(
        self, i: int, after: float = 5.0, band: float = 0.02, joint: int | None = None
    ) -> Metrics:
        """Metrics of run ``i`` over its valid samples (as :func:`compute_metrics`); an
        arm's of ``joint`` (0-based)."""
        from ..analysis.metrics import metrics_from_series

        one = self._one(joint)
        n = int(one.n_valid[i])
        return metrics_from_series(
            one.t[:n], one.q[i, :n], one.theta[i, :n], one.tau[i, :n], one.q_ref[:n],
            after=after, band=band,
        )  # fmt: skip

    def metric_columns(
        self, after: float = 5.0, band: float = 0.02, joint: int | None = None
    ) -> dict[str, NDArray[np.float64]]:
        """:meth:`all_metrics` as one array per :class:`Metrics` field, in run order."""
        from ..analysis.metrics import metric_columns_of_rows

        one = self._one(joint)
        return metric_columns_of_rows(
            one.t, one.q, one.theta, one.tau, one.q_ref, one.n_valid, after, band
        )

    def all_metrics(
        self, after: float = 5.0, band: float = 0.02, joint: int | None = None
    ) -> list[Metrics]:
        """:meth:`metrics` of every run, computed along the runs at once; an arm's of
        ``joint`` (0-based)."""
        from ..analysis.metrics import metrics_of_rows

        one = self._one(joint)
        return metrics_of_rows(
            one.t, one.q, one.theta, one.tau, one.q_ref, one.n_valid, after, band
        )

    def plot(self, runs: Sequence[int] | None = None, title: str = "") -> Figure:
        """Angle, error and torque of ``runs`` (all by default), as
        :meth:`SimulationResult.plot` draws one run, one column a joint
        (:mod:`flexjoint.report.figures`)."""
        from ..report.figures import plot_batch

        return plot_batch(self, runs, title)
