"""Scenario files: the TOML layout, read into a validated :class:`Scenario`.

Layout (every table optional unless marked; see the shipped presets)::

    name, description, duration, output_step       top level
    [plant]          m, L, I, J, K, g              (required)
    [perturbation]   mode, m, L, I, J, K, tie_J_to_mL2
    [initial_state]  q, theta, q_dot, theta_dot
    [[disturbance.link]] / [[disturbance.motor]]   type = constant | sinusoid | viscous
    [reference]      type = setpoint | filtered-sinusoid | rest-to-rest   (required)
    [controller]     type = "eid" (default), estimator = "tracker" (default):
                     gamma, disturbance_bandwidth, tracker_start, observer_start,
                     allow_uncertified  (required)
      [controller.observer] rho, q1, r1, weighting
      [controller.feedback] q2, r2, bandwidth
      [controller.filter]   time_constant, order, kind
                     type = "eid", estimator = "observer": linearization_angle,
                     allow_uncertified
      [controller.kalman]   measurement_noise, link_disturbance, motor_disturbance,
                            sample_time
      [controller.feedback], [controller.filter] as above
                     type = "pd": kp, kd, derivative_time_constant
                     type = "fl": gamma, measurement, [controller.feedback] q2, r2
                     type = "eso": observer_bandwidth, controller_bandwidth
                     type = "smc": surface_pole, switching_gain, boundary_layer, gamma
                     any type, as a digital loop: sample_time, discretization,
                     computation_delay, anti_windup, measurement_bound
    [sensor]         counts_per_revolution, noise_std, bias_q, bias_theta,
                     dropout_probability, corrupt_probability, seed
    [actuator]       torque_limit, rate_limit, time_constant
    [uncertainty]    mode = relative (± fractions) | absolute ([low, high]): m, L, I, J, K,
                     tie_J_to_mL2, disturbance_amplitude, disturbance_frequency,
                     disturbance_phase (± rad | [low, high] rad)
    [specification]  settling_time, max_error_after, peak_torque
    [solver]         step, state_bound
    [metrics]        after, settling_band
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ._io import quote
from ._schema import Interval, Key, Table, describe
from .control.baselines import ESOSettings, FLMeasurement, FLSettings, PDSettings, SMCSettings
from .control.digital import AntiWindup, DigitalSettings
from .control.discretize import Discretization
from .control.registry import ControllerSettings
from .design.eid import EIDSettings, ObserverStart, TrackerStart
from .design.filters import FilterKind, LowPassFilter
from .design.gains import FeedbackWeights, ObserverWeighting, ObserverWeights
from .design.kalman import KalmanWeights
from .design.observer_eid import ObserverEIDSettings
from .errors import ParameterError, ScenarioError
from .model.disturbance import Constant, Disturbances, Sinusoid, Sum, Term, Velocity, Viscous
from .model.params import Perturbation, PerturbationMode, PlantParameters
from .model.plant import InitialState
from .model.uncertainty import UncertaintySet
from .reference import FilteredSinusoid, Reference, RestToRest, SetPoint
from .scenario import Scenario
from .sim.actuator import ActuatorDynamics
from .sim.options import SolverOptions
from .sim.sensors import SensorModel
from .specification import Specification

F = Key(float)


def _choices(enum: Any) -> tuple[str, ...]:
    return tuple(member.value for member in enum)


TOP = {
    "name": Key(str),
    "description": Key(str, default=""),
    "duration": Key(float, default=20.0),
    "output_step": Key(float, default=1e-3),
    "plant": Key(Table, required=True),
    "perturbation": Key(Table),
    "initial_state": Key(Table),
    "disturbance": Key(Table),
    "reference": Key(Table, required=True),
    "controller": Key(Table, required=True),
    "actuator": Key(Table),
    "sensor": Key(Table),
    "uncertainty": Key(Table),
    "specification": Key(Table),
    "solver": Key(Table),
    "metrics": Key(Table),
}
PLANT = {
    "m": Key(float, True),
    "L": Key(float, True),
    "I": Key(float, True),
    "J": Key(float, True),
    "K": Key(float, True),
    "g": Key(float, default=9.8),
}
PERTURBATION = {
    "mode": Key(str, default="relative", choices=_choices(PerturbationMode)),
    "m": F,
    "L": F,
    "I": F,
    "J": F,
    "K": F,
    "tie_J_to_mL2": Key(bool),
}
INITIAL = {"q": F, "theta": F, "q_dot": F, "theta_dot": F}
DISTURBANCE = {"link": Key(list), "motor": Key(list)}
TERMS: dict[str, dict[str, Key]] = {
    "constant": {"type": Key(str), "value": Key(float, True)},
    "sinusoid": {
        "type": Key(str),
        "amplitude": Key(float, True),
        "frequency": Key(float, True),
        "phase": F,
    },
    "viscous": {
        "type": Key(str),
        "coefficient": Key(float, True),
        "velocity": Key(str, choices=_choices(Velocity)),
    },
}
REFERENCES: dict[str, dict[str, Key]] = {
    "setpoint": {"type": Key(str), "value": Key(float, True)},
    "filtered-sinusoid": {
        "type": Key(str),
        "a0": Key(float, True),
        "a1": Key(float, True),
        "amplitude": Key(float, True),
        "frequency": Key(float, True),
        "q0": F,
        "q_dot0": F,
        "phase": F,
    },
    "rest-to-rest": {
        "type": Key(str),
        "start": Key(float, True),
        "end": Key(float, True),
        "duration": Key(float, True),
        "t_start": F,
    },
}
TERM_CLASSES = {"constant": Constant, "sinusoid": Sinusoid, "viscous": Viscous}
REFERENCE_CLASSES = {
    "setpoint": SetPoint,
    "filtered-sinusoid": FilteredSinusoid,
    "rest-to-rest": RestToRest,
}
ESTIMATORS = ("tracker", "observer")
CONTROLLER = {
    "type": Key(str),
    "estimator": Key(str, choices=ESTIMATORS),
    "gamma": Key(float, True),
    "disturbance_bandwidth": Key(float, default=5.0),
    "tracker_start": Key(str, default="measured", choices=_choices(TrackerStart)),
    "observer_start": Key(str, default="measured", choices=_choices(ObserverStart)),
    "allow_uncertified": Key(bool, default=False),
    "observer": Key(Table, True),
    "feedback": Key(Table, True),
    "filter": Key(Table, True),
}
OBSERVER_CONTROLLER = {
    "type": Key(str),
    "estimator": Key(str, choices=ESTIMATORS),
    "linearization_angle": F,
    "allow_uncertified": Key(bool, default=False),
    "kalman": Key(Table, True),
    "feedback": Key(Table, True),
    "filter": Key(Table, True),
}
KALMAN = {
    "measurement_noise": Key(float, True),
    "link_disturbance": Key(float, True),
    "motor_disturbance": Key(float, True),
    "sample_time": F,
}
OBSERVER = {
    "rho": Key(float, True),
    "q1": Key(float, default=3000.0),
    "r1": Key(float, default=1.0),
    "weighting": Key(str, default="swapped", choices=_choices(ObserverWeighting)),
}
FEEDBACK = {"q2": Key(float, True), "r2": Key(float, default=1.0), "bandwidth": F}
FILTER = {
    "time_constant": Key(float, True),
    "order": Key(int, default=1),
    "kind": Key(str, default="binomial", choices=_choices(FilterKind)),
}
BASELINES: dict[str, dict[str, Key]] = {
    "pd": {"type": Key(str), "kp": F, "kd": F, "derivative_time_constant": F},
    "fl": {
        "type": Key(str),
        "gamma": F,
        "measurement": Key(str, choices=_choices(FLMeasurement)),
        "feedback": Key(Table),
    },
    "eso": {"type": Key(str), "observer_bandwidth": F, "controller_bandwidth": F},
    "smc": {
        "type": Key(str),
        "surface_pole": F,
        "switching_gain": F,
        "boundary_layer": F,
        "gamma": F,
    },
}
BASELINE_CLASSES = {"pd": PDSettings, "fl": FLSettings, "eso": ESOSettings, "smc": SMCSettings}
DIGITAL = {
    "sample_time": F,
    "discretization": Key(str, default="zoh", choices=_choices(Discretization)),
    "computation_delay": Key(bool, default=False),
    "anti_windup": Key(str, default="none", choices=_choices(AntiWindup)),
    "measurement_bound": Key(float, default=1e3),
}
SENSOR = {
    "counts_per_revolution": Key(int),
    "noise_std": F,
    "bias_q": F,
    "bias_theta": F,
    "dropout_probability": F,
    "corrupt_probability": F,
    "seed": Key(int),
}
ACTUATOR = {
    "torque_limit": Key(float, default=math.inf),
    "rate_limit": F,
    "time_constant": F,
}
SOLVER = {"step": Key(float), "state_bound": Key(float, default=1e6)}
UNCERTAIN = ("m", "L", "I", "J", "K", "disturbance_amplitude", "disturbance_frequency")
SPECIFICATION = {"settling_time": F, "max_error_after": F, "peak_torque": F}
METRICS = {"after": Key(float, default=5.0), "settling_band": Key(float, default=0.02)}


def scenario_from_mapping(data: Mapping[str, object], source: str = "scenario") -> Scenario:
    """Validate parsed TOML and build the :class:`Scenario`.

    Raises
    ------
    ScenarioError
        Naming ``source`` and the offending key.
    """
    try:
        return _build(Table(data, ""), source)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    except ParameterError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def _optional(table: dict[str, Any], key: str, path: str) -> Table:
    return table[key] if key in table else Table({}, path)


def _build(root: Table, source: str) -> Scenario:
    top = root.read(TOP)
    nominal = _construct(PlantParameters, top["plant"], top["plant"].read(PLANT))
    pert_table = _optional(top, "perturbation", "perturbation")
    pert = pert_table.read(PERTURBATION)
    pert["mode"] = PerturbationMode(pert["mode"])
    init_table = _optional(top, "initial_state", "initial_state")
    initial = _construct(InitialState, init_table, init_table.read(INITIAL))
    disturbance = _optional(top, "disturbance", "disturbance").read(DISTURBANCE)
    metrics = _optional(top, "metrics", "metrics").read(METRICS)
    solver = _optional(top, "solver", "solver").read(SOLVER)
    controller_table = top["controller"]
    controller, allow_uncertified = _controller(_without(controller_table, DIGITAL))
    actuator_table = _optional(top, "actuator", "actuator")
    actuator = actuator_table.read(ACTUATOR)
    torque_limit = actuator.pop("torque_limit")
    sensor_table = _optional(top, "sensor", "sensor")
    return Scenario(
        name=top.get("name", source),
        description=top["description"],
        nominal=nominal,
        perturbation=_construct(Perturbation, pert_table, pert),
        initial_state=initial,
        disturbances=Disturbances(
            link=_terms(disturbance.get("link", [])), motor=_terms(disturbance.get("motor", []))
        ),
        reference=_reference(top["reference"]),
        controller=controller,
        duration=top["duration"],
        output_step=top["output_step"],
        torque_limit=torque_limit,
        allow_uncertified=allow_uncertified,
        solver=SolverOptions(**solver),
        metrics_after=metrics["after"],
        settling_band=metrics["settling_band"],
        sampling=_sampling(controller_table),
        sensor=_construct(SensorModel, sensor_table, sensor_table.read(SENSOR)),
        actuator=_construct(ActuatorDynamics, actuator_table, actuator),
        uncertainty=_uncertainty(top["uncertainty"], nominal) if "uncertainty" in top else None,
        specification=_construct(
            Specification,
            spec_table := _optional(top, "specification", "specification"),
            spec_table.read(SPECIFICATION),
        ),
    )


def _uncertainty(table: Table, nominal: PlantParameters) -> UncertaintySet:
    """``[uncertainty]``: ± fractions of the nominal (relative) or [low, high] (absolute)."""
    mode = table.data.get("mode", "relative")
    if mode not in ("relative", "absolute"):
        raise ScenarioError(
            f"scenario key {quote(table.key_path('mode'))} must be one of relative, absolute, "
            f"got {mode!r}"
        )
    kind = float if mode == "relative" else Interval
    spec = {
        "mode": Key(str, default="relative"),
        **{k: Key(kind) for k in UNCERTAIN},
        "disturbance_phase": Key(kind),
        "tie_J_to_mL2": Key(bool, default=False),
    }
    values = table.read(spec)
    values.pop("mode")
    if mode == "relative":
        for key in list(values):
            if key == "tie_J_to_mL2":
                continue
            spread = values[key]
            if not 0.0 <= spread < 1.0 and key != "disturbance_phase":
                raise ScenarioError(
                    f"scenario key {quote(table.key_path(key))} must lie in [0, 1) (a ± fraction), "
                    f"got {spread!r}"
                )
            if key == "disturbance_phase":
                values[key] = (-spread, spread)
            else:
                centre = getattr(nominal, key) if key in ("m", "L", "I", "J", "K") else 1.0
                values[key] = (centre * (1 - spread), centre * (1 + spread))
    uncertainty: UncertaintySet = _construct(UncertaintySet, table, values)
    return uncertainty


def _without(table: Table, keys: dict[str, Key]) -> Table:
    """``table`` without ``keys`` (read elsewhere)."""
    return Table({k: v for k, v in table.data.items() if k not in keys}, table.path)


def _sampling(table: Table) -> DigitalSettings | None:
    """``[controller]``'s digital-loop keys, or ``None`` without a sample time."""
    spec = {"type": Key(str), **DIGITAL}
    values = _only(table, spec).read(spec)
    values.pop("type", None)
    if "sample_time" not in values:
        extra = [k for k in DIGITAL if k in table.data]
        if extra:
            raise ScenarioError(
                f"scenario key {quote(table.key_path(extra[0]))} needs "
                f"{quote(table.key_path('sample_time'))} (a digital loop)"
            )
        return None
    values["discretization"] = Discretization(values["discretization"])
    values["anti_windup"] = AntiWindup(values["anti_windup"])
    settings: DigitalSettings = _construct(DigitalSettings, table, values)
    return settings


