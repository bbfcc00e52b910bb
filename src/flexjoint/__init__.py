"""flexjoint: robust position-only control of uncertain flexible-joint manipulators.

The equivalent-input-disturbance (EID) method: a time-derivative tracker,
a converter, a full-order observer, an EID estimator with a low-pass filter
and an LQR state feedback, designed from the nominal model and certified by
the conditions after (46).

>>> import flexjoint
>>> scenario = flexjoint.load_scenario("paper-position")
>>> scenario.design.certificate.certified
True

Every name a scenario is built from is exported here, so a scenario can be
written in Python as in a file (:class:`Scenario`).
"""

from typing import TYPE_CHECKING, Any

from ._version import __version__ as __version__

if TYPE_CHECKING:
    from .analysis.metrics import Metrics as Metrics
    from .analysis.metrics import compute_metrics as compute_metrics
    from .control.arm_base import ArmController as ArmController
    from .control.arm_eid import arm_eid_controller as arm_eid_controller
    from .control.base import Controller as Controller
    from .control.baselines import ESOSettings as ESOSettings
    from .control.baselines import FLMeasurement as FLMeasurement
    from .control.baselines import FLSettings as FLSettings
    from .control.baselines import PDSettings as PDSettings
    from .control.baselines import SMCSettings as SMCSettings
    from .control.digital import AntiWindup as AntiWindup
    from .control.digital import DigitalController as DigitalController
    from .control.digital import DigitalSettings as DigitalSettings
    from .control.discretize import Discretization as Discretization
    from .control.eid import eid_controller as eid_controller
    from .control.registry import ControllerEntry as ControllerEntry
    from .control.registry import DesignContext as DesignContext
    from .control.registry import on_nominal as on_nominal
    from .control.registry import register_controller as register_controller
    from .design.arm_eid import ArmEIDDesign as ArmEIDDesign
    from .design.certificate import StabilityCertificate as StabilityCertificate
    from .design.eid import EIDDesign as EIDDesign
    from .design.eid import EIDSettings as EIDSettings
    from .design.eid import ObserverStart as ObserverStart
    from .design.eid import TrackerStart as TrackerStart
    from .design.filters import FilterKind as FilterKind
    from .design.filters import LowPassFilter as LowPassFilter
    from .design.gains import FeedbackWeights as FeedbackWeights
    from .design.gains import ObserverWeighting as ObserverWeighting
    from .design.gains import ObserverWeights as ObserverWeights
    from .design.kalman import KalmanWeights as KalmanWeights
    from .design.observer_eid import ObserverEIDSettings as ObserverEIDSettings
    from .errors import DesignError as DesignError
    from .errors import FlexjointError as FlexjointError
    from .errors import FlexjointWarning as FlexjointWarning
    from .errors import ParameterError as ParameterError
    from .errors import ScenarioError as ScenarioError
    from .model.actuator import ActuatorDynamics as ActuatorDynamics
    from .model.arm import ArmParameters as ArmParameters
    from .model.arm import ArmPerturbation as ArmPerturbation
    from .model.arm import Joint as Joint
    from .model.arm import Link as Link
    from .model.disturbance import Constant as Constant
    from .model.disturbance import Disturbances as Disturbances
    from .model.disturbance import Sinusoid as Sinusoid
    from .model.disturbance import Sum as Sum
    from .model.disturbance import Velocity as Velocity
    from .model.disturbance import Viscous as Viscous
    from .model.params import Perturbation as Perturbation
    from .model.params import PerturbationMode as PerturbationMode
    from .model.params import PlantParameters as PlantParameters
    from .model.plant import InitialState as InitialState
    from .model.sensors import SensorModel as SensorModel
    from .model.uncertainty import UncertaintySet as UncertaintySet
    from .reference import FilteredSinusoid as FilteredSinusoid
    from .reference import Multisine as Multisine
    from .reference import RestToRest as RestToRest
    from .reference import SetPoint as SetPoint
    from .scenario import Scenario as Scenario
    from .scenario_files import load_scenario as load_scenario
    from .scenario_files import preset_names as preset_names
    from .sim.arm import simulate_arm as simulate_arm
    from .sim.digital_build import digital_controller as digital_controller
    from .sim.dispatch import simulate as simulate
    from .sim.dispatch import simulate_sampled as simulate_sampled
    from .sim.result import SimulationResult as SimulationResult
    from .sim.result import Status as Status
    from .solver import SolverOptions as SolverOptions
    from .specification import Specification as Specification

