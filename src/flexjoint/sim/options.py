"""Options of the continuous-time simulation engine."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validation import positive
from ..errors import ParameterError

RK4_STEP_LIMIT = 1.8
"""Auto step rule: ``h · λ_max ≤ 1.8`` with λ_max the largest of the controller's
linear-part eigenvalue moduli (the tracker's γ on the presets) and the joint's
spring frequency. RK4 is stable to ``h·|λ| ≈ 2.8`` and the closed loop's fastest
poles sit near ``−1.17 γ`` on the presets, so this keeps a margin of 1.3.
Measured against an independent DOP853 solve (rtol 1e-10): 1.3e-10 rad in q,
5e-8 rad in θ on the position preset (h = 6 ms); 1e-11 rad on the tracking
preset (h = 1 ms, the output step)."""


@dataclass(frozen=True)
class SolverOptions:
    """How the closed loop is integrated.

    Parameters
    ----------
    step : float or None
        RK4 step h, s (> 0). ``None`` chooses ``h`` from the fastest mode
        (:data:`RK4_STEP_LIMIT`) and makes it commensurate with the output grid.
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

    def grid(self, output_step: float, fastest_mode: float, duration: float) -> Grid:
        """The RK4 step and its relation to the output grid; see :class:`Grid`.

        ``fastest_mode`` (rad/s) sets the automatic step.
        """
        wanted = self.step if self.step is not None else RK4_STEP_LIMIT / fastest_mode
        n_out = round(duration / output_step)
        # 0.1 % slack: eigenvalue moduli of the repeated tracker pole carry ~1e-4 error
        ratio = wanted / output_step * (1 + 1e-3)
        if ratio >= 1.0:
            up = math.floor(ratio)
            return Grid(up * output_step, up, 1, n_out)
        down = math.ceil(1.0 / ratio)
        if down > 10_000:
            raise ParameterError(
                f"solver.step {wanted:g} s is too small for output_step {output_step:g} s "
                "(at most 10000 steps per output sample)"
            )
        return Grid(output_step / down, 1, down, n_out)


@dataclass(frozen=True)
class Grid:
    """RK4 nodes and output samples on one time axis.

    Either ``step = up · output_step`` (outputs interpolated between nodes) or
    ``step = output_step / down``. Time-only inputs are tabulated once on a
    fine grid that contains both the half steps and the output samples.
    """

    step: float
    up: int
    down: int
    n_out: int

    @property
    def n_steps(self) -> int:
        """RK4 steps covering ``n_out`` output samples."""
        return -(-self.n_out * self.down // self.up)

    @property
    def fine_step(self) -> float:
        """Spacing of the fine grid, s."""
        output_step = self.step * self.down / self.up
        if self.down > 1 or self.up % 2:
            return self.step / 2 if self.down > 1 else output_step / 2
        return output_step

    @property
    def half_stride(self) -> int:
        """Fine-grid samples per half step."""
        return round(0.5 * self.step / self.fine_step)

    @property
    def out_stride(self) -> int:
        """Fine-grid samples per output sample."""
        return round(self.step * self.down / self.up / self.fine_step)

    def fine_times(self) -> NDArray[np.float64]:
        """Times of the fine grid, covering the last node and the last output, s."""
        count = max(2 * self.n_steps * self.half_stride, self.n_out * self.out_stride) + 1
        return np.asarray(np.arange(count) * self.fine_step, dtype=np.float64)
