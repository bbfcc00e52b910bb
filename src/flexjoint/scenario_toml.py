"""Scenario files: the TOML layout, read into a validated :class:`Scenario`.

Layout (every table optional unless marked; see the shipped presets)::

    name, description, duration, output_step       top level
    [plant]          m, L, I, J, K, g              (required)
    [perturbation]   mode, m, L, I, J, K, tie_J_to_mL2
    [initial_state]  q, theta, q_dot, theta_dot
    [[disturbance.link]] / [[disturbance.motor]]   type = constant | sinusoid | viscous |
                     coulomb
    [friction]       b_link, b_motor, coulomb_link, coulomb_motor, width (added to
                     the disturbances: the design does not know it)
    [reference]      type = setpoint | filtered-sinusoid | rest-to-rest | multisine   (required)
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
    [actuator]       torque_limit, rate_limit, time_constant; type = "dc-motor":
                     resistance, torque_constant, back_emf_constant, gear_ratio,
                     gear_efficiency, motor_efficiency, voltage_limit (torque_limit
                     defaults to the stall torque)
    [uncertainty]    mode = relative (± fractions) | absolute ([low, high]): m, L, I, J, K,
                     tie_J_to_mL2, disturbance_amplitude, disturbance_frequency,
                     disturbance_phase (± rad | [low, high] rad), viscous_scale,
                     coulomb_scale (factors on every viscous / Coulomb term)
    [specification]  settling_time, max_error_after, peak_torque
    [solver]         step, state_bound
    [metrics]        after, settling_band
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from ._io import quote
from ._schema import Interval, Key, Table, construct, dataclass_keys, describe, read_dataclass
from .control.digital import DigitalSettings
from .control.registry import file_entry, read_controller
from .errors import ParameterError, ScenarioError
from .model.actuator import ActuatorDynamics, DCMotor
from .model.disturbance import Constant, Coulomb, Disturbances, Sinusoid, Sum, Term, Viscous
from .model.friction import Friction
from .model.params import Perturbation, PlantParameters
from .model.plant import InitialState
from .model.sensors import SensorModel
from .model.uncertainty import UncertaintySet
from .reference import FilteredSinusoid, Multisine, Reference, RestToRest, SetPoint
from .scenario import Scenario
from .solver import SolverOptions
from .specification import Specification

TOP = {
    "name": Key(str),
    "description": Key(str),
    "duration": Key(float),
    "output_step": Key(float),
    "plant": Key(Table, required=True),
    "perturbation": Key(Table),
    "initial_state": Key(Table),
    "disturbance": Key(Table),
    "friction": Key(Table),
    "reference": Key(Table, required=True),
    "controller": Key(Table, required=True),
    "actuator": Key(Table),
    "sensor": Key(Table),
    "uncertainty": Key(Table),
    "specification": Key(Table),
    "solver": Key(Table),
    "metrics": Key(Table),
}
"""Top-level keys; the scalars are :class:`Scenario` fields of the same name."""
T = TypeVar("T")
DISTURBANCE = {"link": Key(list), "motor": Key(list)}
TERM_CLASSES = {
    "constant": Constant, "sinusoid": Sinusoid, "viscous": Viscous, "coulomb": Coulomb
}  # fmt: skip
REFERENCE_CLASSES = {
    "setpoint": SetPoint,
    "filtered-sinusoid": FilteredSinusoid,
    "rest-to-rest": RestToRest,
    "multisine": Multisine,
}
DIGITAL = dataclass_keys(DigitalSettings)
"""The digital-loop keys of ``[controller]``: the fields of :class:`DigitalSettings`."""
ACTUATOR = {"torque_limit": Key(float)}
"""``[actuator]`` keys beside :class:`ActuatorDynamics`' fields (a :class:`Scenario` field)."""
MOTOR = {"type": Key(str), **dataclass_keys(DCMotor)}
"""``[actuator]`` keys of a DC motor (``type = "dc-motor"``)."""
METRICS = {"after": "metrics_after", "settling_band": "settling_band"}
"""``[metrics]`` keys and the :class:`Scenario` fields they set."""
UNCERTAIN = (
    "m", "L", "I", "J", "K", "disturbance_amplitude", "disturbance_frequency",
    "viscous_scale", "coulomb_scale",
)  # fmt: skip
ALLOW = {"allow_uncertified": Key(bool)}