def _only(table: Table, keys: dict[str, Key]) -> Table:
    """``table`` restricted to ``keys``."""
    return Table({k: v for k, v in table.data.items() if k in keys}, table.path)


def _construct(cls: Any, table: Table, values: dict[str, Any]) -> Any:
    """``cls(**values)`` with range errors prefixed by the table's path."""
    try:
        return cls(**values)
    except ParameterError as exc:
        raise ScenarioError(f"[{table.path}] {exc}") from None


def _typed(table: Table, kinds: dict[str, dict[str, Key]], what: str) -> tuple[str, dict]:
    kind = table.data.get("type")
    if not isinstance(kind, str) or kind not in kinds:
        raise ScenarioError(
            f"scenario key {quote(table.key_path('type'))} must be one of {', '.join(kinds)} "
            f"for a {what}, got {describe(kind)}"
        )
    values = table.read(kinds[kind])
    values.pop("type")
    return str(kind), values


def _terms(tables: list[Table]) -> Term:
    terms: list[Term] = []
    for table in tables:
        kind, values = _typed(table, TERMS, "disturbance term")
        if kind == "viscous":
            values["velocity"] = Velocity(values.get("velocity", Velocity.LINK.value))
        terms.append(_construct(TERM_CLASSES[kind], table, values))
    return Sum(tuple(terms))


