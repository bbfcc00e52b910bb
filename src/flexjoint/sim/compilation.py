"""Saying when a compiled kernel is about to be built.

numba compiles each kernel on its first call and caches it on disk
(``__pycache__`` beside the source, or ``$NUMBA_CACHE_DIR``); later processes
load it in well under a second. The first call on a machine therefore waits
for the compiler, and says so here: one line through the ``flexjoint``
logger (the command line prints it), naming the kernel, that it happens once
and how long it usually takes.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from typing import Any

from numba.core import config as numba_config

LOG = logging.getLogger("flexjoint")

TYPICAL_SECONDS = {"single-run": 5, "batch": 12, "sampled-data": 5, "sampled-data batch": 5,
                   "sampled-data arm batch": 30}
"""First-call times with an empty cache on the 2-core development machine, s: 3.7,
10.0, 2.7 and 3.5 measured (the sampled-data kernels after the others, whose
helpers they share), rounded up."""


def needs_compiling(dispatcher: Any) -> bool:
    """True if ``dispatcher`` has no compiled version in memory nor in its disk cache
    (False for anything that is not a numba dispatcher)."""
    if getattr(dispatcher, "overloads", True):  # compiled or loaded in this process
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


@contextlib.contextmanager
def superword_vectorisation() -> Iterator[None]:
    """Compile with LLVM's superword-level (SLP) vectoriser on, then restore numba's
    setting.

    numba leaves it off by default (numba#8852, after miscompilations reported in
    other code). The batch kernel's products keep eight lanes in eight named
    accumulators; SLP turns them into two vector registers, 1.5 times the runs/s
    (``benchmarks/bench_montecarlo.py``). Its results are tested against single
    runs and an independent solver. Only the compile inside this block is
    affected; the cached kernel keeps the vector code.
    """
    previous = numba_config.SLP_VECTORIZE  # type: ignore[attr-defined]
    numba_config.SLP_VECTORIZE = 1  # type: ignore[attr-defined]
    try:
        yield
    finally:
        numba_config.SLP_VECTORIZE = previous  # type: ignore[attr-defined]
