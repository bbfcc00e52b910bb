"""The controller registry: one entry per controller type, read by the scenario-file
reader, the command line and ``compare``.

An entry names the type, its settings dataclass, how to build the
:class:`~flexjoint.control.base.Controller` from the nominal model, its settings
and the :class:`DesignContext` of the loop it will run in (never from a scenario:
the registry imports nothing above the control layer), and which settings
``compare`` uses when a scenario holds another type. The ``[controller]``
keys of a scenario file are the settings dataclass's fields
(:func:`flexjoint._schema.dataclass_keys`), so an entry needs no file-format
code of its own. A new controller is its own module plus one :func:`register_controller`
call (``docs/architecture.md`` has a worked example).
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from .._io import quote
from .._schema import Key, Table, describe, read_dataclass
from ..design.cache import eid_design, observer_design
from ..design.eid import EIDDesign, EIDSettings
from ..design.filters import LowPassFilter
from ..design.gains import FeedbackWeights, ObserverWeights
from ..design.observer_eid import ObserverEIDDesign, ObserverEIDSettings
from ..errors import ParameterError, ScenarioError
from ..model.params import PlantParameters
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
    from ..model.arm import ArmParameters
    from .arm_base import ArmController


@dataclass(frozen=True)
class DesignContext:
    """What a design may need besides the nominal model and its settings: where its loop
    runs. Only the Kalman estimator's EID design reads it.

    Parameters
    ----------
    noise_sample_time : float or None
        Period of the readings' noise, s (the digital loop's sample time, or
        ``[controller.kalman] sample_time``); ``None`` where none is given.
    linearization_angle : float or None
        Link angle an observer design is linearised at, rad.
    name : str
        The scenario's name, for messages.
    """

    noise_sample_time: float | None = None
    linearization_angle: float | None = None
    name: str = "scenario"


class ControllerSettings(Protocol):
    """What every controller's settings dataclass has: its ``[controller] type``."""

    @property
    def type(self) -> str: ...


@dataclass(frozen=True)
class ControllerEntry:
    """One controller type.

    Parameters
    ----------
    name : str
        Its name for ``compare --controllers`` (``fl-oracle``).
    settings_type : type or tuple of types
        The settings dataclass(es); the fields are the ``[controller]`` keys.
    build : callable
        ``build(nominal, settings, context) -> Controller``: designed from the
        nominal :class:`~flexjoint.model.params.PlantParameters` with ``settings``
        (an instance of ``settings_type``) for the loop of ``context``
        (:class:`DesignContext`); :func:`on_nominal` adapts a
        ``builder(nominal, settings)``.
    defaults : callable
        ``defaults(own) -> settings``: what ``compare`` runs on a scenario whose
        controller settings ``own`` are another controller's.
    toml_type : str
        Its ``[controller] type`` (default: ``name``); entries sharing one are
        told apart by ``matches``.
    matches : callable, optional
        ``matches(settings) -> bool`` where several entries share a settings type.
    read_toml : callable, optional
        ``read_toml(table) -> settings`` where the generic reader of
        ``settings_type`` does not fit (the EID estimator choice).
    certified : bool
        The design has a stability certificate: ``allow_uncertified`` applies.
    summary : str
        One line for ``--help`` and the docs.
    build_arm : callable, optional
        ``build_arm(nominal_arm, settings) -> ArmController``: the controller on an
        n-joint arm, one chain per joint (:mod:`flexjoint.control.arm_baselines`).
    arm_defaults : callable, optional
        ``arm_defaults(own) -> settings``: what an arm comparison runs, from the arm
        scenario's per-joint settings ``own`` (a tuple).
    arm_refusal : str
        Why the controller does not run on an arm, where it has no ``build_arm``.
    """

    name: str
    settings_type: type | tuple[type, ...]
    build: Callable[[PlantParameters, Any, DesignContext], Controller]
    defaults: Callable[[Any], Any]
    toml_type: str = ""
    matches: Callable[[Any], bool] | None = None
    read_toml: Callable[[Table], Any] | None = None
    certified: bool = False
    summary: str = ""
    build_arm: Callable[[ArmParameters, Any], ArmController] | None = None
    arm_defaults: Callable[[Any], Any] | None = None
    arm_refusal: str = ""

    @property
    def file_type(self) -> str:
        """The ``[controller] type`` of this entry."""
        return self.toml_type or self.name


