"""A reference's closed form as constants, and its compiled evaluation.

The C export writes a reference as these constants and a few lines of C
(:mod:`flexjoint.export.c_source`); :func:`evaluate_reference` is the same
arithmetic in the same order, so a controller that tabulates its reference
with it (an arm's digital controller) reads what the exported C computes, to
the bit. ``Reference.evaluate`` is numpy's vectorised form of the same
functions and differs from it in the last bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..reference import FilteredSinusoid, Reference, RestToRest, SetPoint

Array = NDArray[np.float64]
KINDS = ("setpoint", "rest-to-rest", "filtered-sinusoid")


@dataclass(frozen=True, eq=False)
class ReferenceModel:
    """The reference q_d(t) and four derivatives as constants of a closed form.

    ``kind`` is ``"setpoint"`` (``values[0]``), ``"rest-to-rest"`` (start, end,
    duration, t_start, then ``duration**k`` for k = 0..4 and the blend
    polynomial's coefficients per derivative) or ``"filtered-sinusoid"`` (the
    particular and homogeneous parts of :class:`~flexjoint.reference.FilteredSinusoid`).
    """

    kind: str
    values: dict[str, float]
    tables: dict[str, Array]


def reference_model(reference: Reference) -> ReferenceModel:
    """Constants of ``reference``'s closed form, evaluated by the C code at k·Ts.

    Raises
    ------
    ParameterError
        For a resonant filtered sinusoid (evaluated by a matrix exponential in
        Python) or a reference type without a C form.
    """
    if isinstance(reference, SetPoint):
        return ReferenceModel("setpoint", {"value": reference.value}, {})
    if isinstance(reference, RestToRest):
        blend = reference_blend()
        return ReferenceModel(
            "rest-to-rest",
            {
                "start": reference.start,
                "end": reference.end,
                "duration": reference.duration,
                "t_start": reference.t_start,
            },
            {
                "duration_powers": np.array([reference.duration**k for k in range(5)]),
                **{f"blend{k}": coefficients for k, coefficients in enumerate(blend)},
            },
        )
    if isinstance(reference, FilteredSinusoid):
        particular = reference._particular()
        if particular is None:
            raise ParameterError(
                "reference: a filtered sinusoid at resonance (a0 = frequency², a1 = 0) is "
                "evaluated by a matrix exponential and cannot be exported"
            )
        a_s, a_c = particular
        w, phase = reference.frequency, reference.phase
        x_h0 = np.array(
            [
                reference.q0 - (a_s * math.sin(phase) + a_c * math.cos(phase)),
                reference.q_dot0 - w * (a_s * math.cos(phase) - a_c * math.sin(phase)),
            ]
        )
        mu = -0.5 * reference.a1
        delta2 = 0.25 * reference.a1**2 - reference.a0
        Fm = np.array([[-mu, 1.0], [-reference.a0, -reference.a1 - mu]])
        M, _ = reference._system()
        rows = np.stack([np.linalg.matrix_power(M, k)[0] for k in range(5)])
        return ReferenceModel(
            "filtered-sinusoid",
            {
                "a_s": a_s,
                "a_c": a_c,
                "frequency": w,
                "phase": phase,
                "mu": mu,
                "delta2": delta2,
                "delta": math.sqrt(abs(delta2)),
            },
            {"x_h0": x_h0, "v": Fm @ x_h0, "rows": rows},
        )
    raise ParameterError(f"reference {type(reference).__name__} has no C form to export")


def reference_blend() -> list[Array]:
    """Coefficients (lowest power first) of the rest-to-rest blend and its 4 derivatives."""
    from ..reference import _BLEND

    out = []
    blend = _BLEND
    for _ in range(5):
        out.append(np.asarray(blend.coef, dtype=float))
        blend = blend.deriv()
    return out


def packed(model: ReferenceModel) -> tuple[int, Array, Array, Array, NDArray[np.int64]]:
    """``(kind, params, rows, blend, sizes)``: ``model`` as :func:`evaluate_reference` reads
    it (``params``: the values in a fixed order; ``blend`` padded, ``sizes`` its lengths)."""
    kind = KINDS.index(model.kind)
    v, t = model.values, model.tables
    blend, sizes, rows = np.zeros((5, 1)), np.zeros(5, dtype=np.int64), np.zeros((5, 4))
    if kind == 0:
        params = np.array([v["value"]])
    elif kind == 1:
        params = np.array([v["start"], v["end"], v["duration"], v["t_start"],
                           *t["duration_powers"]])  # fmt: skip
        width = max(t[f"blend{k}"].size for k in range(5))
        blend = np.zeros((5, width))
        for k in range(5):
            sizes[k] = t[f"blend{k}"].size
            blend[k, : sizes[k]] = t[f"blend{k}"]
    else:
        params = np.array([v["frequency"], v["phase"], v["a_s"], v["a_c"], v["mu"],
                           v["delta2"], v["delta"], *t["x_h0"], *t["v"]])  # fmt: skip
        rows = np.ascontiguousarray(t["rows"], dtype=np.float64)
    return kind, params, rows, blend, sizes


@numba.njit(cache=True, error_model="numpy")
def evaluate_reference(kind, params, rows, blend, sizes, t, out):  # pragma: no cover
    """``out = [q_d, q̇_d, q̈_d, q⃛_d, q_d⁽⁴⁾]`` at ``t`` (s), the C export's arithmetic."""
    if kind == 0:
        out[0] = params[0]
        for k in range(1, 5):
            out[k] = 0.0
        return
    if kind == 1:
        start, end, duration, t_start = params[0], params[1], params[2], params[3]
        x = (t - t_start) / duration
        inside = (t > t_start) and (t < t_start + duration)
        if x < 0.0:
            x = 0.0
        if x > 1.0:
            x = 1.0
        for k in range(5):
            value = blend[k, sizes[k] - 1]
            for i in range(sizes[k] - 2, -1, -1):
                value = blend[k, i] + value * x
            value = value / params[4 + k]
            out[k] = value if (k == 0 or inside) else 0.0
        out[0] = start + (end - start) * out[0]
        for k in range(1, 5):
            out[k] *= end - start
        return
    w, phase, a_s, a_c, mu, delta2, delta = (params[0], params[1], params[2], params[3],
                                             params[4], params[5], params[6])  # fmt: skip
    s = np.sin(w * t + phase)
    c = np.cos(w * t + phase)
    if delta2 > 0.0:
        fast = np.exp((mu + delta) * t)
        slow = np.exp((mu - delta) * t)
        C = 0.5 * (fast + slow)
        S = 0.5 * (fast - slow) / delta
    else:
        x = delta * t
        decay = np.exp(mu * t)
        C = decay * np.cos(x)
        S = decay * t * (np.sin(x) / x if x != 0.0 else 1.0)
    X0 = a_s * s + a_c * c + (C * params[7] + S * params[9])
    X1 = w * (a_s * c - a_c * s) + (C * params[8] + S * params[10])
    for k in range(5):
        total = 0.0
        total += rows[k, 0] * X0
        total += rows[k, 1] * X1
        total += rows[k, 2] * s
        total += rows[k, 3] * c
        out[k] = total


@numba.njit(cache=True, error_model="numpy")
def reference_table(kind, params, rows, blend, sizes, first, count, sample_time, out):
    """``out[:, j]`` = the reference at ``(first + j)·Ts`` for ``j < count``."""
    for j in range(count):
        evaluate_reference(kind, params, rows, blend, sizes, float(first + j) * sample_time,
                           out[:, j])  # fmt: skip
