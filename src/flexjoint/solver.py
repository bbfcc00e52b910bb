"""Options of the continuous-time simulation engine."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._validation import positive
from .errors import ParameterError

STEP_RESOLUTION = 0.05
"""Automatic step: ``h · ω ≤ 0.05`` with ω the fastest of the plant's spring
frequency, the disturbances' and the reference's frequencies (rad/s). The
controller's fast modes do not enter: the exponential integrator takes them
exactly (:mod:`flexjoint.sim.exponential`). On both paper presets this is a
10 ms step (they set their own: 40 ms and 10 ms); ``tests/test_simulation.py``
checks them against an independent DOP853 solve and as the step halves."""
MAX_FRACTIONS = 64
"""Most output samples inside one step (each fraction of a step has its own
continuous-output coefficients)."""


@dataclass(frozen=True)
class SolverOptions:
    """How the closed loop is integrated.

    Parameters
    ----------
    step : float or None
        Integration step h, s (> 0). ``None`` chooses ``h`` from the plant's and
        the signals' frequencies (:data:`STEP_RESOLUTION`). Either is made
        commensurate with the output grid.
    state_bound : float
        A run whose |q|, |θ| (rad) or |q̇|, |θ̇| (rad/s) exceeds this is stopped
        as diverged (> 0).
    """

    step: float | None = None
    state_bound: float = 1e6

    def __post_init__(self) -> None:
        if self.step is not None:
            object.__setattr__(self, "step", positive("solver.step", self.step))
        object.__setattr__(self, "state_bound", positive("solver.state_bound", self.state_bound))

    def grid(self, output_step: float, frequency: float, duration: float) -> Grid:
        """The integration step and its relation to the output grid; see :class:`Grid`.

        ``frequency`` (rad/s, the fastest the plant and signals move) sets the
        automatic step. The step is the largest ``output_step · up/down``
        (``down ≤ 8``, ``up ≤`` :data:`MAX_FRACTIONS`) not above the wanted one,
        so outputs fall at fixed fractions of a step.
        """
        if self.step is not None and self.step > duration:
            raise ParameterError(
                f"solver.step ({self.step:g} s) must not exceed the duration ({duration:g} s)"
            )
        if self.step is not None:
            wanted = self.step
        else:
            wanted = min(STEP_RESOLUTION / max(frequency, 1e-12), duration)
        n_out = round(duration / output_step)
        ratio = wanted / output_step * (1 + 1e-12)
        if ratio >= 1.0:
            up, down = max(
                (
                    (min(math.floor(ratio * d), MAX_FRACTIONS), d)
                    for d in range(1, MAX_DENOMINATOR + 1)
                ),
                key=lambda pair: (pair[0] / pair[1], -pair[1]),
            )
        else:
            up, down = 1, math.ceil(1.0 / ratio)
        if down > 10_000:
            raise ParameterError(
                f"solver.step {wanted:g} s is too small for output_step {output_step:g} s "
                "(at most 10000 steps per output sample)"
            )
        return Grid(output_step * up / down, up, down, n_out, output_step)


MAX_DENOMINATOR = 8
"""Largest ``down`` of a step ``output_step · up/down`` above one output step."""


@dataclass(frozen=True)
class Grid:
    """Integration nodes ``k·step`` and output samples ``o·output_step`` on one time axis.

    ``step = output_step · up / down``: output ``o`` lies at ``o·down/up`` steps,
    so its position inside a step is an exact fraction.
    """

    step: float
    up: int
    down: int
    n_out: int
    output_step: float

    @property
    def n_steps(self) -> int:
        """Steps covering ``n_out`` output samples."""
        return -(-self.n_out * self.down // self.up)

    def half_step_times(self) -> NDArray[np.float64]:
        """``j · step/2`` for ``j = 0 .. 2·n_steps``, s."""
        return np.asarray(np.arange(2 * self.n_steps + 1) * (0.5 * self.step), dtype=np.float64)

    def output_times(self) -> NDArray[np.float64]:
        """``o · output_step`` for ``o = 0 .. n_out``, s."""
        return np.asarray(np.arange(self.n_out + 1) * self.output_step, dtype=np.float64)
