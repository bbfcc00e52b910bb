"""Arm scenario files: the TOML layout of an n-link arm, read into an :class:`Scenario`.

The tables every layout shares (the top-level scalars, ``[metrics]``, ``[solver]``,
``[sensor]``, ``[actuator]``, ``[specification]`` and the digital loop's keys of
``[controller]``) are read by :func:`flexjoint.scenario_toml.common_fields`, as for a
single link; this module reads what is per link and per joint.

Layout (see the shipped ``two-link-*`` presets)::

    name, description, duration, output_step, g     top level
    [[links]]        mass, length, com, inertia       (required, base link first)
    [joint]          stiffness = [...], rotor_inertia = [...]   one value per joint (required)
    [perturbation]   relative fractions: mass, length, com, inertia, stiffness,
                     rotor_inertia; a number (every joint) or an array (one each)
    [[initial_state]] q, theta, q_dot, theta_dot      one table per joint
    [[reference]]    as the single-link [reference]   one table per joint (required)
    [[disturbance]]  one per joint, each with [[disturbance.link]] / [[disturbance.motor]]
    [controller]     the single-link EID table (tracker or observer estimator), for
                     every joint, with optional [[controller.joints]] tables (one per
                     joint) of the keys a joint sets for itself (JOINT_OVERRIDES);
                     the observer needs [controller.kalman] sample_time;
                     derivatives = "kalman" with [controller.kalman] replaces the
                     tracker chains' tracker by Kalman filters (gamma then sets only
                     the fl baseline's tracker)
    [actuator]       torque_limit (per joint); type = "dc-motor" and the single-link
                     motor keys: the same drive at every joint
    [friction]       as the single-link [friction], at every joint
    [solver]         step, state_bound
    [metrics]        after, settling_band
    [specification]  settling_time, max_error_after, peak_torque (every joint)
    [uncertainty]    ± relative fraction per arm parameter (Monte Carlo box)
    [sensor]         as the single-link [sensor], every joint's two encoders; with
                     [controller] sample_time (computation_delay, discretization:
                     without it the first of foh, tustin and zoh that works) the
                     scenario runs its digital loop
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ._io import quote
from ._schema import Key, Table, describe, read_dataclass
from .design.eid import EIDSettings
from .design.kalman import KalmanWeights
from .design.observer_eid import ObserverEIDSettings
from .errors import ScenarioError
from .model.arm import JOINT_FIELDS, LINK_FIELDS, ArmParameters, ArmPerturbation, Joint, Link
from .model.plant import InitialState
from .model.uncertainty import ARM_KEYS
from .scenario import Scenario
from .scenario_toml import (
    ALLOW,
    DIGITAL,
    common_fields,
    controller_settings,
    disturbances_from,
    friction_from,
    read_with_source,
    reference_from,
)

TOP = {
    "name": Key(str),
    "description": Key(str),
    "duration": Key(float),
    "output_step": Key(float),
    "g": Key(float),
    "links": Key(list, required=True),
    "joint": Key(Table, required=True),
    "perturbation": Key(Table),
    "initial_state": Key(list),
    "reference": Key(list, required=True),
    "disturbance": Key(list),
    "controller": Key(Table, required=True),
    "actuator": Key(Table),
    "friction": Key(Table),
    "solver": Key(Table),
    "metrics": Key(Table),
    "specification": Key(Table),
    "uncertainty": Key(Table),
    "sensor": Key(Table),
}


def arm_scenario_from_mapping(data: Mapping[str, object], source: str = "scenario") -> Scenario:
    """Validate parsed TOML and build the :class:`Scenario`.

    Raises
    ------
    ScenarioError
        Naming ``source`` and the offending key.
    """
    return read_with_source(_build, data, source)


def _build(root: Table, source: str) -> Scenario:
    top = root.read(TOP)
    links = tuple(read_dataclass(Link, table) for table in top["links"])
    n = len(links)
    if n == 0:
        raise ScenarioError("scenario key 'links' must hold at least one [[links]] table")
    joint = _per_joint(top["joint"], JOINT_FIELDS, n, required=True)
    joints = tuple(
        Joint(stiffness=joint["stiffness"][i], rotor_inertia=joint["rotor_inertia"][i])
        for i in range(n)
    )
    nominal = ArmParameters(links, joints, g=top.get("g", 9.8))
    perturbation = ArmPerturbation()
    if "perturbation" in top:
        values = _per_joint(top["perturbation"], ARM_KEYS, n, required=False)
        perturbation = ArmPerturbation(
            links=tuple({f: values[f][i] for f in LINK_FIELDS if f in values} for i in range(n)),
            joints=tuple({f: values[f][i] for f in JOINT_FIELDS if f in values}
                         for i in range(n)),
        )
    controller = top["controller"]
    shared = {k: v for k, v in controller.data.items() if k not in DIGITAL and k != "joints"}
    settings, derivatives = _controller(Table(shared, controller.path))
    if not isinstance(settings, EIDSettings | ObserverEIDSettings):
        raise ScenarioError(
            "scenario key 'controller' must be the EID controller (type = \"eid\") for an "
            "arm; the baselines run through flexjoint compare"
        )
    per_joint = _joint_controllers(controller, shared, n) if "joints" in controller.data else (
        (settings,) * n
    )  # fmt: skip
    fields = common_fields(top, controller, source, chosen_discretization=True)
    allow = Table({k: v for k, v in shared.items() if k in ALLOW}, controller.path).read(ALLOW)
    if "allow_uncertified" in allow:
        fields["allow_uncertified"] = allow["allow_uncertified"]
    friction = friction_from(_optional(top, "friction"))
    if "uncertainty" in top:
        fields["uncertainty"] = top["uncertainty"].read({f: Key(float) for f in ARM_KEYS})
    return Scenario(
        plant=nominal,
        perturbation=perturbation,
        reference=tuple(reference_from(t) for t in _one_each(top, "reference", n)),
        disturbances=tuple(
            friction.added_to(disturbances_from(t)) for t in _one_each(top, "disturbance", n)
        ),
        initial_state=tuple(
            read_dataclass(InitialState, t) for t in _one_each(top, "initial_state", n)
        ),
        controller=per_joint,
        derivatives=derivatives,
        **fields,
    )


DERIVATIVES = ("tracker", "kalman")
"""Where the tracker chains' derivatives come from (``[controller] derivatives``)."""