def scenario_from_mapping(data: Mapping[str, object], source: str = "scenario") -> Scenario:
    """Validate parsed TOML and build the :class:`Scenario`.

    Raises
    ------
    ScenarioError
        Naming ``source`` and the offending key.
    """
    return read_with_source(_build, data, source)


def read_with_source(
    build: Callable[[Table, str], T], data: Mapping[str, object], source: str
) -> T:
    """``build(root table, source)`` with every error prefixed by ``source``."""
    try:
        return build(Table(data, ""), source)
    except (ScenarioError, ParameterError) as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def _optional(table: Mapping[str, Any], key: str, path: str) -> Table:
    return table[key] if key in table else Table({}, path)


def _build(root: Table, source: str) -> Scenario:
    top = root.read(TOP)
    nominal = read_dataclass(PlantParameters, top["plant"])
    controller_table = top["controller"]
    controller, allow = controller_settings(_without(controller_table, DIGITAL))
    fields = common_fields(top, controller_table, source)
    if allow is not None:
        fields["allow_uncertified"] = allow
    if "uncertainty" in top:
        fields["uncertainty"] = _uncertainty(top["uncertainty"], nominal)
    return Scenario(
        plant=nominal,
        perturbation=read_dataclass(
            Perturbation, _optional(top, "perturbation", "perturbation")
        ),
        initial_state=read_dataclass(
            InitialState, _optional(top, "initial_state", "initial_state")
        ),
        disturbances=friction_from(_optional(top, "friction", "friction")).added_to(
            disturbances_from(_optional(top, "disturbance", "disturbance"))
        ),
        reference=reference_from(top["reference"]),
        controller=controller,
        **fields,
    )


def common_fields(
    top: Mapping[str, Any], controller: Table, source: str, chosen_discretization: bool = False
) -> dict[str, Any]:
    """The :class:`Scenario` fields that read alike in every layout: the top-level
    scalars, ``[metrics]``, ``[solver]``, ``[sensor]``, ``[actuator]`` (its torque limit
    the DC motor's stall torque unless given), ``[specification]`` and the digital loop
    of ``[controller]``. ``chosen_discretization``: a loop without ``discretization``
    takes the first that works when its controller is built (``None``), not zoh."""
    metrics = _optional(top, "metrics", "metrics").read({key: Key(float) for key in METRICS})
    actuator_table = _optional(top, "actuator", "actuator")
    torque = _only(actuator_table, ACTUATOR).read(ACTUATOR)
    motor = dc_motor(actuator_table)
    if motor is not None and "torque_limit" not in torque:
        torque["torque_limit"] = motor.stall_torque
    digital = _digital(controller)
    if digital is not None and chosen_discretization and (
        "discretization" not in controller.data
    ):
        digital = dataclasses.replace(digital, discretization=None)
    fields: dict[str, Any] = {
        key: top[key] for key in ("description", "duration", "output_step") if key in top
    }
    fields.update({METRICS[key]: value for key, value in metrics.items()})
    fields.update(torque)
    return {
        "name": top.get("name", source),
        "solver": read_dataclass(SolverOptions, _optional(top, "solver", "solver")),
        "digital": digital,
        "sensor": read_dataclass(SensorModel, _optional(top, "sensor", "sensor")),
        "actuator": dataclasses.replace(
            read_dataclass(ActuatorDynamics, _without(actuator_table, {**ACTUATOR, **MOTOR})),
            motor=motor,
        ),
        "specification": read_dataclass(
            Specification, _optional(top, "specification", "specification")
        ),
        **fields,
    }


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
        "tie_J_to_mL2": Key(bool),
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
    uncertainty: UncertaintySet = construct(UncertaintySet, table, values)
    return uncertainty


