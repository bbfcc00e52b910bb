"""A rig's log as :func:`~flexjoint.analysis.identify.identify` reads it: a CSV file
with a header row holding ``t, q, theta, tau`` (s, rad, rad, N·m), one row a sample,
at a fixed rate. Every problem is one line naming the column, the row or the key."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .._io import quote, read_text
from ..errors import ParameterError

Array = NDArray[np.float64]
COLUMNS = ("t", "q", "theta", "tau")
"""The columns a log must have (other names through ``columns``)."""
UNITS = ("rad", "deg", "counts")
"""Units of the angle columns: radians, degrees, or encoder counts (with
``counts_per_revolution``)."""
MAX_LOG_BYTES = 256 * 1024 * 1024
RATE_TOLERANCE = 1e-3
"""Largest relative deviation of a sample interval from the median one."""


@dataclass(frozen=True, eq=False)
class RigLog:
    """Samples of one experiment.

    Attributes
    ----------
    t : ndarray
        Sample times, s (strictly increasing, a fixed rate).
    q, theta : ndarray
        Link and motor angles, rad.
    tau : ndarray
        The motor torque commanded over each sample interval, N·m.
    source : str
        Where the samples came from, for messages and reports.
    """

    t: Array
    q: Array
    theta: Array
    tau: Array
    source: str = "log"

    @property
    def sample_time(self) -> float:
        """The sample interval, s."""
        return float(np.median(np.diff(self.t)))

    @property
    def samples(self) -> int:
        """Number of samples."""
        return int(self.t.size)


def read_log(
    path: Path,
    columns: Mapping[str, str] | None = None,
    units: str = "rad",
    counts_per_revolution: int | None = None,
) -> RigLog:
    """The log at ``path``.

    Parameters
    ----------
    path : Path
        A UTF-8 CSV file with a header row.
    columns : mapping, optional
        The header's name of each of :data:`COLUMNS` where it differs
        (``{"q": "link_angle"}``).
    units : str
        Of the angle columns, one of :data:`UNITS`.
    counts_per_revolution : int, optional
        Encoder counts per turn (> 0), for ``units = "counts"``.

    Raises
    ------
    ParameterError
        One line naming the column, row or option: not UTF-8, a missing column, a
        value that is not a finite number, times that are not strictly increasing or
        not at a fixed rate.
    """
    name = quote(str(path))
    if units not in UNITS:
        raise ParameterError(f"--units must be one of {', '.join(UNITS)}, got {quote(units)}")
    if units == "counts" and (counts_per_revolution is None or counts_per_revolution <= 0):
        raise ParameterError("--units counts needs --counts-per-revolution N (N > 0)")
    names = {key: key for key in COLUMNS} | dict(columns or {})
    unknown = sorted(set(names) - set(COLUMNS))
    if unknown:
        raise ParameterError(f"--columns maps {', '.join(unknown)}; it maps {', '.join(COLUMNS)}")
    text = read_text(path, "log", MAX_LOG_BYTES)
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None:
        raise ParameterError(f"log {name} is empty: it needs a header row with "
                             f"{', '.join(names[c] for c in COLUMNS)}")
    header = [h.strip() for h in header]
    where = {}
    for key in COLUMNS:
        if names[key] not in header:
            raise ParameterError(f"log {name} has no column {quote(names[key])} ({key}); its "
                                 f"header is {', '.join(map(quote, header))}")
        where[key] = header.index(names[key])
    values: dict[str, list[float]] = {key: [] for key in COLUMNS}
    for row_number, row in enumerate(reader, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        for key in COLUMNS:
            column = names[key]
            cell = row[where[key]].strip() if where[key] < len(row) else ""
            try:
                value = float(cell)
            except ValueError:
                raise ParameterError(f"log {name}, row {row_number}, column {quote(column)}: "
                                     f"{quote(cell)} is not a number") from None
            if not math.isfinite(value):
                raise ParameterError(f"log {name}, row {row_number}, column {quote(column)}: "
                                     f"{cell} is not finite")
            values[key].append(value)
    t = np.array(values["t"])
    if t.size < 2:
        raise ParameterError(f"log {name} has {t.size} samples: too few to identify anything")
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0.0)
    if bad.size:
        raise ParameterError(f"log {name}, row {bad[0] + 3}, column {quote(names['t'])}: "
                             "time does not increase")
    dt = float(np.median(steps))
    irregular = np.flatnonzero(np.abs(steps - dt) > RATE_TOLERANCE * dt)
    if irregular.size:
        row = irregular[0] + 3
        raise ParameterError(
            f"log {name}, row {row}, column {quote(names['t'])}: interval {steps[row - 3]:.6g} s "
            f"where the log's rate gives {dt:.6g} s; resample it to a fixed rate"
        )
    scale = {"rad": 1.0, "deg": math.pi / 180.0,
             "counts": 2.0 * math.pi / (counts_per_revolution or 1)}[units]
    return RigLog(t=t - t[0], q=np.array(values["q"]) * scale,
                  theta=np.array(values["theta"]) * scale, tau=np.array(values["tau"]),
                  source=str(path))


def parse_columns(text: str | None) -> dict[str, str]:
    """``--columns q=link,theta=motor`` as a mapping."""
    if not text:
        return {}
    out = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise ParameterError(f"--columns takes NAME=HEADER pairs separated by commas, got "
                                 f"{quote(part)}")
        out[key.strip()] = value.strip()
    return out