def _reference(table: Table) -> Reference:
    kind, values = _typed(table, REFERENCES, "reference")
    reference: Reference = _construct(REFERENCE_CLASSES[kind], table, values)
    return reference


def _controller(table: Table) -> tuple[ControllerSettings, bool]:
    """The controller settings of ``[controller]`` and its ``allow_uncertified``."""
    kind = table.data.get("type", "eid")
    if kind == "eid":
        estimator = table.data.get("estimator", "tracker")
        if not isinstance(estimator, str) or estimator not in ESTIMATORS:
            raise ScenarioError(
                f"scenario key {quote(table.key_path('estimator'))} must be one of "
                f"{', '.join(ESTIMATORS)}, got {describe(estimator)}"
            )
        if estimator == "observer":
            values = table.read(OBSERVER_CONTROLLER)
            return _eid_observer(values), values["allow_uncertified"]
        values = table.read(CONTROLLER)
        return _eid(values), values["allow_uncertified"]
    kind, values = _typed(table, {"eid": CONTROLLER, **BASELINES}, "controller")
    if "measurement" in values:
        values["measurement"] = FLMeasurement(values["measurement"])
    if "feedback" in values:
        values["feedback"] = _construct(
            FeedbackWeights, values["feedback"], values["feedback"].read(FEEDBACK)
        )
    settings: ControllerSettings = _construct(BASELINE_CLASSES[kind], table, values)
    return settings, False


