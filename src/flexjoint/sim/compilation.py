"""Saying when a compiled kernel is about to be built.

numba compiles each kernel on its first call and caches it on disk
(``__pycache__`` beside the source, or ``$NUMBA_CACHE_DIR``); later processes
load it in well under a second. The first call on a machine therefore waits
for the compiler, and says so here: one line through the ``flexjoint``
logger (the command line prints it), naming the kernel, that it happens once
and how long it usually takes.
"""

from __future__ import annotations

import logging
from typing import Any

LOG = logging.getLogger("flexjoint")

TYPICAL_SECONDS = {"single-run": 10, "batch": 15, "sampled-data": 5, "sampled-data batch": 5}
"""First-call times with an empty cache on the 2-core development machine, s: 9.6,
14.8, 2.7 and 3.5 measured (the sampled-data kernels after the others, whose
helpers they share), rounded up."""


def needs_compiling(dispatcher: Any) -> bool:
    """True if ``dispatcher`` has no compiled version in memory nor in its disk cache
    (False for anything that is not a numba dispatcher)."""
    if getattr(dispatcher, "signatures", True):
        return False
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is None:  # not cached on disk: it compiles on its first call
        return True
    try:
        # numba's own check: the index is empty when missing or stale
        return not cache_file._load_index()
    except Exception:  # an unknown numba layout: say nothing
        return False


def announce(dispatcher: Any, kernel: str) -> bool:
    """Log that ``kernel`` (a key of :data:`TYPICAL_SECONDS`) is being compiled, if it
    is; returns whether it is."""
    if not needs_compiling(dispatcher):
        return False
    LOG.info(
        "compiling the %s kernel: once on this machine, later runs load it from the cache "
        "(usually about %d s)",
        kernel,
        TYPICAL_SECONDS.get(kernel, 20),
    )
    return True