_EXPORTS = {
    "ArmParameters": ".model.arm",
    "ArmPerturbation": ".model.arm",
    "Joint": ".model.arm",
    "Link": ".model.arm",
    "ArmEIDDesign": ".design.arm_eid",
    "ArmController": ".control.arm_base",
    "arm_eid_controller": ".control.arm_eid",
    "simulate_arm": ".sim.arm",
    "Metrics": ".analysis.metrics",
    "compute_metrics": ".analysis.metrics",
    "Controller": ".control.base",
    "ESOSettings": ".control.baselines",
    "FLMeasurement": ".control.baselines",
    "FLSettings": ".control.baselines",
    "PDSettings": ".control.baselines",
    "SMCSettings": ".control.baselines",
    "AntiWindup": ".control.digital",
    "DigitalController": ".control.digital",
    "DigitalSettings": ".control.digital",
    "Discretization": ".control.discretize",
    "eid_controller": ".control.eid",
    "ControllerEntry": ".control.registry",
    "DesignContext": ".control.registry",
    "on_nominal": ".control.registry",
    "register_controller": ".control.registry",
    "StabilityCertificate": ".design.certificate",
    "EIDDesign": ".design.eid",
    "EIDSettings": ".design.eid",
    "ObserverStart": ".design.eid",
    "TrackerStart": ".design.eid",
    "FilterKind": ".design.filters",
    "LowPassFilter": ".design.filters",
    "FeedbackWeights": ".design.gains",
    "ObserverWeighting": ".design.gains",
    "ObserverWeights": ".design.gains",
    "KalmanWeights": ".design.kalman",
    "ObserverEIDSettings": ".design.observer_eid",
    "DesignError": ".errors",
    "FlexjointError": ".errors",
    "FlexjointWarning": ".errors",
    "ParameterError": ".errors",
    "ScenarioError": ".errors",
    "ActuatorDynamics": ".model.actuator",
    "Constant": ".model.disturbance",
    "Disturbances": ".model.disturbance",
    "Sinusoid": ".model.disturbance",
    "Sum": ".model.disturbance",
    "Velocity": ".model.disturbance",
    "Viscous": ".model.disturbance",
    "Perturbation": ".model.params",
    "PerturbationMode": ".model.params",
    "PlantParameters": ".model.params",
    "InitialState": ".model.plant",
    "SensorModel": ".model.sensors",
    "UncertaintySet": ".model.uncertainty",
    "FilteredSinusoid": ".reference",
    "Multisine": ".reference",
    "RestToRest": ".reference",
    "SetPoint": ".reference",
    "Scenario": ".scenario",
    "load_scenario": ".scenario_files",
    "preset_names": ".scenario_files",
    "digital_controller": ".sim.digital_build",
    "simulate": ".sim.dispatch",
    "simulate_sampled": ".sim.dispatch",
    "SimulationResult": ".sim.result",
    "Status": ".sim.result",
    "SolverOptions": ".solver",
    "Specification": ".specification",
}
"""Where each public name lives: imported on first use (PEP 562), so that a command
that needs little (``flexjoint scenarios``, ``--help``) loads little."""


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        import importlib

        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'flexjoint' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "ActuatorDynamics",
    "AntiWindup",
    "ArmController",
    "ArmEIDDesign",
    "ArmParameters",
    "ArmPerturbation",
    "Constant",
    "Controller",
    "ControllerEntry",
    "DesignContext",
    "DesignError",
    "DigitalController",
    "DigitalSettings",
    "Discretization",
    "Disturbances",
    "EIDDesign",
    "EIDSettings",
    "ESOSettings",
    "FLMeasurement",
    "FLSettings",
    "FeedbackWeights",
    "FilterKind",
    "FilteredSinusoid",
    "FlexjointError",
    "FlexjointWarning",
    "InitialState",
    "Joint",
    "KalmanWeights",
    "Link",
    "LowPassFilter",
    "Metrics",
    "Multisine",
    "ObserverEIDSettings",
    "ObserverStart",
    "ObserverWeighting",
    "ObserverWeights",
    "PDSettings",
    "ParameterError",
    "Perturbation",
    "PerturbationMode",
    "PlantParameters",
    "RestToRest",
    "SMCSettings",
    "Scenario",
    "ScenarioError",
    "SensorModel",
    "SetPoint",
    "SimulationResult",
    "Sinusoid",
    "SolverOptions",
    "Specification",
    "StabilityCertificate",
    "Status",
    "Sum",
    "TrackerStart",
    "UncertaintySet",
    "Velocity",
    "Viscous",
    "__version__",
    "arm_eid_controller",
    "compute_metrics",
    "digital_controller",
    "eid_controller",
    "load_scenario",
    "on_nominal",
    "preset_names",
    "register_controller",
    "simulate",
    "simulate_arm",
    "simulate_sampled",
]