_ENTRIES: dict[str, ControllerEntry] = {}


def register_controller(entry: ControllerEntry) -> ControllerEntry:
    """Add ``entry`` to the registry (a name may be registered once)."""
    if not isinstance(entry, ControllerEntry):
        raise ParameterError(f"register takes a ControllerEntry, got {type(entry).__name__}")
    if entry.name in _ENTRIES:
        raise ParameterError(f"controller {entry.name!r} is registered already")
    _ENTRIES[entry.name] = entry
    return entry


def controller_names() -> tuple[str, ...]:
    """Every registered name, in registration order."""
    return tuple(_ENTRIES)


def entry_named(name: str) -> ControllerEntry:
    """The entry of ``name``; unknown names raise with the list."""
    if name not in _ENTRIES:
        raise ScenarioError(
            f"controller must be one of {', '.join(_ENTRIES)}, got {quote(str(name))}"
        )
    return _ENTRIES[name]


def entry_for(settings: object) -> ControllerEntry:
    """The entry whose settings ``settings`` are."""
    for entry in _ENTRIES.values():
        if isinstance(settings, entry.settings_type) and (
            entry.matches is None or entry.matches(settings)
        ):
            return entry
    raise ScenarioError(
        f"scenario controller must be the settings of a registered controller "
        f"({', '.join(_ENTRIES)}), got {describe(settings)}"
    )


def file_types() -> tuple[str, ...]:
    """The ``[controller] type`` values a scenario file may hold."""
    return tuple(dict.fromkeys(entry.file_type for entry in _ENTRIES.values()))


def file_entry(kind: object) -> ControllerEntry | None:
    """The entry that reads ``[controller] type = kind`` (the first registered)."""
    return next((e for e in _ENTRIES.values() if e.file_type == kind), None)


def read_controller(table: Table) -> Any:
    """The settings of a ``[controller]`` table (its ``type`` picks the entry)."""
    kind = table.data.get("type", "eid")
    entry = file_entry(kind)
    if entry is None:
        raise ScenarioError(
            f"scenario key {quote(table.key_path('type'))} must be one of "
            f"{', '.join(file_types())} for a controller, got {describe(kind)}"
        )
    if entry.read_toml is not None:
        return entry.read_toml(table)
    assert isinstance(entry.settings_type, type), "several settings types need a read_toml"
    return read_dataclass(entry.settings_type, table, extra={"type": Key(str)})


def on_nominal(
    builder: Callable[[PlantParameters, Any], Controller],
) -> Callable[[PlantParameters, Any, DesignContext], Controller]:
    """An entry's ``build`` from ``builder(nominal, settings)``: the form of a
    controller designed from the nominal model and its settings alone."""
    return lambda nominal, settings, context: builder(nominal, settings)


def controller_name(settings: object) -> str:
    """The registered name of ``settings``."""
    return entry_for(settings).name


def build_controller(
    nominal: PlantParameters, settings: Any, context: DesignContext | None = None
) -> Controller:
    """The controller of ``settings`` (a registered controller's), designed from
    ``nominal`` for the loop of ``context``."""
    return entry_for(settings).build(nominal, settings, context or DesignContext())


def settings_for(name: str, own: Any) -> Any:
    """Settings of controller ``name`` where a scenario holds the settings ``own``: those
    if they are that controller's, else the entry's defaults
    (``examples/tune_baselines.py`` shows how the baselines' were chosen)."""
    entry = entry_named(name)
    if entry_for(own) is entry:
        return own
    return entry.defaults(own)


# ---- the built-in controllers -------------------------------------------------------------
# The arm builders import the arm's model (compiled with numba) only when an arm is built:
# listing controllers or designing a single link must not load it.


def _arm_pd(arm: ArmParameters, settings: PDSettings) -> ArmController:
    from .arm_baselines import arm_pd_controller

    return arm_pd_controller(arm, settings)


