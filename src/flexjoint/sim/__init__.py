"""Simulation engines and their result object."""

from .dispatch import simulate as simulate
from .result import SimulationResult as SimulationResult
from .result import Status as Status
