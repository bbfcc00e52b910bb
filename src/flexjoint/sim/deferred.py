"""Series of a result that an engine computes when they are first read.

A continuous single-link run steps its kernel and then derives 20 001 output
samples from the steps' data. The link and motor angles and velocities are
derived at once; the controller's states, the estimate δ̃ and the torque (a
product over all the loop's states and the torque law at every sample) may
wait until a caller reads one of them. What is read is what the engine would
have stored: the same function computes it, only later, and keeps it.

:class:`DeferredSeries` is the dataclass field that holds either an array or a
:class:`Deferred` (the standard library's descriptor-typed fields: the
dataclass's ``__init__`` stores through it, reading computes on first access).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Generic, TypeVar, overload

T = TypeVar("T")


class Deferred(Generic[T]):
    """A value computed by ``make()`` when first read, then kept."""

    __slots__ = ("_make",)

    def __init__(self, make: Callable[[], T]) -> None:
        self._make = make

    def __call__(self) -> T:
        """The value (``make()`` itself: :class:`DeferredSeries` keeps it)."""
        return self._make()


class DeferredSeries(Generic[T]):
    """A dataclass field holding a value or a :class:`Deferred` of it.

    Reading the field gives the value, computing a deferred one once. The field has
    no default (class access raises ``AttributeError``, as the dataclass rules
    require for a descriptor without one).
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self._name = name
        self._slot = f"_{name}_value"

    @overload
    def __get__(self, instance: None, owner: type) -> DeferredSeries[T]: ...
    @overload
    def __get__(self, instance: object, owner: type | None = None) -> T: ...
    def __get__(self, instance: object | None, owner: type | None = None) -> Any:
        if instance is None:
            raise AttributeError(self._name)  # no default for the dataclass
        value = instance.__dict__[self._slot]
        if isinstance(value, Deferred):
            value = value()
            instance.__dict__[self._slot] = value
        return value

    def __set__(self, instance: object, value: T | Deferred[T]) -> None:
        instance.__dict__[self._slot] = value


def settle(instance: object) -> dict[str, Any]:
    """``instance.__dict__`` with every deferred value computed (for pickling: a
    :class:`Deferred` holds a closure, which does not pickle)."""
    for name in list(instance.__dict__):
        if isinstance(instance.__dict__[name], Deferred):
            getattr(instance, name.removeprefix("_").removesuffix("_value"))
    return dict(instance.__dict__)