def _arm_pd_settings(own: Any) -> PDSettings:
    from .arm_baselines import ARM_PD

    return ARM_PD


def _arm_fl(arm: ArmParameters, settings: FLSettings) -> ArmController:
    from .arm_baselines import arm_fl_controller

    _arm_tracker_only("fl", settings.measurement)
    return arm_fl_controller(arm, settings)


def _arm_eso(arm: ArmParameters, settings: ESOSettings) -> ArmController:
    from .arm_baselines import arm_eso_controller

    return arm_eso_controller(arm, settings)


def _arm_smc(arm: ArmParameters, settings: SMCSettings) -> ArmController:
    from .arm_baselines import arm_smc_controller

    _arm_tracker_only("smc", settings.measurement)
    return arm_smc_controller(arm, settings)


def _arm_tracker_only(name: str, measurement: FLMeasurement) -> None:
    if measurement is not FLMeasurement.TRACKER:
        raise ScenarioError(
            f"{name} on an arm reads each joint's derivatives from the tracker (13); "
            f'controller.measurement = "{measurement.value}" is a single link\'s'
        )


def _kalman_of(own: Any) -> dict[str, Any]:
    """fl's and smc's derivatives where a scenario's EID design uses the Kalman
    estimator: the same filter (``measurement = "kalman"``), else the tracker's."""
    if isinstance(own, ObserverEIDSettings):
        return {"measurement": FLMeasurement.KALMAN, "kalman": own.kalman}
    return {}


def _fl_build(nominal: PlantParameters, settings: FLSettings, context: DesignContext) -> Controller:
    return fl_controller(nominal, settings, context.noise_sample_time)


def _smc_build(
    nominal: PlantParameters, settings: SMCSettings, context: DesignContext
) -> Controller:
    return smc_controller(nominal, settings, context.noise_sample_time)


def _arm_smc_settings(own: Any) -> SMCSettings:
    from .arm_baselines import ARM_SMC

    gamma = getattr(own[0], "gamma", ARM_SMC.gamma)
    return SMCSettings(surface_pole=ARM_SMC.surface_pole, switching_gain=ARM_SMC.switching_gain,
                       boundary_layer=ARM_SMC.boundary_layer, gamma=gamma)


PAPER_EID = EIDSettings(
    gamma=300.0,
    observer=ObserverWeights(rho=1e6),
    feedback=FeedbackWeights(q2=150.0),
    lowpass=LowPassFilter(time_constant=0.03),
)
"""The paper's position design (50), for scenarios that hold no EID settings."""

ESTIMATORS = ("tracker", "observer")
EID_KEYS = {"type": Key(str), "estimator": Key(str, choices=ESTIMATORS)}
EID_NAMES = {"lowpass": "filter"}
"""``[controller.filter]`` holds the settings' ``lowpass``."""


def _read_eid(table: Table) -> EIDSettings | ObserverEIDSettings:
    """``[controller]`` of type eid: the tracker (13) or, with ``estimator =
    "observer"``, the Kalman estimator."""
    estimator = table.data.get("estimator", "tracker")
    if not isinstance(estimator, str) or estimator not in ESTIMATORS:
        raise ScenarioError(
            f"scenario key {quote(table.key_path('estimator'))} must be one of "
            f"{', '.join(ESTIMATORS)}, got {describe(estimator)}"
        )
    cls = ObserverEIDSettings if estimator == "observer" else EIDSettings
    settings: EIDSettings | ObserverEIDSettings = read_dataclass(
        cls, table, names=EID_NAMES, extra=EID_KEYS
    )
    return settings


def _build_eid(
    nominal: PlantParameters, settings: EIDSettings | ObserverEIDSettings, context: DesignContext
) -> Controller:
    if isinstance(settings, ObserverEIDSettings):
        return design_controller(eid_observer_design(nominal, settings, context))
    return design_controller(eid_design(nominal, settings))


_CONTROLLERS: weakref.WeakKeyDictionary[EIDDesign | ObserverEIDDesign, Controller] = (
    weakref.WeakKeyDictionary()
)


