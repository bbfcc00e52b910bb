"""Simulation engines and their result object."""

from .continuous import simulate as simulate
from .options import SolverOptions as SolverOptions
from .result import SimulationResult as SimulationResult
from .result import Status as Status
