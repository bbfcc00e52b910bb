"""Controllers: the EID controller and its building blocks."""

from .converter import converter_torque as converter_torque
from .eid import EIDController as EIDController
from .linear import LinearPart as LinearPart
from .tracker import tracker_matrices as tracker_matrices
