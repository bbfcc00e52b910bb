"""Exceptions raised by flexjoint.

Every error a user can cause by bad input is a :class:`ParameterError` (a
``ValueError``) whose message names the field and the allowed range.
"""

from __future__ import annotations


class FlexjointError(Exception):
    """Base class of all flexjoint errors."""


class ParameterError(FlexjointError, ValueError):
    """A parameter, scenario key or option is out of its allowed range."""


class ScenarioError(ParameterError):
    """A scenario file or mapping is malformed (unknown key, wrong type, ...)."""


class DesignError(FlexjointError):
    """A controller design cannot be computed (e.g. uncontrollable pair)."""


class FlexjointWarning(UserWarning):
    """A run that completes but may not mean what it seems (e.g. an under-resolved input)."""
