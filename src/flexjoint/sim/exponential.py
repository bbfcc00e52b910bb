"""The exponential integrator's linear part and coefficients (set-up, in numpy/scipy).

The closed loop ``ẋ = F(x, t)`` (plant (4)-(5) and any controller) is split as
``ẋ = L x + N(x, t)`` with ``L`` the closed loop linearised at the start on the
*model* plant (the design's nominal, with the true motor inertia), and stepped
by the exponential Runge–Kutta method of Hochbruck & Ostermann (2005, stiff
order 4, five stages). ``L`` carries the controller's fast linear modes (the
tracker's γ, the observer) and the loop through the converter, so the step is
set by the slow dynamics the remainder ``N`` holds (gravity, the converter's
nonlinear terms, the plant mismatch, disturbances, the reference), not by γ.

``N`` lies in a few known directions: ``N = R w(x, t)`` with ``R``'s columns
the link and motor acceleration rows, the controller's reference, torque and
feature columns (:data:`WEIGHTS`); the kernels compute the weights ``w`` and
apply the method's φ-function coefficients premultiplied by ``R``.

The motor inertia and the viscous gains are the plant terms whose mismatch
matters: they act on the motor's acceleration, where the controller's fast
modes enter. On the tracking preset, with the nominal inertia and no viscous
terms in ``L`` a 20 ms step is 6e-6 rad off an independent DOP853 solve; with
the true inertia and the viscous gains, 9e-8 rad. So ``L`` takes those from
the true plant and the rest (``mgL``, ``J``, ``K``) from the model. ``L`` is
affine in ``s = 1/I``; the batch engine evaluates each run's coefficients
from a Chebyshev expansion in ``s``.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from typing import NamedTuple, TypeVar

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..control.base import Controller
from ..control.law_kernel import torque_law
from ..errors import ParameterError
from ..model.params import PlantParameters
from .integrator import PLANT_STATES, series_sum

Array = NDArray[np.float64]
T = TypeVar("T")

WEIGHTS = (
    "link acceleration",
    "motor acceleration",
    "q_ref",
    "q_ref_d1",
    "q_ref_d2",
    "q_ref_d3",
    "q_ref_d4",
    "torque",
    "sin_q",
)
"""The remainder's weights in the kernels' order: the accelerations less their rows
of ``L``, the reference signals, the torque less its linear part and ``sin q`` less
its slope (``R``'s column is zero where a controller has no such input)."""
COEFFICIENTS = ("a21", "a31", "a32", "a41", "a42", "a51", "a52", "a54", "b1", "b4", "b5")
"""The method's φ-function coefficients, in the order the kernels read them."""


class Split(NamedTuple):
    """``L = L0 + s·e3 ℓᵀ`` and the remainder's directions ``R`` (see the module)."""

    L0: Array
    """``L`` without its motor-acceleration row (row 3), (n, n)."""
    ell: Array
    """Row 3 of ``L`` times the motor inertia: ``[K, −K, 0, 0, 0…] + ∂τ/∂x``, (n,)."""
    R: Array
    """Directions of the remainder, (n, m)."""
    torque_gradient: Array
    """``∂τ/∂x`` of the unlimited torque law at the start, (n,)."""
    cos_q0: float
    """Slope of the feature ``sin q`` in ``L``."""


class StepCoefficients(NamedTuple):
    """What one step of size ``h`` reads, transposed for the kernels' loops."""

    Eh: Array
    """``e^{hL}ᵀ``, (n, n)."""
    E2: Array
    """``e^{hL/2}ᵀ``, (n, n)."""
    MR: Array
    """``(h·coefficient·R)ᵀ`` of each of :data:`COEFFICIENTS`, (11, m, n)."""
    L2: Array
    """Row 2 of ``L`` (the link acceleration's linear part), (n,)."""
    L3: Array
    """Row 3 of ``L`` (the motor acceleration's linear part), (n,)."""


def closed_loop_split(
    controller: Controller,
    model: PlantParameters,
    x0: Array,
    reference0: Array,
    viscous: Array | None = None,
) -> Split:
    """The split of ``controller`` on ``model`` linearised at state ``x0`` (t = 0).

    Parameters
    ----------
    controller : Controller
    model : PlantParameters
        The plant ``L`` is built on: its ``mgL``, ``J``, ``K`` (the motor inertia
        enters through ``s``).
    x0 : ndarray
        Closed-loop state at t = 0 (plant then controller), the linearisation point.
    reference0 : ndarray
        The reference's 5 values at t = 0.
    viscous : ndarray, optional
        (2, 2) gains of ε1, ε2 on (q̇, θ̇) taken into ``L`` (default none).
    """
    n_c, n_meas, n_feat = controller.state_size, controller.n_meas, controller.n_features
    n = 4 + n_c
    q0 = float(x0[0])
    output_map, feature = linear_output_map(controller)
    dv = output_map[:4].copy()  # ∂v/∂x
    if n_feat:
        dv[:, 0] += feature[:4] * math.cos(q0)
    v0 = controller.outputs(x0[4:], x0[:4], reference0)
    v = np.zeros(4)
    v[: min(4, v0.size)] = v0[:4]
    law_gradient = _law_gradient(controller, v, x0[:4], reference0)
    gradient = law_gradient[:4] @ dv
    gradient[:4] += law_gradient[4:]

    L0 = np.zeros((n, n))
    L0[0, 2] = L0[1, 3] = 1.0
    L0[2, 0] = -(model.K + model.mgL * math.cos(q0)) / model.J
    L0[2, 1] = model.K / model.J
    ell = gradient.copy()
    ell[0] += model.K
    ell[1] -= model.K
    if viscous is not None:
        L0[2, 2:4] += viscous[0] / model.J
        ell[2:4] += viscous[1]
    b_tau = controller.b_tau
    if n_c:
        L0[4:, 4:] = controller.linear.A
        L0[4:, :n_meas] = controller.B_meas[:, :n_meas]
        if n_feat:
            L0[4:, 0] += controller.B_meas[:, n_meas] * math.cos(q0)
        L0[4:, :] += np.outer(b_tau, gradient)
    # a fixed layout (see WEIGHTS): the kernels write the weights at constant
    # offsets, which measured 2.4 times faster than skipping absent columns
    columns = np.zeros((n, len(WEIGHTS)))
    columns[2, 0] = columns[3, 1] = 1.0
    if n_c:
        columns[4:, 2:7] = controller.B_ref
        columns[4:, 7] = b_tau
        if n_feat:
            columns[4:, 8] = controller.B_meas[:, n_meas]
    if not (np.all(np.isfinite(L0)) and np.all(np.isfinite(ell)) and np.all(np.isfinite(columns))):
        raise ParameterError(
            "the closed loop's linear part at t = 0 overflows (inf or NaN): the plant "
            f"(m = {model.m:g}, L = {model.L:g}, I = {model.I:g}, J = {model.J:g}, "
            f"K = {model.K:g}) and the controller's gains must keep the loop's coefficients "
            "within floating point (magnitudes below about 1e308)"
        )
    return Split(L0, ell, np.ascontiguousarray(columns), gradient, math.cos(q0))


def reference_weights(signals: tuple[int, ...]) -> tuple[int, ...]:
    """The weight columns (:data:`WEIGHTS`) of reference signals ``signals`` (0: q_d,
    1-4: its derivatives)."""
    first = WEIGHTS.index("q_ref")
    return tuple(first + i for i in signals)


def active_columns(split: Split) -> NDArray[np.int64]:
    """Indices of the columns of ``R`` that are not zero."""
    return np.flatnonzero(np.any(split.R != 0.0, axis=0)).astype(np.int64)


def linear_part(split: Split, inertia: float) -> Array:
    """``L`` for motor inertia ``inertia`` (kg·m²)."""
    L = split.L0.copy()
    L[3] = split.ell / inertia
    return L


def phi_functions(M: Array) -> tuple[Array, Array, Array, Array]:
    """``(e^M, φ1(M), φ2(M), φ3(M))``, ``φ_k(z) = Σ_j z^j/(j+k)!``.

    One ``scipy.linalg.expm`` of the block matrix ``[[M, I, 0, 0], [0, 0, I, 0],
    [0, 0, 0, I], [0, 0, 0, 0]]``, whose first block row holds them all, after a
    diagonal balancing of ``M``: the tracker's entries span γ⁴ (1e12 at γ = 1000)
    and unbalanced the φ's lose 1e-7 of relative accuracy (measured on the
    tracking preset).
    """
    n = M.shape[0]
    balanced, (scale, _) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    big = np.zeros((4 * n, 4 * n))
    big[:n, :n] = balanced
    for k in range(3):
        big[k * n : (k + 1) * n, (k + 1) * n : (k + 2) * n] = np.eye(n)
    E = scipy.linalg.expm(big)
    out = [scale[:, None] * E[:n, k * n : (k + 1) * n] / scale[None, :] for k in range(4)]
    return out[0], out[1], out[2], out[3]


def step_coefficients(split: Split, inertia: float, h: float) -> StepCoefficients:
    """The coefficients of one step of size ``h`` (s) for motor inertia ``inertia``.

    Hochbruck & Ostermann's tableau, ``c = (0, ½, ½, 1, ½)``, written with
    ``φ_{k,j} = φ_k(c_j h L)``: ``a21 = ½φ1,2``; ``a31 = ½φ1,3 − φ2,3``,
    ``a32 = φ2,3``; ``a41 = φ1,4 − 2φ2,4``, ``a42 = a43 = φ2,4``;
    ``a52 = a53 = ½φ2,5 − φ3,4 + ¼φ2,4 − ½φ3,5``, ``a54 = ¼φ2,5 − a52``,
    ``a51 = ½φ1,5 − 2a52 − a54``; ``b1 = φ1 − 3φ2 + 4φ3``, ``b4 = −φ2 + 4φ3``,
    ``b5 = 4φ2 − 8φ3``.
    """
    L = linear_part(split, inertia)
    Eh, p1, p2, p3 = phi_functions(h * L)
    E2, q1, q2, q3 = phi_functions(0.5 * h * L)
    a52 = 0.5 * q2 - p3 + 0.25 * p2 - 0.5 * q3
    a54 = 0.25 * q2 - a52
    matrices = {
        "a21": 0.5 * q1,
        "a31": 0.5 * q1 - q2,
        "a32": q2,
        "a41": p1 - 2.0 * p2,
        "a42": p2,
        "a51": 0.5 * q1 - 2.0 * a52 - a54,
        "a52": a52,
        "a54": a54,
        "b1": p1 - 3.0 * p2 + 4.0 * p3,
        "b4": -p2 + 4.0 * p3,
        "b5": 4.0 * p2 - 8.0 * p3,
    }
    MR = np.stack([(h * matrices[name] @ split.R).T for name in COEFFICIENTS])
    return StepCoefficients(
        np.ascontiguousarray(Eh.T),
        np.ascontiguousarray(E2.T),
        np.ascontiguousarray(MR),
        np.ascontiguousarray(L[2]),
        np.ascontiguousarray(L[3]),
    )


def dense_coefficients(split: Split, inertia: float, h: float, up: int) -> Array:
    """The method's continuous output at ``θ = i/up`` of a step, ``i = 1 … up``.

    ``x(θ) = e^{θhL} x_n + Q1(θ) w1 + Q4(θ) w4 + Q5(θ) w5`` from the quadratic
    through the stages at ``c = 0, 1, ½`` (the one ``b`` integrates):
    ``Q1 = θh(φ1 − 3θφ2 + 4θ²φ3)R``, ``Q4 = θh(−θφ2 + 4θ²φ3)R``,
    ``Q5 = θh(4θφ2 − 8θ²φ3)R`` at ``θhL``; exact at ``θ = 1``.

    Returns ``[e^{θhL}, Q1, Q4, Q5]ᵀ`` stacked, (up, n + 3m, n): the map from
    ``[x_n, w1, w4, w5]`` to ``x(θ)``.
    """
    L = linear_part(split, inertia)
    n, m = split.R.shape
    dense = np.empty((up, n + 3 * m, n))
    for i in range(1, up + 1):
        theta = i / up
        Et, f1, f2, f3 = phi_functions(theta * h * L)
        scale = theta * h
        dense[i - 1, :n] = Et.T
        dense[i - 1, n : n + m] = (scale * (f1 - 3 * theta * f2 + 4 * theta**2 * f3) @ split.R).T
        dense[i - 1, n + m : n + 2 * m] = (scale * (-theta * f2 + 4 * theta**2 * f3) @ split.R).T
        dense[i - 1, n + 2 * m :] = (scale * (4 * theta * f2 - 8 * theta**2 * f3) @ split.R).T
    return dense


def linear_output_map(controller: Controller) -> tuple[Array, Array]:
    """``(G, g)``: the controller's linear outputs ``v = G x + g sin q + drive(t)``
    with ``x`` the closed-loop state (plant, then controller); ``G`` (p, n), ``g``
    (p,), p the kernels' padded output count."""
    blockT = controller.block_transposed
    n_ctrl, n_meas, n_feat = controller.state_size, controller.n_meas, controller.n_features
    rows = blockT[:, n_ctrl:].T  # (p, n_ctrl + n_meas + n_feat)
    G = np.zeros((rows.shape[0], 4 + n_ctrl))
    G[:, 4:] = rows[:, :n_ctrl]
    G[:, :n_meas] = rows[:, n_ctrl : n_ctrl + n_meas]
    feature = rows[:, n_ctrl + n_meas] if n_feat > 0 else np.zeros(rows.shape[0])
    return G, np.ascontiguousarray(feature)


def output_coefficients(stacked: Array, active: NDArray[np.int64], output_map: Array) -> Array:
    """:func:`dense_coefficients` ``stacked`` (up, n + 3m, n) as the single-run kernel
    applies it: its rows for ``[x_k]`` and the active weights only, and with the
    linear outputs ``output_map @ x`` beside the state, side by side over ``θ``:
    (n + 3·len(active), up·(n + p)). One product of a run's step data with it gives
    every output sample's state and linear outputs."""
    _, rows, n = stacked.shape
    m = (rows - n) // 3
    keep = np.concatenate([np.arange(n), n + active, n + m + active, n + 2 * m + active])
    block = stacked[:, keep, :]
    full = np.concatenate([block, block @ output_map.T], axis=2)
    return np.ascontiguousarray(full.transpose(1, 0, 2).reshape(keep.size, -1))


def plant_columns(dense: Array, up: int) -> Array:
    """The columns of :func:`output_coefficients`' map that give q, θ, q̇, θ̇ at each of
    the ``up`` points of a step: (rows, up·4)."""
    rows, columns = dense.shape
    by_point = dense.reshape(rows, up, columns // up)[:, :, :PLANT_STATES]
    return np.ascontiguousarray(by_point.reshape(rows, up * PLANT_STATES))


def _law_gradient(controller: Controller, v: Array, plant: Array, reference: Array) -> Array:
    """``∂law/∂(v0..v3, q, θ, q̇, θ̇)`` of the unlimited torque law, central differences
    (relative step 1e-6: about 1e-10 relative error, and ``L`` need only be near
    the Jacobian, the remainder takes the rest)."""
    args = np.concatenate([v, plant]).astype(float)
    law, params = int(controller.law), controller.law_params
    r = [float(value) for value in reference]
    gradient = np.zeros(8)
    for i in range(8):
        step = 1e-6 * max(1.0, abs(args[i]))
        up, down = args.copy(), args.copy()
        up[i] += step
        down[i] -= step
        high = torque_law(law, *map(float, up), *r, params)  # type: ignore[call-arg]
        low = torque_law(law, *map(float, down), *r, params)  # type: ignore[call-arg]
        gradient[i] = (high - low) / (2 * step)
    return gradient


class KernelSplit(NamedTuple):
    """The split as the single-run kernel reads it (:func:`kernel_split`)."""

    Eh: Array
    E2: Array
    MR: Array
    L2: Array
    L3: Array
    gradient: Array
    cos_q0: float
    active: NDArray[np.int64]
    """The columns of ``R`` that are not zero (the products skip the others)."""
    dense: Array
    """The map from a step's ``[x_k, w1, w4, w5]`` (weights at ``active``) to the
    continuous output ``[x, v_lin]`` at ``θ = i/up``, ``i = 1 … up``, side by side:
    (n + 3·len(active), up·(n + p)) (:func:`output_coefficients`)."""
    output_map: Array
    """(p, n): ``v_lin = output_map @ x``, the linear outputs' part that is linear in
    the state."""
    feature: Array
    """(p,): the linear outputs' column of the feature ``sin q`` (zeros without)."""
    dense_plant: Array
    """``dense``'s columns of the plant's four states at each ``θ``:
    (n + 3·len(active), up·4), the samples a run derives before any is read."""


class Family(NamedTuple):
    """A step's coefficients as Chebyshev series in ``s = 1/I`` over ``[s_low, s_high]``."""

    cheb: Array
    """(degree, P): the series of ``[e^{hL}ᵀ, e^{hL/2}ᵀ, (h·a·R)ᵀ × 11, L row 3]``
    flattened, in balanced coordinates."""
    unscale: Array
    """Factors from the balanced coefficients to the kernels' (:func:`balancing_unscale`)."""
    s_low: float
    s_high: float


class BatchSplit(NamedTuple):
    """The split as the batch kernel reads it (:func:`batch_split`)."""

    cheb: Array
    unscale: Array
    s: Array
    """``1/I`` of each run, 1/(kg·m²)."""
    s_low: float
    s_high: float
    m: int
    L2: Array
    l3_row: int
    """Offset of ``L``'s row 3 in the coefficient vector."""
    gradient: Array
    cos_q0: float
    active: NDArray[np.int64]
    """The columns of ``R`` that are not zero (the products skip the others)."""


CHEBYSHEV_TOLERANCE = 1e-14
"""Size of the dropped Chebyshev terms against the largest balanced coefficient."""
MAX_TERMS = 64


def coefficient_vector(split: Split, inertia: float, h: float) -> Array:
    """The kernels' coefficients at motor inertia ``inertia``, flattened."""
    step = step_coefficients(split, inertia, h)
    return np.concatenate([step.Eh.ravel(), step.E2.ravel(), step.MR.ravel(), step.L3])


def balancing_unscale(d: Array, m: int) -> Array:
    """Factors taking the coefficient vector from the coordinates ``x̃ = D⁻¹x``
    (``D = diag(d)``) to ``x``: ``d_r/d_c`` on ``e^{·}ᵀ[c, r]``, ``d_r`` on the
    ``(h·a·R)ᵀ[k, c, r]``, 1 on ``L``'s row 3."""
    n = d.size
    ratio = (d[None, :] / d[:, None]).ravel()  # [c, r] -> d_r / d_c
    return np.concatenate([ratio, ratio, np.tile(d, 11 * m), np.ones(n)])


def family_interval(s_model: float, s: Array) -> tuple[float, float]:
    """``[s_model·2^-a, s_model·2^b]``, the smallest with ``a, b ≥ 1`` covering ``s``.

    A single run and a batch row on the same plant read the same series (the
    interval does not depend on the other runs unless they leave a factor 2 of
    the model's inertia), so they agree to rounding.
    """
    a = max(1, math.ceil(math.log2(s_model / float(np.min(s))) + 1e-12))
    b = max(1, math.ceil(math.log2(float(np.max(s)) / s_model) + 1e-12))
    return s_model * 2.0**-a, s_model * 2.0**b


def fit_family(split: Split, h: float, low: float, high: float) -> Family:
    """Chebyshev series in ``s`` of the step coefficients over ``[low, high]``.

    Fitted in balanced coordinates (the tracker's rows span γ⁴; balanced, the
    entries are of one size); the number of terms doubles from 8 until the last
    two are below :data:`CHEBYSHEV_TOLERANCE` of their group's largest value,
    or a doubling no longer cuts them a hundredfold (they have sunk into the
    rounding of ``expm``), or :data:`MAX_TERMS` (φ of an affine family is entire
    in ``s``: the terms fall faster than geometrically; 16 on the presets).
    """
    n, m = split.R.shape
    _, (d, _) = scipy.linalg.matrix_balance(
        h * linear_part(split, 2.0 / (low + high)), permute=False, separate=True
    )
    unscale = balancing_unscale(d, m)
    terms, previous = 8, math.inf
    while True:
        nodes = np.cos(np.pi * (np.arange(terms) + 0.5) / terms)
        inertias = 2.0 / (low + high + nodes * (high - low))
        values = np.array([coefficient_vector(split, i, h) for i in inertias]) / unscale
        vander = np.polynomial.chebyshev.chebvander(nodes, terms - 1)
        cheb = 2.0 / terms * (vander.T @ values)
        cheb[0] /= 2.0
        tail = np.max(np.max(np.abs(cheb[-2:]), axis=0) / _group_scale(values, n, m))
        # done when small, or when doubling no longer cuts it a hundredfold: the
        # terms have reached the rounding of expm
        if tail <= CHEBYSHEV_TOLERANCE or tail > 1e-2 * previous or terms >= MAX_TERMS:
            return Family(np.ascontiguousarray(cheb), unscale, low, high)
        terms, previous = 2 * terms, tail


def _group_scale(values: Array, n: int, m: int) -> Array:
    """Each coefficient's scale for the tail test: the largest value of its group
    (each of the two exponentials; each column of each ``(h·a·R)ᵀ``; ``L``'s row)."""
    peak = np.max(np.abs(values), axis=0)
    nn = n * n
    scale = np.empty_like(peak)
    scale[:nn] = peak[:nn].max()
    scale[nn : 2 * nn] = peak[nn : 2 * nn].max()
    columns = peak[2 * nn : 2 * nn + 11 * m * n].reshape(11 * m, n)
    scale[2 * nn : 2 * nn + 11 * m * n] = np.repeat(columns.max(axis=1), n)
    scale[2 * nn + 11 * m * n :] = peak[2 * nn + 11 * m * n :].max()
    return scale + 1e-300


def evaluate_family(family: Family, s: float) -> Array:
    """The coefficient vector at ``s``, by the compiled sum every batch lane uses."""
    out = np.empty(family.cheb.shape[1])
    series_sum(family.cheb, family.unscale, float(s), family.s_low, family.s_high, out)
    return out


_CACHE: weakref.WeakKeyDictionary[Controller, dict[tuple[object, ...], object]] = (
    weakref.WeakKeyDictionary()
)
_CACHE_SIZE = 16
"""Entries kept per controller (splits, series and single-run coefficients)."""


def _cached(controller: Controller, key: tuple[object, ...], make: Callable[[], T]) -> T:
    entries = _CACHE.setdefault(controller, {})
    if key not in entries:
        if len(entries) >= _CACHE_SIZE:
            entries.pop(next(iter(entries)))
        entries[key] = make()
    return entries[key]  # type: ignore[return-value]


def _family(
    controller: Controller,
    model: PlantParameters,
    viscous: Array,
    x0: Array,
    reference0: Array,
    s: Array,
    h: float,
) -> tuple[Split, Family]:
    base = (
        (model.mgL, model.J, model.K),
        np.asarray(viscous, dtype=float).tobytes(),
        x0.tobytes(),
        np.asarray(reference0, dtype=float).tobytes(),
    )
    split = _cached(
        controller,
        ("split", *base),
        lambda: closed_loop_split(controller, model, x0, reference0, viscous),
    )
    low, high = family_interval(1.0 / model.I, s)
    family = _cached(
        controller,
        ("family", *base, float(h), low, high),
        lambda: fit_family(split, h, low, high),
    )
    return split, family


def kernel_split(
    controller: Controller,
    model: PlantParameters,
    inertia: float,
    viscous: Array,
    x0: Array,
    reference0: Array,
    h: float,
    up: int,
    zero_weights: tuple[int, ...] = (),
) -> KernelSplit:
    """The single-run kernel's split, cached per controller object: it depends on the
    design, the model, the true motor inertia, the viscous gains, the start, the
    step ``h`` and ``up`` (outputs at ``i/up`` of a step), not on the rest of the
    true plant or the disturbances' time part. The step coefficients come from the
    same series as a batch row's (:func:`fit_family`).

    ``zero_weights`` are weight columns (:data:`WEIGHTS`) that are zero all run
    long, such as a set point's derivatives (:func:`reference_weights`):
    the kernel and the output product skip them, which changes nothing but the
    time (their products are exactly zero)."""
    s = 1.0 / float(inertia)
    split, family = _family(controller, model, viscous, x0, reference0, np.array([s]), h)

    def make() -> KernelSplit:
        n, m = split.R.shape
        vector = evaluate_family(family, s)
        nn = n * n
        active = np.setdiff1d(active_columns(split), zero_weights).astype(np.int64)
        output_map, feature = linear_output_map(controller)
        dense = output_coefficients(dense_coefficients(split, inertia, h, up), active, output_map)
        return KernelSplit(
            np.ascontiguousarray(vector[:nn].reshape(n, n)),
            np.ascontiguousarray(vector[nn : 2 * nn].reshape(n, n)),
            np.ascontiguousarray(vector[2 * nn : 2 * nn + 11 * m * n].reshape(11, m, n)),
            np.ascontiguousarray(split.L0[2]),
            np.ascontiguousarray(vector[2 * nn + 11 * m * n :]),
            np.ascontiguousarray(split.torque_gradient),
            split.cos_q0,
            active,
            dense,
            output_map,
            feature,
            plant_columns(dense, up),
        )

    key = ("single", id(family), s, float(h), int(up), zero_weights)
    return _cached(controller, key, make)


def batch_split(
    controller: Controller,
    model: PlantParameters,
    viscous: Array,
    x0: Array,
    reference0: Array,
    inertias: Array,
    h: float,
    zero_weights: tuple[int, ...] = (),
) -> BatchSplit:
    """The batch kernel's split: the runs' ``s = 1/I`` and the shared series;
    ``zero_weights`` as :func:`kernel_split`'s."""
    s = 1.0 / np.asarray(inertias, dtype=float)
    split, family = _family(controller, model, viscous, x0, reference0, s, h)
    n, m = split.R.shape
    return BatchSplit(
        family.cheb,
        family.unscale,
        s,
        family.s_low,
        family.s_high,
        m,
        np.ascontiguousarray(split.L0[2]),
        2 * n * n + 11 * m * n,
        np.ascontiguousarray(split.torque_gradient),
        split.cos_q0,
        np.setdiff1d(active_columns(split), zero_weights).astype(np.int64),
    )
