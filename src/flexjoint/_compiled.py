"""Numba's options for the compiled kernels' inner functions.

Numba counts references to every array it slices or takes from a record, with
an atomic add and subtract each time. In the arm kernels' small functions,
called four times a step, those counts were most of the time (measured: a
two-link closed-loop derivative 2.9 µs with them, 1.1 µs without). A function
that allocates nothing needs no counting: :data:`leaf_jit` compiles it without
numba's runtime (the ``_nrt`` option; numba refuses to compile an allocation
there, so a leaf that allocates fails loudly rather than leaking). Where a
numba version does not offer the option, the functions compile as usual.
"""

from __future__ import annotations

from typing import Any

import numba

try:
    from numba.core.cpu import CPUTargetOptions

    _WITHOUT_RUNTIME: dict[str, Any] = (
        {"_nrt": False} if hasattr(CPUTargetOptions, "_nrt") else {}
    )
except ImportError:  # pragma: no cover - a numba without the module
    _WITHOUT_RUNTIME = {}

jit = numba.njit(cache=True, error_model="numpy")
"""The kernels' decorator."""
leaf_jit = numba.njit(cache=True, error_model="numpy", **_WITHOUT_RUNTIME)
"""The decorator of a kernel function that allocates nothing (module docstring)."""
inline_leaf_jit = numba.njit(cache=True, error_model="numpy", forceinline=True, **_WITHOUT_RUNTIME)
""":data:`leaf_jit` for a function that LLVM must inline where it is called, with the
functions it calls (numba passes ``forceinline`` on to them). Numba passes every array
of a record argument as its seven or more words, so a call that takes the arm
controller's records pushes about 380 words: measured on two-link-4096, one sample of
the controller's update 1.75 µs called, 1.18 µs inlined."""
