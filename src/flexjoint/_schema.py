"""Typed reading of nested mappings (parsed TOML) with key-path error messages.

Only plain data is read: numbers, booleans, strings, tables and arrays of
tables. Nothing in a scenario is ever evaluated as code.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ._io import printable, quote
from .errors import ScenarioError

_TYPE_NAMES = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}
Interval = tuple  # a Key kind: an array of two numbers [low, high]


@dataclass(frozen=True)
class Key:
    """One allowed key: its type, whether required, its default and allowed values."""

    kind: type
    required: bool = False
    default: Any = None
    choices: tuple[str, ...] | None = None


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
