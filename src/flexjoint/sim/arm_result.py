"""The result of an arm run: per-joint time series and a status."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .._html import html_table
from .result import Status

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

    from ..analysis.metrics import Metrics

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ArmResult:
    """Time series of one arm run; per-joint signals are columns.

    Attributes
    ----------
    t : ndarray, shape (N,)
        s.
    q, theta, q_dot, theta_dot : ndarray, shape (N, n)
        Link and motor angles (rad) and velocities (rad/s).
    tau : ndarray, shape (N, n)
        Applied motor torques, N·m.
    reference : ndarray, shape (n, 5, N)
        Each joint's q_d and its four derivatives.
    delta_tilde : ndarray, shape (N, n)
        Each chain's filtered EID estimate δ̃ (33), rad/s⁴.
    controller_states : ndarray, shape (N, n_c)
    status : Status
    message : str
    name : str
    """

    t: Array
    q: Array
    theta: Array
    q_dot: Array
    theta_dot: Array
    tau: Array
    reference: Array = field(repr=False)
    delta_tilde: Array = field(repr=False)
    controller_states: Array = field(repr=False)
    status: Status = Status.OK
    message: str = ""
    name: str = ""

    @classmethod
    def refused(cls, message: str, n: int, name: str = "") -> ArmResult:
        """An empty result carrying the reason a design was refused."""
        empty = np.zeros((0, n))
        return cls(t=np.zeros(0), q=empty, theta=empty, q_dot=empty, theta_dot=empty, tau=empty,
                   reference=np.zeros((n, 5, 0)), delta_tilde=empty,
                   controller_states=np.zeros((0, 0)), status=Status.REFUSED, message=message,
                   name=name)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def ok(self) -> bool:
        """True when the run completed."""
        return self.status is Status.OK

    @property
    def error(self) -> Array:
        """Tracking errors ``q − q_d``, rad, shape (N, n)."""
        return np.asarray(self.q - self.reference[:, 0, :].T)

    def _repr_html_(self) -> str:
        """Status and the per-joint metrics (window from 5 s, 2 % band), for notebooks."""
        head = html_table(f"arm simulation {self.name}".strip(),
                          [("status", self.status.value), ("joints", str(self.n))])  # fmt: skip
        if not self.t.size:
            return head
        per_joint = [m.table_rows() for m in self.metrics()]
        rows = [
            (label.replace("\\|", "|"), *(joint[i][3] for joint in per_joint), unit)
            for i, (_, label, unit, _) in enumerate(per_joint[0])
        ]
        names = [f"joint {i + 1}" for i in range(self.n)]
        return head + html_table("metrics per joint", rows, ("", *names, "unit"))

    def metrics(self, after: float = 5.0, band: float = 0.02) -> tuple[Metrics, ...]:
        """Per-joint :class:`~flexjoint.analysis.metrics.Metrics` (settling, errors, torque)."""
        from ..analysis.metrics import metrics_from_series

        return tuple(
            metrics_from_series(self.t, self.q[:, i], self.theta[:, i], self.tau[:, i],
                                self.reference[i, 0], after=after, band=band)
            for i in range(self.n)
        )

    def to_pandas(self) -> pd.DataFrame:
        """One column per signal and joint (``q1``, ``q2``, …), indexed by t."""
        import pandas as pd

        columns: dict[str, Array] = {}
        for name in ("q", "theta", "q_dot", "theta_dot", "tau", "delta_tilde"):
            for i in range(self.n):
                columns[f"{name}{i + 1}"] = getattr(self, name)[:, i]
        for i in range(self.n):
            columns[f"q_ref{i + 1}"] = self.reference[i, 0]
        return pd.DataFrame(columns, index=pd.Index(self.t, name="t"))

    def plot(self, title: str | None = None) -> Figure:
        """Angles, errors and torques per joint (:mod:`flexjoint.report.arm_figures`)."""
        from ..report.arm_figures import plot_arm_result

        return plot_arm_result(self, title=title)


@dataclass(frozen=True, eq=False)
class ArmBatch:
    """Many arm runs on one grid: q, θ and τ per run.

    Attributes
    ----------
    t : ndarray, shape (N,)
        s.
    q, theta : ndarray, shape (R, N, n)
        rad; a diverged run's samples after ``rows[r]`` are zero.
    tau : ndarray, shape (R, N, n)
        N·m.
    reference : ndarray, shape (n, 5, N)
    rows : ndarray of int, shape (R,)
        Samples each run wrote.
    status : tuple of Status
    failure_time : ndarray, shape (R,)
        s; when a diverged run stopped.
    """

    t: Array
    q: Array
    theta: Array
    tau: Array
    reference: Array = field(repr=False)
    rows: NDArray[np.int64] = field(repr=False)
    status: tuple[Status, ...] = ()
    failure_time: Array = field(repr=False, default_factory=lambda: np.zeros(0))

    @property
    def ok(self) -> NDArray[np.bool_]:
        """Which runs completed."""
        return np.array([s is Status.OK for s in self.status])

    def metrics(self, joint: int, after: float = 5.0, band: float = 0.02) -> list[Metrics]:
        """Joint ``joint``'s :class:`~flexjoint.analysis.metrics.Metrics` of every run."""
        from ..analysis.metrics import metrics_of_rows

        return metrics_of_rows(self.t, self.q[:, :, joint], self.theta[:, :, joint],
                               self.tau[:, :, joint], self.reference[joint, 0], self.rows,
                               after, band)
