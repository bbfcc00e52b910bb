"""flexjoint: robust position-only control of uncertain flexible-joint manipulators.

The equivalent-input-disturbance (EID) method: a time-derivative tracker,
a converter, a full-order observer, an EID estimator with a low-pass filter
and an LQR state feedback, designed from the nominal model and certified by
the conditions after (46).

>>> import flexjoint
>>> scenario = flexjoint.load_scenario("paper-position")
>>> scenario.design.certificate.certified
True
"""

from ._version import __version__ as __version__
from .analysis.metrics import Metrics as Metrics
from .analysis.metrics import compute_metrics as compute_metrics
from .control.base import Controller as Controller
from .control.digital import AntiWindup as AntiWindup
from .control.digital import DigitalController as DigitalController
from .control.digital import DigitalSettings as DigitalSettings
from .control.discretize import Discretization as Discretization
from .control.eid import eid_controller as eid_controller
from .design.certificate import StabilityCertificate as StabilityCertificate
from .design.eid import EIDDesign as EIDDesign
from .design.eid import EIDSettings as EIDSettings
from .errors import DesignError as DesignError
from .errors import FlexjointError as FlexjointError
from .errors import ParameterError as ParameterError
from .errors import ScenarioError as ScenarioError
from .scenario import Scenario as Scenario
from .scenario_files import load_scenario as load_scenario
from .scenario_files import preset_names as preset_names
from .sim.actuator import ActuatorDynamics as ActuatorDynamics
from .sim.dispatch import simulate as simulate
from .sim.result import SimulationResult as SimulationResult
from .sim.result import Status as Status
from .sim.sampled import digital_controller as digital_controller
from .sim.sampled import simulate_sampled as simulate_sampled
from .sim.sensors import SensorModel as SensorModel
