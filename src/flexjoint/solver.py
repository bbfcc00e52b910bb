"""Options of the continuous-time simulation engine."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._validation import positive
from .errors import ParameterError

RK4_STEP_LIMIT = 1.0
"""Automatic step: ``h · λ_max ≤ 1`` with λ_max the largest of the controller's
linear-part eigenvalue moduli (the tracker's γ on the presets) and the joint's
spring frequency. RK4 is stable to ``h·|λ| ≈ 2.8`` and the presets' fastest
closed-loop poles sit near ``−1.17 γ``; up to ``h·γ ≈ 1.8`` the link angle stays
within 1e-9 rad, but a start that excites the tracker (the tracking preset's
first 0.1 s) needs ``h·γ ≲ 0.5`` for the torque to be right to 0.03 N·m. A
scenario with a smooth start may set a larger ``solver.step`` (the position
preset uses 6 ms; ``tests/test_simulation.py`` checks both presets)."""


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

        ``fastest_mode`` (rad/s) sets the automatic step. The step is the largest
        ``output_step · up/down`` (``down ≤ 8``) not above the wanted one, so
        outputs fall at fixed fractions of a step.
        """
        if self.step is not None and self.step > duration:
            raise ParameterError(
                f"solver.step ({self.step:g} s) must not exceed the duration ({duration:g} s)"
            )
        wanted = self.step if self.step is not None else RK4_STEP_LIMIT / fastest_mode
        n_out = round(duration / output_step)
        # automatic steps get 0.1 % slack: the repeated tracker pole's computed
        # moduli carry ~1e-4 relative error
        slack = 1e-3 if self.step is None else 1e-12
        ratio = wanted / output_step * (1 + slack)
        if ratio >= 1.0:
            up, down = max(
                ((math.floor(ratio * d), d) for d in range(1, MAX_DENOMINATOR + 1)),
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
    """RK4 nodes ``k·step`` and output samples ``o·output_step`` on one time axis.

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
        """RK4 steps covering ``n_out`` output samples."""
        return -(-self.n_out * self.down // self.up)

    def half_step_times(self) -> NDArray[np.float64]:
        """``j · step/2`` for ``j = 0 .. 2·n_steps``, s."""
        return np.asarray(np.arange(2 * self.n_steps + 1) * (0.5 * self.step), dtype=np.float64)

    def output_times(self) -> NDArray[np.float64]:
        """``o · output_step`` for ``o = 0 .. n_out``, s."""
        return np.asarray(np.arange(self.n_out + 1) * self.output_step, dtype=np.float64)