def _without(table: Table, keys: Mapping[str, Key]) -> Table:
    """``table`` without ``keys`` (read elsewhere)."""
    return Table({k: v for k, v in table.data.items() if k not in keys}, table.path)


def _digital(table: Table) -> DigitalSettings | None:
    """``[controller]``'s digital-loop keys, or ``None`` without a sample time."""
    if "sample_time" not in table.data:
        extra = [k for k in DIGITAL if k in table.data]
        if extra:
            raise ScenarioError(
                f"scenario key {quote(table.key_path(extra[0]))} needs "
                f"{quote(table.key_path('sample_time'))} (a digital loop)"
            )
        return None
    settings: DigitalSettings = read_dataclass(
        DigitalSettings, _only(table, {"type": Key(str), **DIGITAL}), extra={"type": Key(str)}
    )
    return settings


def _only(table: Table, keys: Mapping[str, Key]) -> Table:
    """``table`` restricted to ``keys``."""
    return Table({k: v for k, v in table.data.items() if k in keys}, table.path)


def _typed(table: Table, classes: Mapping[str, type], what: str) -> Any:
    """A table whose ``type`` picks one of ``classes``, read as that dataclass."""
    kind = table.data.get("type")
    if not isinstance(kind, str) or kind not in classes:
        raise ScenarioError(
            f"scenario key {quote(table.key_path('type'))} must be one of {', '.join(classes)} "
            f"for a {what}, got {describe(kind)}"
        )
    return read_dataclass(classes[kind], table, extra={"type": Key(str)})


def dc_motor(table: Table) -> DCMotor | None:
    """The DC motor of an ``[actuator]`` table with ``type = "dc-motor"`` (``None``
    without a type; any other type is refused, naming the key)."""
    kind = table.data.get("type")
    if kind is None:
        extra = [k for k in dataclass_keys(DCMotor) if k in table.data]
        if extra:
            raise ScenarioError(
                f"scenario key {quote(table.key_path(extra[0]))} needs "
                f"{quote(table.key_path('type'))} = \"dc-motor\""
            )
        return None
    if kind != "dc-motor":
        raise ScenarioError(
            f"scenario key {quote(table.key_path('type'))} must be \"dc-motor\" (or absent for "
            f"a torque actuator), got {describe(kind)}"
        )
    motor: DCMotor = read_dataclass(DCMotor, _only(table, MOTOR), extra={"type": Key(str)})
    return motor


def friction_from(table: Table) -> Friction:
    """The joint friction of a ``[friction]`` table (zero without one)."""
    friction: Friction = read_dataclass(Friction, table)
    return friction


def disturbances_from(table: Table) -> Disturbances:
    """ε1 and ε2 of a ``[disturbance]`` table (``[[disturbance.link]]``,
    ``[[disturbance.motor]]``)."""
    terms = table.read(DISTURBANCE)
    return Disturbances(link=_terms(terms.get("link", [])), motor=_terms(terms.get("motor", [])))


def _terms(tables: list[Table]) -> Term:
    return Sum(tuple(_typed(table, TERM_CLASSES, "disturbance term") for table in tables))


def reference_from(table: Table) -> Reference:
    """The reference of a ``[reference]`` table (its ``type`` picks the class)."""
    reference: Reference = _typed(table, REFERENCE_CLASSES, "reference")
    return reference


def controller_settings(table: Table) -> tuple[Any, bool | None]:
    """The controller settings of ``[controller]`` (through the registry) and its
    ``allow_uncertified``, a key only a type with a certificate accepts."""
    entry = file_entry(table.data.get("type", "eid"))
    if entry is None or not entry.certified:
        return read_controller(table), None
    allow = _only(table, ALLOW).read(ALLOW).get("allow_uncertified")
    return read_controller(_without(table, ALLOW)), allow