def _controller(table: Table) -> tuple[Any, KalmanWeights | None]:
    """The EID settings and, with ``derivatives = "kalman"``, the Kalman weights."""
    kind = table.data.get("derivatives", "tracker")
    if not isinstance(kind, str) or kind not in DERIVATIVES:
        raise ScenarioError(
            f"scenario key {quote(table.key_path('derivatives'))} must be one of "
            f"{', '.join(DERIVATIVES)}, got {describe(kind)}"
        )
    rest = Table({k: v for k, v in table.data.items() if k != "derivatives"}, table.path)
    if kind == "tracker":
        return controller_settings(rest)[0], None
    if rest.data.get("estimator", "tracker") != "tracker":
        raise ScenarioError(
            f"scenario key {quote(table.key_path('derivatives'))} = \"kalman\" replaces the "
            "tracker: it needs estimator = \"tracker\""
        )
    if "kalman" not in rest.data:
        raise ScenarioError(
            f"scenario key {quote(table.key_path('kalman'))} is required with "
            "derivatives = \"kalman\""
        )
    kalman = read_dataclass(KalmanWeights, Table(rest.data["kalman"], table.key_path("kalman")))
    tracker = Table({k: v for k, v in rest.data.items() if k != "kalman"}, table.path)
    return controller_settings(tracker)[0], kalman


JOINT_OVERRIDES = ("gamma", "disturbance_bandwidth", "observer", "feedback", "filter")
"""What a ``[[controller.joints]]`` table may set for its joint (the rest is shared)."""


def _joint_controllers(controller: Table, shared: dict[str, Any], n: int) -> tuple[Any, ...]:
    """One settings object per joint: the shared ``[controller]`` table with each
    ``[[controller.joints]]`` table's keys (:data:`JOINT_OVERRIDES`) merged in."""
    path = controller.key_path("joints")
    tables = controller.data["joints"]
    if not isinstance(tables, list) or len(tables) != n:
        raise ScenarioError(
            f"scenario key {quote(path)} must be one [[controller.joints]] table per joint "
            f"({n}), got {describe(tables)}"
        )
    out = []
    for i, table in enumerate(tables):
        where = f"{path}[{i}]"
        if not isinstance(table, dict):
            raise ScenarioError(f"scenario key {quote(where)} must be a table")
        unknown = sorted(set(table) - set(JOINT_OVERRIDES))
        if unknown:
            raise ScenarioError(
                f"scenario key {quote(where + '.' + unknown[0])} is not a per-joint key; "
                f"allowed: {', '.join(JOINT_OVERRIDES)} (the rest is shared by every joint)"
            )
        merged = dict(shared)
        for key, value in table.items():
            base = merged.get(key)
            merged[key] = {**base, **value} if isinstance(base, dict) and isinstance(
                value, dict) else value
        out.append(_controller(Table(merged, controller.path))[0])
    return tuple(out)


def _optional(top: Mapping[str, Any], key: str) -> Table:
    return top[key] if key in top else Table({}, key)


def _one_each(top: Mapping[str, Any], key: str, n: int) -> list[Table]:
    """The array of tables ``key``, one per joint; all defaults when omitted."""
    if key not in top:
        return [Table({}, f"{key}[{i}]") for i in range(n)]
    tables: list[Table] = top[key]
    if len(tables) != n:
        raise ScenarioError(
            f"scenario key {quote(key)} must hold one [[{key}]] table per joint ({n}), "
            f"got {len(tables)}"
        )
    return tables


def _per_joint(
    table: Table, fields: tuple[str, ...], n: int, required: bool
) -> dict[str, list[float]]:
    """Keys of ``table`` holding a number (every joint) or an array of n numbers."""
    unknown = [k for k in table.data if k not in fields]
    if unknown:
        raise ScenarioError(
            f"scenario key {quote(table.key_path(unknown[0]))} is unknown; allowed keys in "
            f"[{table.path}]: {', '.join(fields)}"
        )
    out: dict[str, list[float]] = {}
    for key in fields:
        if key not in table.data:
            if required:
                raise ScenarioError(f"scenario key {quote(table.key_path(key))} is required")
            continue
        value = table.data[key]
        values = value if isinstance(value, list) else [value] * n
        numbers = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
        if len(numbers) != len(values) or len(values) != n:
            raise ScenarioError(
                f"scenario key {quote(table.key_path(key))} must be a number or an array of "
                f"{n} numbers (one per joint), got {describe(value)}"
            )
        out[key] = [float(v) for v in numbers]
    return out
