"""The arm kernels' shared parts: the trigonometric tables and the sparse rows.

Both replace a computation the kernels did before by one that must give the
same numbers: the tables by direct calls of sin and cos per entry, the sparse
products by the dense loop over every column. The references here are those
direct computations, written in plain Python.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexjoint.control.arm_kernel_records import sparse_rows
from flexjoint.control.arm_law_kernel import affine, row_dot
from flexjoint.model.arm_dynamics import absolute, trig

ULP = np.finfo(float).eps
"""One rounding at 1: libm's sin and cos are within an ulp of the exact value, so a
mirrored entry may differ from a direct call by at most two ulps of 1 on a libm whose
sine is not odd to the bit (glibc's is: the entries compare equal there)."""


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_trig_tables_equal_direct_calls(n: int) -> None:
    rng = np.random.default_rng(n)
    q = rng.uniform(-7.0, 7.0, n)
    sc, pairs = trig(q)
    phi = [float(v) for v in absolute(q)]
    for k in range(n):
        assert sc[0, k] == pytest.approx(math.sin(phi[k]), rel=0, abs=2 * ULP)
        assert sc[1, k] == pytest.approx(math.cos(phi[k]), rel=0, abs=2 * ULP)
        for m in range(n):
            d = phi[k] - phi[m]
            assert pairs[0, k, m] == pytest.approx(math.sin(d), rel=0, abs=2 * ULP)
            assert pairs[1, k, m] == pytest.approx(math.cos(d), rel=0, abs=2 * ULP)
    # the diagonal is exact: sin 0 and cos 0
    assert np.all(pairs[0].diagonal() == 0.0) and np.all(pairs[1].diagonal() == 1.0)


def _dense_affine(P: np.ndarray, x: np.ndarray, Q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The loop the sparse product replaced: every column, in order."""
    out = np.empty(P.shape[0])
    for r in range(P.shape[0]):
        total = 0.0
        for c in range(P.shape[1]):
            total += P[r, c] * x[c]
        for c in range(Q.shape[1]):
            total += Q[r, c] * u[c]
        out[r] = total
    return out


def _sparse_matrix(rng: np.random.Generator, rows: int, cols: int) -> np.ndarray:
    matrix = rng.normal(size=(rows, cols)) * (rng.uniform(size=(rows, cols)) < 0.3)
    matrix[rows // 2] = 0.0  # a row with no entry
    return matrix


def test_sparse_rows_hold_the_nonzero_entries() -> None:
    rng = np.random.default_rng(1)
    dense = _sparse_matrix(rng, 9, 7)
    rows = sparse_rows(dense)
    rebuilt = np.zeros_like(dense)
    for r in range(dense.shape[0]):
        span = slice(rows.start[r], rows.start[r + 1])
        assert np.all(np.diff(rows.column[span].astype(np.int64)) > 0)  # increasing columns
        rebuilt[r, rows.column[span]] = rows.value[span]
    assert np.array_equal(rebuilt, dense)
    assert rows.value.size == np.count_nonzero(dense)
    # unsigned: the compiled loops index with them without a negative-index test
    assert rows.start.dtype == np.uint64 and rows.column.dtype == np.uint64


def test_sparse_affine_equals_the_dense_loop_exactly() -> None:
    # the skipped terms are exact zeros and the others are summed in the same order,
    # so the results are the same floating-point numbers
    rng = np.random.default_rng(2)
    P, Q = _sparse_matrix(rng, 18, 18), _sparse_matrix(rng, 18, 22)
    x, u = rng.normal(size=18) * 1e3, rng.normal(size=22)
    out = np.full(20, np.nan)
    affine(sparse_rows(P), x, sparse_rows(Q), u, out, 2)
    assert np.array_equal(out[2:], _dense_affine(P, x, Q, u))
    assert np.isnan(out[:2]).all()  # only the rows from the offset are written
    sparse = sparse_rows(P)
    for r in range(P.shape[0]):  # a start value is where the sum begins
        total = 1.5
        for c in range(P.shape[1]):
            total += P[r, c] * x[c]
        assert row_dot(sparse, r, x, 1.5) == total


def test_an_empty_matrix_gives_zeros() -> None:
    zero = np.zeros((4, 6))
    rows = sparse_rows(zero)
    assert rows.value.size == 0 and list(rows.start) == [0] * 5
    out = np.full(4, np.nan)
    affine(rows, np.ones(6), rows, np.ones(6), out, 0)
    assert np.array_equal(out, np.zeros(4))
