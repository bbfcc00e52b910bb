"""The sampled engines' sine (:mod:`flexjoint.model.sine`) against an independent
reference: ``mpmath`` at 200 bits, which imports nothing of flexjoint.

FDLIBM bounds the error of its ``sin`` below 1 ulp of the result; the test asks that
of every point, measured in units of the spacing of doubles at the true value. The
lanes' vector form must give the scalar form's bits: both are the same IEEE
operations, compiled without fast-math.
"""

from __future__ import annotations

import math

import mpmath
import numba
import numpy as np
import pytest

from flexjoint.model.sine import REDUCED, sine
from flexjoint.sim.sampled_lanes_kernel import LANES, _lane_sines


@numba.njit(cache=False)
def _sines(xs):  # pragma: no cover - compiled
    out = np.empty_like(xs)
    for i in range(xs.shape[0]):
        out[i] = sine(xs[i])
    return out


@numba.njit(cache=False)
def _lanes(xs):  # pragma: no cover - compiled
    out = np.empty_like(xs)
    row = np.empty((1, LANES))
    sines = np.empty(LANES)
    for g in range(xs.shape[0] // LANES):
        for w in range(LANES):
            row[0, w] = xs[g * LANES + w]
        _lane_sines(row, sines)
        for w in range(LANES):
            out[g * LANES + w] = sines[w]
    return out


def _points() -> np.ndarray:
    rng = np.random.default_rng(20261224)
    near = np.arange(1, 4001) * (math.pi / 2)  # the reduction's hard cases
    k = rng.integers(1, 600_000, 4000).astype(float)
    # remainders about −k·(π/2 − its first 33 bits): the second round's terms then
    # differ in size by less than the Fast2Sum bound asks
    second = k * (math.pi / 2) - rng.uniform(0.2, 3.0, k.size) * k * 6.0771005063e-11
    return np.concatenate([
        rng.uniform(-10.0, 10.0, 16000),  # where a joint's angle lives
        near + rng.uniform(-1e-9, 1e-9, near.size), near, -near, second, -second,
        10.0 ** rng.uniform(-300.0, -1.0, 2000) * rng.choice([-1.0, 1.0], 2000),
        rng.uniform(-REDUCED, REDUCED, 4000),
        [0.0, -0.0, math.pi / 4, -math.pi / 4, REDUCED, -REDUCED, 5e-324],
    ])  # fmt: skip


def _ulp_errors(xs: np.ndarray, values: np.ndarray) -> np.ndarray:
    mpmath.mp.prec = 200
    errors = np.empty(xs.size)
    for i, (x, v) in enumerate(zip(xs.tolist(), values.tolist(), strict=True)):
        true = mpmath.sin(mpmath.mpf(x))
        spacing = math.ulp(float(true)) if true != 0 else 5e-324
        errors[i] = float(abs(mpmath.mpf(v) - true)) / spacing
    return errors


def test_within_one_ulp_of_the_true_sine() -> None:
    xs = _points()
    errors = _ulp_errors(xs, _sines(xs))
    worst = int(np.argmax(errors))
    assert errors[worst] < 1.0, f"sin({xs[worst]!r}) is {errors[worst]:.3f} ulp off"


def test_lanes_give_the_scalar_bits() -> None:
    xs = _points()
    xs = xs[: xs.size - xs.size % LANES]
    assert np.array_equal(_lanes(xs), _sines(xs))


def test_signed_zero_and_what_is_not_reduced() -> None:
    assert math.copysign(1.0, sine(-0.0)) == -1.0
    assert math.copysign(1.0, sine(0.0)) == 1.0
    for x in (math.nan, math.inf, -math.inf):
        assert math.isnan(sine(x))
    far = np.array([1.5e6, -3.0e7, 1e300])
    assert np.array_equal(_sines(far), np.sin(far))  # numpy's sine where no reduction is


@pytest.mark.parametrize("x", [1.0e6 * (1 - 2**-52), -1.0e6])
def test_the_edge_of_the_reduced_range(x: float) -> None:
    assert _ulp_errors(np.array([x]), np.array([sine(x)]))[0] < 1.0
