"""Small checks shared by the frozen parameter objects.

Each raises :class:`~flexjoint.errors.ParameterError` naming the field and the
allowed range, so bad input never reaches numpy as a NaN.
"""

from __future__ import annotations

import math
from numbers import Real

from .errors import ParameterError


def finite(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    number = _real(value)
    if number is None:
        raise ParameterError(f"{name} must be a finite real number, got {value!r}")
    return number


def _real(value: object) -> float | None:
    kind = type(value)
    common = kind is float or kind is int  # these skip the (slow) ABC check
    if not common and (isinstance(value, bool) or not isinstance(value, Real)):
        return None
    number = float(value)  # type: ignore[arg-type]
    return number if math.isfinite(number) else None


def positive(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise unless it is finite and > 0."""
    number = _real(value)
    if number is None or number <= 0.0:
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    return number


def non_negative(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise unless it is finite and >= 0."""
    number = _real(value)
    if number is None or number < 0.0:
        raise ParameterError(f"{name} must be a finite number >= 0, got {value!r}")
    return number


def in_range(name: str, value: object, low: float, high: float) -> float:
    """Return ``value`` as a float, or raise unless ``low <= value <= high``."""
    number = finite(name, value)
    if not low <= number <= high:
        raise ParameterError(f"{name} must lie in [{low:g}, {high:g}], got {value!r}")
    return number


def positive_int(name: str, value: object, high: int | None = None) -> int:
    """Return ``value`` as an int, or raise unless it is an integer in [1, high]."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ParameterError(f"{name} must be an integer >= 1, got {value!r}")
    if value < 1 or (high is not None and value > high):
        allowed = f"[1, {high}]" if high is not None else ">= 1"
        raise ParameterError(f"{name} must be an integer in {allowed}, got {value!r}")
    return value
