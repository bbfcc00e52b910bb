"""A performance specification: what a run must achieve to count as meeting it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import positive


@dataclass(frozen=True)
class Specification:
    """Limits on a run's metrics; ``None`` for no limit.

    Parameters
    ----------
    settling_time : float or None
        2 % (``metrics.settling_band``) settling by this time, s (> 0).
    max_error_after : float or None
        ``max |e|`` after ``metrics.after`` at most this, rad (> 0).
    peak_torque : float or None
        ``max |τ|`` at most this, N·m (> 0).
    """

    settling_time: float | None = None
    max_error_after: float | None = None
    peak_torque: float | None = None

    def __post_init__(self) -> None:
        for name in ("settling_time", "max_error_after", "peak_torque"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, positive(f"specification.{name}", value))

    def met(self, settling_time: float, max_error_after: float, peak_torque: float) -> bool:
        """True if every given limit holds (NaN never meets a limit)."""
        return bool(self.met_by(settling_time, max_error_after, peak_torque))

    def met_by(
        self, settling_time: ArrayLike, max_error_after: ArrayLike, peak_torque: ArrayLike
    ) -> NDArray[np.bool_]:
        """:meth:`met`, elementwise over arrays of runs' metrics (s, rad, N·m)."""
        pairs = (
            (self.settling_time, settling_time),
            (self.max_error_after, max_error_after),
            (self.peak_torque, peak_torque),
        )
        shape = np.broadcast_shapes(*(np.shape(v) for _, v in pairs))
        meets = np.ones(shape, dtype=bool)
        for limit, values in pairs:
            if limit is not None:
                v = np.asarray(values, dtype=float)
                meets &= np.isfinite(v) & (v <= limit)
        return meets
