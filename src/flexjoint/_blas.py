"""One BLAS thread while the package computes.

The package's matrices are small (a controller's tens of states, an output
product of a thousand rows), and a multi-threaded BLAS leaves its threads
spinning after every call, where they take a core from the compiled kernels and
from the next call: on a two-core machine with a second process busy, one 20 s
``paper-position`` run took 16 ms with OpenBLAS's two threads and 4.3 ms with one,
a ``position-4096`` run 80 ms and 25 ms. The entry points run under
:func:`one_blas_thread`; the user's own numpy calls outside them keep their
threads. The limit is process-wide (BLAS has no per-thread setting), so it is
counted: set when the first caller enters, restored when the last one leaves,
whichever Python thread that is. OpenBLAS does not always take a limit set from a
second thread while a limit set from the main one is active (seen under an outer
``threadpoolctl.threadpool_limits``); such runs keep the threads they had: slower,
the same numbers (a product's entries do not depend on the thread count).
"""

from __future__ import annotations

import functools
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

from threadpoolctl import ThreadpoolController

F = TypeVar("F", bound=Callable[..., Any])
_LOCK = threading.Lock()
_STATE: dict[str, Any] = {"depth": 0, "limit": None, "controller": None, "scipy": None}


def _controller() -> ThreadpoolController:
    """The thread-pool controller, built again once scipy's linear algebra (which
    loads its own OpenBLAS) has been imported since (building costs about 2 ms)."""
    scipy_loaded = "scipy.linalg" in sys.modules
    if _STATE["controller"] is None or _STATE["scipy"] != scipy_loaded:
        _STATE["controller"] = ThreadpoolController()
        _STATE["scipy"] = scipy_loaded
    controller: ThreadpoolController = _STATE["controller"]
    return controller


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with one BLAS thread (nested and concurrent uses limit once)."""
    with _LOCK:
        if _STATE["depth"] == 0:
            _STATE["limit"] = _controller().limit(limits=1, user_api="blas")
        _STATE["depth"] += 1
    try:
        yield
    finally:
        with _LOCK:
            _STATE["depth"] -= 1
            if _STATE["depth"] == 0:
                _STATE["limit"].restore_original_limits()
                _STATE["limit"] = None


def with_one_blas_thread(function: F) -> F:
    """``function`` run under :func:`one_blas_thread`."""

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with one_blas_thread():
            return function(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
