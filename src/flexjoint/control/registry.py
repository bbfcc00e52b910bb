"""Controller types by name: settings in a scenario -> a :class:`Controller`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Union

from ..design.eid import EIDSettings
from ..design.filters import LowPassFilter
from ..design.gains import FeedbackWeights, ObserverWeights
from ..design.observer_eid import ObserverEIDDesign, ObserverEIDSettings
from ..errors import ScenarioError
from .base import Controller
from .baselines import (
    ESOSettings,
    FLMeasurement,
    FLSettings,
    PDSettings,
    SMCSettings,
    eso_controller,
    fl_controller,
    pd_controller,
    smc_controller,
)
from .baselines.fl import ORACLE_Q2
from .eid import eid_controller
from .eid_observer import observer_eid_controller

if TYPE_CHECKING:
    from ..scenario import Scenario

ControllerSettings = Union[  # noqa: UP007
    EIDSettings, ObserverEIDSettings, PDSettings, FLSettings, ESOSettings, SMCSettings
]

CONTROLLER_NAMES = ("eid", "pd", "fl", "fl-oracle", "eso", "smc")
"""Names the compare command accepts; ``fl-oracle`` is FL with full-state measurement."""

PAPER_EID = EIDSettings(
    gamma=300.0,
    observer=ObserverWeights(rho=1e6),
    feedback=FeedbackWeights(q2=150.0),
    lowpass=LowPassFilter(time_constant=0.03),
)
"""The paper's position design (50), for scenarios that hold no EID settings."""


def controller_name(settings: ControllerSettings) -> str:
    """The name of ``settings`` in :data:`CONTROLLER_NAMES`."""
    if isinstance(settings, FLSettings) and settings.measurement is FLMeasurement.ORACLE:
        return "fl-oracle"
    return settings.type


def build_controller(scenario: Scenario) -> Controller:
    """The controller of ``scenario.controller``, designed from ``scenario.nominal``."""
    settings = scenario.controller
    nominal = scenario.nominal
    if isinstance(settings, ObserverEIDSettings):
        design = scenario.design
        assert isinstance(design, ObserverEIDDesign)
        return observer_eid_controller(design)
    if isinstance(settings, EIDSettings):
        design_t = scenario.design
        assert not isinstance(design_t, ObserverEIDDesign)
        return eid_controller(design_t)
    if isinstance(settings, PDSettings):
        return pd_controller(nominal, settings)
    if isinstance(settings, FLSettings):
        return fl_controller(nominal, settings)
    if isinstance(settings, ESOSettings):
        return eso_controller(nominal, settings)
    return smc_controller(nominal, settings)


def settings_for(name: str, scenario: Scenario) -> ControllerSettings:
    """Settings of controller ``name`` on ``scenario``.

    The scenario's own settings if it uses that controller; otherwise the
    type's documented defaults (``examples/tune_baselines.py`` shows how they
    were chosen). EID defaults to the scenario's EID settings, or the paper's
    (50) for a scenario holding a baseline.
    """
    own = scenario.controller
    if controller_name(own) == name:
        return own
    if name == "eid":
        return own if isinstance(own, (EIDSettings, ObserverEIDSettings)) else PAPER_EID
    if name == "pd":
        return PDSettings()
    if name == "fl":
        return FLSettings()
    if name == "fl-oracle":
        return FLSettings(feedback=FeedbackWeights(q2=ORACLE_Q2), measurement=FLMeasurement.ORACLE)
    if name == "eso":
        return ESOSettings()
    if name == "smc":
        return SMCSettings()
    raise ScenarioError(f"controller must be one of {', '.join(CONTROLLER_NAMES)}, got {name!r}")
