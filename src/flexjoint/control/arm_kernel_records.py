"""The arm controller as the compiled kernels read it: named records, field by field.

Numba passes a ``NamedTuple`` as it passes a tuple (no cost per call), so the
kernels name what they read rather than index positions. The single-link
records are in :mod:`flexjoint.sim.common`; these are the arm's.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Indices = NDArray[np.uint64]


class SparseRows(NamedTuple):
    """A matrix's nonzero entries row by row (compressed sparse rows).

    Row ``r``'s entries are ``value[start[r]:start[r + 1]]`` in columns
    ``column[...]``, in increasing column order. An arm controller's matrices are
    block diagonal per joint and mostly zero within a block (two-link EID: 84 of
    324 entries of ``A``, none of ``D``); a product over the nonzero entries in
    column order sums the same terms in the same order as the dense loop (the
    skipped terms are exact zeros), so it gives the same numbers.

    The offsets and columns are unsigned: a compiled loop then indexes with them
    directly, where a signed index is first tested for a negative (Python's
    from-the-end) value; measured on two-link-4096's controller, its products took
    about four times as long with signed indices.
    """

    start: Indices
    """(rows + 1,) offsets of each row's entries."""
    column: Indices
    """Column of each entry."""
    value: Array
    """Value of each entry."""


def sparse_rows(matrix: Array) -> SparseRows:
    """The nonzero entries of a 2-D ``matrix``, row by row (:class:`SparseRows`)."""
    dense = np.asarray(matrix, dtype=np.float64)
    rows, columns = np.nonzero(dense)  # row-major: each row's columns ascending
    start = np.searchsorted(rows, np.arange(dense.shape[0] + 1))
    return SparseRows(start.astype(np.uint64), columns.astype(np.uint64),
                      np.ascontiguousarray(dense[rows, columns]))


class ArmLawParts(NamedTuple):
    """The controller's linear part and law (``ctrl`` of
    :func:`~flexjoint.control.arm_law_kernel.arm_torque`; its ``conv`` is the nominal
    :class:`ArmPlant`)."""

    A: SparseRows
    """State matrix of every chain, block diagonal."""
    B: SparseRows
    """Input matrix on the per-joint inputs ``[q, θ, τ, r0..r4, g̃, a, j]``."""
    C: SparseRows
    """Output matrix: four outputs per joint."""
    D: SparseRows
    """Feedthrough of the inputs to the outputs."""
    chain_states: int
    """States per joint."""
    law: int
    """0: ``τ = v0 + ff``; 1: the converter (15); 2: the converter on Kalman derivatives;
    3: the converter with each joint's sliding term."""
    gravity_scale: Array
    """``1/(mgL)_i`` where a chain reads ``g̃_i``, else 0."""
    sliding: Array
    """(n, 2): switching gain k and boundary layer φ per joint (law 3; else zeros)."""
    decoupling: Array
    """(n,): each chain's coefficient ``D_i`` of the ë estimate in the converter, 1/s²."""


class ArmPlant(NamedTuple):
    """An arm's model as the kernels read it: the nominal arm a converter inverts, or the
    true arm an engine integrates (in a batch, each array with a leading run axis)."""

    H: Array
    """Mass-matrix coefficients (``ArmParameters.dynamics_coefficients``)."""
    G: Array
    """Gravity coefficients."""
    Ic: Array
    """Constant inertia terms."""
    g: float
    """Gravity, m/s²."""
    K: Array
    """Joint stiffnesses, N·m/rad."""
    I: Array  # noqa: E741 - the paper's symbol
    """Motor inertias, kg·m²."""


class ArmDiscreteParts(NamedTuple):
    """The discretised linear part, ``ξ⁺ = Φ ξ + Γ_s s + Γ_h h``, ``x = M ξ + S s``
    (block diagonal per joint, as the continuous part)."""

    Phi: SparseRows
    Gamma_s: SparseRows
    Gamma_h: SparseRows
    M: SparseRows
    S: SparseRows


class ArmStepArguments(NamedTuple):
    """What :func:`~flexjoint.control.arm_digital_step.arm_digital_step` takes after the
    readings and the table column: the controller's state and constants."""

    xi: Array
    """Discrete state, updated in place."""
    held: Array
    """(6, n): the rows of :mod:`~flexjoint.control.arm_digital_step` (last good q, θ;
    the command and the input deficit in flight; the replaced readings' counts)."""
    disc: ArmDiscreteParts
    ctrl: ArmLawParts
    conv: ArmPlant
    ref: Array
    """(n, 5, samples) reference and its four derivatives at the samples."""
    ff: Array
    """(n, samples) feedforward torque at the samples."""
    limits: Array
    """``[torque limit (N·m), rate limit · Ts (N·m), applied-input rule (1 or 0)]``."""
    delay: bool
    """The command acts from the next sample."""
    bound: float
    """A reading beyond it (rad) is corrupt."""
    ws: tuple
    """:func:`~flexjoint.control.arm_law_kernel.workspace` and the sampled inputs,
    continuous state and held inputs."""
    out: Array
    """(n,) the acting torques, N·m."""