def design_controller(design: EIDDesign | ObserverEIDDesign) -> Controller:
    """The EID controller of ``design`` (the tracker's or the Kalman estimator's), built
    once per design object (the design cache makes one object per value). The engines
    cache their integrator's coefficients per controller object, so a new controller
    each run recomputed them: 90 ms of each ``tracking-observer`` run."""
    if design not in _CONTROLLERS:
        _CONTROLLERS[design] = (
            observer_eid_controller(design) if isinstance(design, ObserverEIDDesign)
            else eid_controller(design)
        )
    return _CONTROLLERS[design]


def eid_observer_design(
    nominal: PlantParameters, settings: ObserverEIDSettings, context: DesignContext
) -> ObserverEIDDesign:
    """The Kalman estimator's EID design for the loop of ``context`` (remembered by
    value, :mod:`flexjoint.design.cache`)."""
    Ts = settings.kalman.sample_time or context.noise_sample_time
    if Ts is None:
        raise ScenarioError(
            f"scenario {context.name!r}: estimator 'observer' of a continuous controller needs "
            "'controller.kalman.sample_time' (the period of the readings' noise) or "
            "'controller.sample_time'"
        )
    angle = settings.linearization_angle
    if angle is None:
        angle = context.linearization_angle
    if angle is None:
        raise ScenarioError(f"scenario {context.name!r}: the observer design needs a "
                            "linearisation angle (controller.linearization_angle)")
    return observer_design(nominal, settings, Ts, angle)


def _own_eid(own: Any) -> EIDSettings | ObserverEIDSettings:
    return own if isinstance(own, (EIDSettings, ObserverEIDSettings)) else PAPER_EID


for _entry in (
    ControllerEntry(
        name="eid",
        settings_type=(EIDSettings, ObserverEIDSettings),
        build=_build_eid,
        defaults=_own_eid,
        read_toml=_read_eid,
        certified=True,
        summary="the paper's EID controller: tracker (13) or Kalman estimator",
    ),
    ControllerEntry(
        name="pd",
        settings_type=PDSettings,
        build=on_nominal(pd_controller),
        defaults=lambda own: PDSettings(),
        summary="PD on the motor angle with gravity compensation (Tomei 1991)",
        build_arm=_arm_pd,
        arm_defaults=_arm_pd_settings,
    ),
    ControllerEntry(
        name="fl",
        settings_type=FLSettings,
        build=_fl_build,
        defaults=lambda own: FLSettings(**_kalman_of(own)),
        matches=lambda c: c.measurement is not FLMeasurement.ORACLE,
        summary="feedback linearisation on the tracker's (or EID's Kalman filter's) derivatives",
        build_arm=_arm_fl,
        arm_defaults=lambda own: FLSettings(
            feedback=own[0].feedback, gamma=getattr(own[0], "gamma", FLSettings().gamma)
        ),
    ),
    ControllerEntry(
        name="fl-oracle",
        settings_type=FLSettings,
        build=_fl_build,
        defaults=lambda own: FLSettings(
            feedback=FeedbackWeights(q2=ORACLE_Q2), measurement=FLMeasurement.ORACLE
        ),
        toml_type="fl",
        matches=lambda c: c.measurement is FLMeasurement.ORACLE,
        summary="feedback linearisation with full-state measurement (a bound, not a rival)",
        arm_refusal="it measures the velocities; an arm controller reads the link and motor "
        "angles only",
    ),
    ControllerEntry(
        name="eso",
        settings_type=ESOSettings,
        build=on_nominal(eso_controller),
        defaults=lambda own: ESOSettings(),
        summary="linear ADRC: extended state observer on the flat output",
        build_arm=_arm_eso,
        arm_defaults=lambda own: ESOSettings(),
    ),
    ControllerEntry(
        name="smc",
        settings_type=SMCSettings,
        build=_smc_build,
        defaults=lambda own: SMCSettings(**_kalman_of(own)),
        summary="sliding mode, boundary layer, on the tracker's (or EID's Kalman filter's) "
        "derivatives",
        build_arm=_arm_smc,
        arm_defaults=_arm_smc_settings,
    ),
):
    register_controller(_entry)

CONTROLLER_NAMES = controller_names()
"""The built-in names (``eid`` covers both estimators); :func:`controller_names`
also lists those registered later."""
