"""A memory budget checked before an engine allocates its tables.

The engines tabulate the reference, the disturbances and the controller's
drives on their time grid and record their outputs: the sizes follow from
the duration, the output step, the integration step or sample time, and the number of
runs. A request beyond :func:`memory_limit` is refused before anything is
allocated, with the size it would take and the keys that set it.
"""

from __future__ import annotations

import os

from ..errors import ParameterError

DEFAULT_LIMIT_GB = 4.0
"""Default limit of one engine call, GiB (the machines here have 24 GiB)."""
ENVIRONMENT = "FLEXJOINT_MAX_MEMORY_GB"
"""Environment variable that overrides the limit, GiB (> 0)."""


def memory_limit() -> float:
    """The limit in bytes: :data:`DEFAULT_LIMIT_GB`, or ``$FLEXJOINT_MAX_MEMORY_GB``."""
    text = os.environ.get(ENVIRONMENT)
    if text is None:
        return DEFAULT_LIMIT_GB * 2**30
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value > 0.0 or value != value:
        raise ParameterError(f"{ENVIRONMENT} must be a number of GiB > 0, got {text!r}")
    return value * 2**30


def check_memory(doubles: float, what: str, keys: str) -> None:
    """Refuse a request of ``doubles`` float64 values.

    ``what`` says what is being sized; ``keys`` which settings to change.
    """
    need = 8.0 * float(doubles)
    limit = memory_limit()
    if need > limit:
        raise ParameterError(
            f"{what} would take {need / 2**30:.3g} GiB, more than the {limit / 2**30:.3g} GiB "
            f"limit (${ENVIRONMENT}); change {keys}"
        )
