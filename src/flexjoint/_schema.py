"""Typed reading of nested mappings (parsed TOML) with key-path error messages.

Only plain data is read: numbers, booleans, strings, tables and arrays of
tables. Nothing in a scenario is ever evaluated as code.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any

from ._io import printable, quote
from .errors import ParameterError, ScenarioError

_TYPE_NAMES = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}
Interval = tuple  # a Key kind: an array of two numbers [low, high]


@dataclass(frozen=True)
class Key:
    """One allowed key: its type, whether required, its default and allowed values.

    Keys of a dataclass come from :func:`dataclass_keys` and carry no default:
    an omitted key is not passed, so the dataclass's own default applies.
    """

    kind: type
    required: bool = False
    default: Any = None
    choices: tuple[str, ...] | None = None
    target: Any = None
    """The field's type where reading converts: an Enum or a nested dataclass."""


class Table:
    """A validated view of one table; :meth:`finish` rejects unknown keys."""

    def __init__(self, data: object, path: str) -> None:
        if not isinstance(data, Mapping):
            raise ScenarioError(f"scenario key {quote(path)} must be a table, got {describe(data)}")
        self.data: Mapping[str, object] = data
        self.path = path

    def key_path(self, key: str) -> str:
        """Dotted path of ``key`` inside this table."""
        key = str(key)
        return f"{self.path}.{key}" if self.path else key

    def read(self, spec: Mapping[str, Key]) -> dict[str, Any]:
        """Values of the scalar keys in ``spec``; unknown keys raise with the allowed list."""
        unknown = [k for k in self.data if k not in spec]
        if unknown:
            where = f"[{self.path}]" if self.path else "the top level"
            raise ScenarioError(
                f"scenario key {quote(self.key_path(str(unknown[0])))} is unknown; "
                f"allowed keys in {where}: {', '.join(spec)}"
            )
        out: dict[str, Any] = {}
        for key, rule in spec.items():
            if key not in self.data:
                if rule.required:
                    raise ScenarioError(f"scenario key {quote(self.key_path(key))} is required")
                if rule.default is not None:
                    out[key] = rule.default
                continue
            out[key] = self._check(key, self.data[key], rule)
        return out

    def _check(self, key: str, value: object, rule: Key) -> object:
        path = self.key_path(key)
        if rule.kind is Table:
            return Table(value, path)
        if rule.kind is Interval:
            ok = (
                isinstance(value, list)
                and len(value) == 2
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
            )
            if not ok:
                raise ScenarioError(
                    f"scenario key {quote(path)} must be an array of two numbers [low, high], "
                    f"got {describe(value)}"
                )
            assert isinstance(value, list)
            return (float(value[0]), float(value[1]))
        if rule.kind is list:
            if not isinstance(value, list):
                raise ScenarioError(
                    f"scenario key {quote(path)} must be an array of tables, got {describe(value)}"
                )
            return [Table(item, f"{path}[{i}]") for i, item in enumerate(value)]
        ok = (
            isinstance(value, (int, float)) and not isinstance(value, bool)
            if rule.kind is float
            else isinstance(value, rule.kind) and not (rule.kind is int and isinstance(value, bool))
        )
        if not ok:
            raise ScenarioError(
                f"scenario key {quote(path)} must be {_TYPE_NAMES[rule.kind]}, "
                f"got {describe(value)}"
            )
        if rule.choices is not None and value not in rule.choices:
            raise ScenarioError(
                f"scenario key {quote(path)} must be one of {', '.join(rule.choices)}, "
                f"got {describe(value)}"
            )
        if rule.kind is float:
            try:
                return float(value)  # type: ignore[arg-type]
            except OverflowError:
                raise ScenarioError(
                    f"scenario key {quote(path)} must be a number of at most 1e308, "
                    f"got an integer of {len(str(value))} digits"
                ) from None
        if rule.kind is int and isinstance(value, int) and abs(value) > 2**63 - 1:
            raise ScenarioError(
                f"scenario key {quote(path)} must be an integer of at most 2^63 - 1, "
                f"got one of {len(str(value))} digits"
            )
        return value


def describe(value: object) -> str:
    """``type value`` for a message, one printable line, long values cut."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**30:
        return f"an integer of {len(str(value))} digits"
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return f"{type(value).__name__} {printable(text)}"


def _field_kind(hint: Any) -> tuple[type, tuple[str, ...] | None, Any]:
    """``(Key kind, choices, target)`` of a dataclass field annotation."""
    args = typing.get_args(hint)
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        hint = next(a for a in args if a is not type(None))  # X | None: optional X
        args = typing.get_args(hint)
    if typing.get_origin(hint) is tuple:
        return Interval, None, None
    if isinstance(hint, type) and issubclass(hint, Enum):
        return str, tuple(member.value for member in hint), hint
    if dataclasses.is_dataclass(hint):
        return Table, None, hint
    if hint in (float, int, bool, str):
        return hint, None, None
    raise TypeError(f"no file-format kind for a field annotated {hint!r}")


def dataclass_keys(cls: type, names: Mapping[str, str] | None = None) -> dict[str, Key]:
    """The file keys of dataclass ``cls``: one per field, typed by its annotation.

    ``names`` maps a field to its key where they differ (``lowpass`` is read
    from ``filter``). A field without a default is required; the others carry
    no default here, so that the dataclass's own stays the only one.
    """
    names = names or {}
    hints = typing.get_type_hints(cls)
    keys = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        kind, choices, target = _field_kind(hints[f.name])
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        keys[names.get(f.name, f.name)] = Key(kind, required, choices=choices, target=target)
    return keys


def read_dataclass(
    cls: type,
    table: Table,
    names: Mapping[str, str] | None = None,
    extra: Mapping[str, Key] | None = None,
) -> Any:
    """An instance of dataclass ``cls`` from ``table``, keys from :func:`dataclass_keys`.

    ``extra`` keys are allowed in the table and not passed (``type`` of a typed
    table). Enums and nested dataclasses are converted; a range error of the
    dataclass is reported with the table's path.
    """
    names = dict(names or {})
    keys = dataclass_keys(cls, names)
    values = table.read({**(extra or {}), **keys})
    field_of = {key: name for name, key in names.items()}
    arguments: dict[str, Any] = {}
    for key, rule in keys.items():
        if key not in values:
            continue
        value = values[key]
        if rule.target is not None and isinstance(value, Table):
            value = read_dataclass(rule.target, value)
        elif rule.target is not None:
            value = rule.target(value)
        arguments[field_of.get(key, key)] = value
    return construct(cls, table, arguments)


def construct(cls: Any, table: Table, values: Mapping[str, Any]) -> Any:
    """``cls(**values)`` with range errors prefixed by the table's path."""
    try:
        return cls(**values)
    except ParameterError as exc:
        raise ScenarioError(f"[{table.path}] {exc}") from None
