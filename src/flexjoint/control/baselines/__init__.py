"""Baseline controllers to compare EID with, each in the :class:`Controller` form."""

from .eso import ESOSettings as ESOSettings
from .eso import eso_controller as eso_controller
from .fl import FLMeasurement as FLMeasurement
from .fl import FLSettings as FLSettings
from .fl import fl_controller as fl_controller
from .pd import PDSettings as PDSettings
from .pd import pd_controller as pd_controller
from .smc import SMCSettings as SMCSettings
from .smc import smc_controller as smc_controller