def _feedback_and_filter(values: dict[str, Any]) -> tuple[FeedbackWeights, LowPassFilter]:
    lowpass = values["filter"].read(FILTER)
    lowpass["kind"] = FilterKind(lowpass["kind"])
    feedback = values["feedback"]
    return (
        _construct(FeedbackWeights, feedback, feedback.read(FEEDBACK)),
        _construct(LowPassFilter, values["filter"], lowpass),
    )


def _eid_observer(values: dict[str, Any]) -> ObserverEIDSettings:
    kalman_table = values["kalman"]
    kalman = _construct(KalmanWeights, kalman_table, kalman_table.read(KALMAN))
    feedback, lowpass = _feedback_and_filter(values)
    return ObserverEIDSettings(
        kalman=kalman,
        feedback=feedback,
        lowpass=lowpass,
        linearization_angle=values.get("linearization_angle"),
    )


def _eid(values: dict[str, Any]) -> EIDSettings:
    observer = values["observer"].read(OBSERVER)
    observer["weighting"] = ObserverWeighting(observer["weighting"])
    feedback, lowpass = _feedback_and_filter(values)
    return EIDSettings(
        gamma=values["gamma"],
        observer=ObserverWeights(**observer),
        feedback=feedback,
        lowpass=lowpass,
        disturbance_bandwidth=values["disturbance_bandwidth"],
        tracker_start=TrackerStart(values["tracker_start"]),
        observer_start=ObserverStart(values["observer_start"]),
    )
