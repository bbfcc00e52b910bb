"""A sine in plain arithmetic, for the sampled engines' plant: the same bits on every CPU
and in vector lanes.

The sampled engines evaluate ``sin q`` of (4) four times a plant step. A call to the C
library's ``sin`` cannot enter a vector register, so a batch of runs in lanes waited on
one call per lane and stage; and that ``sin`` is each platform's own, so the last bits
differ between machines. :func:`sine` is FDLIBM's (Sun Microsystems, 1993; as FreeBSD's
msun and musl ship it): the angle less the nearest multiple of π/2 in three Cody-Waite
rounds (π/2 split into 33-bit parts, so each product by the quadrant is exact), then
the polynomial kernels ``__kernel_sin`` and ``__kernel_cos`` on the remainder and its
tail. Every step is an IEEE addition or product, so numba inlines it and LLVM packs
lanes side by side.
Where FDLIBM takes the second and third rounds only after a cancellation, this takes
all three always and keeps each difference's rounding error (Dekker's Fast2Sum, exact
where the terms are ordered by size or the difference is exact, as in FDLIBM's own
rounds), and it evaluates both kernels and selects: no branch, so the lanes stay in
vector registers (Knuth's TwoSum, exact for any order, kept LLVM from vectorising).
FDLIBM bounds the error below 1 ulp; ``tests/test_sine.py`` measures it against
``mpmath`` at 200 bits (0.71 ulp at worst over 42,000 angles, the hard cases of the
reduction among them). Past :data:`REDUCED` rad (and for NaN and ±inf) the reduction
runs out of bits and :func:`sine` calls ``numpy.sin``.

No library offers this: numba's vector sine (Intel's SVML) exists on x86 only, is not
the scalar path's, and is not reproducible across machines.
"""

from __future__ import annotations

import numba
import numpy as np

_exact = numba.njit(cache=True, error_model="numpy", fastmath=False, forceinline=True)
# its own flags, inlined by LLVM (which keeps them): under a caller's fast-math a
# contracted or reassociated step would lose the rounds' exact terms

REDUCED = 1.0e6
"""Largest ``|x|``, rad, reduced here: the quadrant below 2²⁰ keeps each product with a
33-bit part of π/2 exact (FDLIBM's medium range, ``|x| < 2²⁰·π/2``)."""

_TO_INTEGER = 6755399441055744.0  # 1.5 · 2⁵²: x + it − it rounds x to an integer (ties even)
_INV_PIO2 = 6.36619772367581382433e-01  # 0x3FE45F306DC9C883
_PIO2_1 = 1.57079632673412561417e00  # 0x3FF921FB54400000, first 33 bits of π/2
_PIO2_2 = 6.07710050630396597660e-11  # 0x3DD0B4611A600000, next 33 bits
_PIO2_3 = 2.02226624871116645580e-21  # 0x3BA3198A2E000000, next 33 bits
_PIO2_3T = 8.47842766036889956997e-32  # 0x397B839A252049C1

_S1 = -1.66666666666666324348e-01  # FDLIBM k_sin.c
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10

_C1 = 4.16666666666666019037e-02  # FDLIBM k_cos.c
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@_exact
def _kernel_sin(x: float, y: float) -> float:
    """sin(x + y) for ``|x| ≤ π/4``, ``y`` the tail of ``x`` (FDLIBM ``__kernel_sin``)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@_exact
def _kernel_cos(x: float, y: float) -> float:
    """cos(x + y) for ``|x| ≤ π/4`` (FreeBSD's ``__kernel_cos``, without branches)."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@_exact
def reduced_sine(x: float) -> float:
    """sin x for ``|x| ≤`` :data:`REDUCED` (module docstring); garbage beyond, where a
    vector loop replaces it by ``numpy.sin`` in a loop of its own (a call in the vector
    loop would keep it scalar)."""
    fn = (x * _INV_PIO2 + _TO_INTEGER) - _TO_INTEGER
    r1 = x - fn * _PIO2_1  # exact: each fn·part has at most 53 bits
    p2 = fn * _PIO2_2
    r2 = r1 - p2
    e2 = (r1 - r2) - p2
    p3 = fn * _PIO2_3
    r3 = r2 - p3
    e3 = (r2 - r3) - p3
    tail = fn * _PIO2_3T - (e2 + e3)
    y0 = r3 - tail
    y1 = (r3 - y0) - tail
    small = fn == 0.0  # |x| ≤ π/4 as it is, as FDLIBM takes it (and −0 keeps its sign)
    y1 = 0.0 if small else y1
    y0 = x if small else y0
    quadrant = int(fn) & 3
    s = _kernel_sin(y0, y1)
    c = _kernel_cos(y0, y1)
    value = c if quadrant & 1 else s
    return -value if quadrant & 2 else value


@_exact
def sine(x: float) -> float:
    """sin x, rad, within 1 ulp (module docstring); the same bits on every machine for
    ``|x| ≤`` :data:`REDUCED`, ``numpy.sin`` beyond and for NaN and ±inf.

    Parameters
    ----------
    x : float
        Angle, rad.
    """
    if abs(x) <= REDUCED:
        return reduced_sine(x)
    return np.sin(x)
