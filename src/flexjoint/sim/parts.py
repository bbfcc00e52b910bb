"""What an engine is given besides the plant, the disturbances, the reference and the
controller: the run's length, output grid, torque limit and solver."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..model.actuator import DCMotor
from ..model.params import PlantParameters
from ..solver import SolverOptions


@dataclass(frozen=True)
class RunOptions:
    """The options of one run (or of every run of a batch).

    Parameters
    ----------
    duration : float
        Simulated time, s.
    output_step : float
        Spacing of the returned samples of the continuous engine, s.
    torque_limit : float
        Actuator saturation ``|τ| ≤ torque_limit``, N·m (``inf`` for none).
    solver : SolverOptions
        Integration step and divergence bound.
    name : str
        Carried into the result, for messages and figures.
    model : PlantParameters, optional
        The plant the integrator's linear part is built on (its ``mgL``, ``J``,
        ``K``; the motor inertia is always the true one): the design's nominal
        for a scenario, so that a batch row equals its single run. ``None``:
        the true plant (of the first run, in a batch).
    motor : DCMotor, optional
        A voltage-driven DC motor between the command (limited to ``torque_limit``)
        and the plant; ``None`` applies the command as torque.
    """

    duration: float
    output_step: float = 1e-3
    torque_limit: float = math.inf
    solver: SolverOptions = field(default_factory=SolverOptions)
    name: str = ""
    model: PlantParameters | None = None
    motor: DCMotor | None = None
