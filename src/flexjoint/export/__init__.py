"""Taking a controller to a rig: dependency-free C99 (``flexjoint export``)."""

from .c_export import export_c as export_c
from .model import ControllerModel as ControllerModel
from .model import controller_model as controller_model
