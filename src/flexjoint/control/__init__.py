"""Controllers: the EID controller and its building blocks."""

from .base import Controller as Controller
from .converter import converter_torque as converter_torque
from .eid import eid_controller as eid_controller
from .laws import TorqueLaw as TorqueLaw
from .linear import LinearPart as LinearPart
from .tracker import tracker_matrices as tracker_matrices
