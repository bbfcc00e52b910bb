"""Helpers every engine shares: the controller as the kernels take it, the initial
state, the plant and disturbance tables of many runs, divergence messages and the
batch result. No engine and no scenario is imported here."""

from __future__ import annotations

import contextlib
import functools
import itertools
import threading
import warnings
import weakref
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from ..control.base import Controller
from ..errors import FlexjointWarning
from ..model.actuator import DCMotor
from ..model.disturbance import Disturbances
from ..model.params import PlantParameters
from ..model.plant import InitialState
from ..reference import Reference
from .integrator import STATUS_NONFINITE, STATUS_OK
from .result import BatchResult

Array = NDArray[np.float64]


class KernelController(NamedTuple):
    """The controller as the compiled kernels read it, field by field."""

    blockT: Array
    """``[[A, B_y], [C, D_y]]ᵀ``: the linear part's dense transposed block."""
    n_ctrl: int
    """Controller states."""
    n_meas: int
    """Measured plant signals the linear part reads (q, θ[, q̇, θ̇])."""
    b_tau: Array
    """Column of the applied torque in the controller derivative."""
    law_params: Array
    """Constants of the torque law (:mod:`flexjoint.control.laws` says which)."""
    tau_limit: float
    """Saturation, N·m."""
    n_feat: int
    """Features after the measurements (1 for ``sin q``, else 0)."""
    motor: Array
    """``[on, b, a·V_max, T_f]`` of a DC-motor drive after the limit (all 0 without one,
    :func:`flexjoint.sim.integrator.driven`)."""


class ContinuousGrid(NamedTuple):
    """The continuous kernel's grid: how many steps (their coefficients are in the
    split, the output samples are built after it, :mod:`flexjoint.sim.continuous`)."""

    n_steps: int
    bound: float
    """Divergence bound on |q|, |θ|, |q̇|, |θ̇|."""


class ContinuousTables(NamedTuple):
    """The continuous kernel's tables: plant and disturbance, and the reference's part,
    at the half steps (rows ``j``)."""

    plant: Array
    """``[mgL, I, J, K]`` of the true plant."""
    visc: Array
    """(2, 2) viscous gains of ε1, ε2 on (q̇, θ̇)."""
    coulomb: Array | None
    """Coulomb friction ``[c_link, c_motor, 1/w_link, 1/w_motor]``, ``None`` without any
    (:func:`coulomb_or_none`)."""
    dist: Array
    """(2, ·) time part of ε1, ε2."""
    ref: Array
    """Reference and its four derivatives, (·, 5)."""
    out_drive: Array
    """The reference's part of the controller outputs."""


class BatchGrid(NamedTuple):
    """The batch kernel's grid: its step, a record every ``every`` steps."""

    step: float
    n_steps: int
    every: int
    bound: float


class BatchTables(NamedTuple):
    """The batch kernel's tables: per-run plants and viscous gains, shared (or per-run)
    disturbance time tables, the shared reference and its part of the controller
    outputs at the half steps."""

    plants: Array
    visc: Array
    coulomb: Array
    """(N, 4) Coulomb friction per run, as :attr:`ContinuousTables.coulomb`."""
    dist: Array
    ref: Array
    out_drive: Array


TABLE_CACHE_BYTES = 64 * 2**20
"""Most memory the grid and disturbance tables kept between runs may take, bytes."""
_TABLES: OrderedDict[tuple[object, ...], Array] = OrderedDict()
_TABLES_LOCK = threading.Lock()


def cached_table(key: tuple[object, ...], make: Callable[[], Array]) -> Array:
    """``make()`` as a read-only array, kept for later runs under ``key``.

    The time grids and the disturbances' time tables depend on what ``key`` names
    only (the grid, the disturbances); a user's loop over plants and every run
    after the first read them from here. Least recently used tables go first
    beyond :data:`TABLE_CACHE_BYTES`; a key that cannot be hashed is tabulated
    each time.
    """
    try:
        with _TABLES_LOCK:
            found = _TABLES.get(key)
            if found is not None:
                _TABLES.move_to_end(key)
                return found
    except TypeError:
        return make()
    value = _read_only(make())
    if value.nbytes <= TABLE_CACHE_BYTES:
        with _TABLES_LOCK:
            _TABLES[key] = value
            total = sum(array.nbytes for array in _TABLES.values())
            while total > TABLE_CACHE_BYTES:
                total -= _TABLES.popitem(last=False)[1].nbytes
    return value


def _read_only(table: Array) -> Array:
    """``table`` contiguous and read-only, as every kept table is: the kernels are
    compiled for read-only tables, and a writeable one would compile them again."""
    out = np.ascontiguousarray(table)
    out.setflags(write=False)
    return out


def disturbance_table(disturbances: Disturbances, key: tuple[object, ...], times: Array) -> Array:
    """The time parts of ``disturbances`` at ``times`` (``key`` names the grid), shape
    ``(2, len(times))``; read from :func:`cached_table` when they are made of the
    package's own terms (a user-defined term may change between runs)."""
    if not disturbances.built_in:
        return _read_only(disturbances.time_signals(times))
    return cached_table(
        ("disturbances", disturbances, *key), lambda: disturbances.time_signals(times)
    )


class ReferenceTable(NamedTuple):
    """The reference on a grid, as the kernels read it (:func:`reference_table`)."""

    samples: Array
    """q_d and its four derivatives, (rows, 5)."""
    drive: Array
    """The reference's part of the controller's outputs, (rows, p)."""
    zero_signals: tuple[int, ...]
    """The columns of ``samples`` that are zero at every row (a set point's
    derivatives): the kernels skip their weights."""


_SERIALS: weakref.WeakKeyDictionary[Controller, int] = weakref.WeakKeyDictionary()
_NEXT_SERIAL = itertools.count()


def _serial(controller: Controller) -> int | None:
    """A number never given to another controller object (so a table cached for a
    controller that is gone is never read for a new one at its address), or None
    if ``controller`` cannot be a weak key."""
    try:
        with _TABLES_LOCK:
            if controller not in _SERIALS:
                _SERIALS[controller] = next(_NEXT_SERIAL)
            return _SERIALS[controller]
    except TypeError:
        return None


def frozen_value(value: object) -> bool:
    """Whether ``value`` is a frozen dataclass: equal values then give equal signals,
    so what is computed from it may be kept between runs."""
    params = getattr(type(value), "__dataclass_params__", None)
    return params is not None and bool(params.frozen)


def reference_table(
    controller: Controller, reference: Reference, key: tuple[object, ...], times: Array
) -> ReferenceTable:
    """The reference at ``times`` (rows: samples, 5 columns), its part of
    ``controller``'s outputs there and which of its signals are zero throughout.

    They depend on the design, the reference and the grid only (``key`` names
    the grid), so repeated runs (a user's loop over plants, a study's chunks)
    read them from :func:`cached_table` (read-only, within its budget) when the
    reference is a frozen dataclass, as the package's are; any other reference may
    change between runs and is tabulated each time.
    """
    if not frozen_value(reference):
        signals = reference.evaluate(times)
        silent = tuple(map(int, _zero_columns(signals.T)))
        return ReferenceTable(
            _read_only(signals.T), _read_only(controller.output_drive(signals)), silent
        )
    signals_key = (reference, *key)
    samples = cached_table(("reference", *signals_key), lambda: reference.evaluate(times).T)
    zero = cached_table(  # kept as floats, like every cached table
        ("zero signals", *signals_key),
        lambda: _zero_columns(samples).astype(np.float64),
    )
    serial = _serial(controller)
    if serial is None:
        drive = controller.output_drive(samples.T)
    else:
        drive = cached_table(
            ("drive", serial, *signals_key), lambda: controller.output_drive(samples.T)
        )
    return ReferenceTable(samples, drive, tuple(map(int, zero)))


def _zero_columns(samples: Array) -> NDArray[np.intp]:
    """The columns of ``samples`` (rows × signals) that are zero at every row."""
    return np.flatnonzero(~np.any(samples, axis=0))


def kernel_controller(
    controller: Controller, torque_limit: float, motor: DCMotor | None = None
) -> KernelController:
    """:class:`KernelController` of ``controller`` under ``torque_limit`` (N·m), driving
    the plant through ``motor`` if one is given."""
    return KernelController(
        controller.block_transposed,
        controller.state_size,
        controller.n_meas,
        controller.b_tau,
        controller.law_params,
        float(torque_limit),
        controller.n_features,
        motor_vector(motor),
    )


def motor_vector(motor: DCMotor | None) -> Array:
    """The kernels' ``[on, b, a·V_max, T_f]`` of a DC-motor drive (zeros for ``None``;
    ``T_f`` the digital drive's velocity filter, s)."""
    if motor is None:
        return np.zeros(4)
    return np.array([1.0, *motor.drive_vector(), motor.velocity_filter])


def coulomb_or_none(disturbances: Disturbances) -> Array | None:
    """The single-run kernels' Coulomb friction: ``disturbances.coulomb_vector()``, or
    ``None`` without Coulomb terms, which compiles the kernel without friction code
    (:func:`~flexjoint.sim.integrator.with_coulomb`; the samples are the same either way)."""
    coulomb = disturbances.coulomb_vector()
    return coulomb if coulomb[2:].any() else None


def closed_loop_start(
    initial: InitialState, reference: Reference, controller: Controller
) -> NDArray[np.float64]:
    """Plant state at t = 0 followed by the controller's initial state."""
    plant0 = initial.as_array()
    reference0 = reference_start(reference)
    return np.concatenate([plant0, controller.initial_state(plant0[0], plant0[1], reference0)])


def reference_start(reference: Reference) -> NDArray[np.float64]:
    """q_d and its four derivatives at t = 0, kept for a frozen dataclass (equal values
    give equal signals; a filtered sinusoid's one-time evaluation costs 0.2 ms), and
    evaluated each time for any other reference, which may change between runs."""
    if frozen_value(reference):
        try:
            return _frozen_start(reference)
        except TypeError:  # a field that cannot be hashed
            pass
    return reference.evaluate(0.0)[:, 0]


@functools.lru_cache(maxsize=64)
def _frozen_start(reference: Reference) -> NDArray[np.float64]:
    start = reference.evaluate(0.0)[:, 0].copy()
    start.setflags(write=False)
    return start


def signal_frequency(
    plant: PlantParameters, disturbances: Disturbances, reference: Reference
) -> float:
    """The fastest the plant and the signals move, rad/s: the spring's frequency, the
    disturbances', the reference's and Coulomb friction's rate (the automatic step's
    scale)."""
    return max(
        plant_rate(plant, disturbances), disturbances.max_frequency(), reference.rate
    )


def plant_rate(plant: PlantParameters, disturbances: Disturbances) -> float:
    """The plant's fastest rate, 1/s: its spring's frequency or its Coulomb friction's
    slope over the inertia (:meth:`~flexjoint.model.disturbance.Disturbances.friction_rate`)."""
    return max(plant.spring_frequency, disturbances.friction_rate(plant.J, plant.I))


def warn_unresolved(disturbances: Disturbances, reference: Reference, step: float) -> None:
    """Warn if a disturbance sinusoid or the reference is faster than the plant's
    integration ``step`` (s) resolves (ω·h > 1: the step no longer follows it, above π it
    aliases)."""
    signals = (
        ("a disturbance", disturbances.max_frequency()),
        ("the reference", float(getattr(reference, "frequency", 0.0))),
    )
    for what, omega in signals:
        if omega * step > 1.0:
            warnings.warn(
                f"{what} at {omega:g} rad/s is faster than the {step:.3g} s integration "
                f"step resolves (omega*h = {omega * step:.3g} > 1); set a smaller [solver] step",
                FlexjointWarning,
                stacklevel=4,
            )


def divergence_message(status: int, failure_time: float, bound: float) -> str:
    """Why and when a run was stopped, for a kernel status other than OK."""
    why = (
        "a state became non-finite"
        if status == STATUS_NONFINITE
        else f"|q|, |theta|, |q_dot| or |theta_dot| exceeded {bound:g}"
    )
    return f"diverged before t = {failure_time:.6g} s: {why}"


def estimate_series(controller: Controller, outputs: Array) -> Array:
    """The disturbance-estimate output (δ̃ for EID), NaN if the controller has none: a
    view of ``outputs``, as the result's other series are of theirs."""
    if controller.estimate_output is None:
        return np.full(outputs.shape[0], np.nan)
    return outputs[:, controller.linear.outputs.index(controller.estimate_output)]


def fastest_plant_rate(
    plants: Sequence[PlantParameters], disturbances: Disturbances | Sequence[Disturbances]
) -> float:
    """The largest :func:`plant_rate` over a batch's runs, 1/s (its common step's scale)."""
    each = [disturbances] * len(plants) if isinstance(disturbances, Disturbances) else disturbances
    return max(plant_rate(p, d) for p, d in zip(plants, each, strict=True))


def plant_tables(
    plants: Sequence[PlantParameters],
    disturbances: Disturbances | Sequence[Disturbances],
    times: Array,
) -> tuple[Array, Array, Array, Array]:
    """Per-run plant rows ``[mgL, I, J, K]``, viscous matrices and Coulomb vectors, and
    the disturbances' time tables at ``times`` (one shared row when all runs have the
    same)."""
    if isinstance(disturbances, Disturbances):  # one viscous matrix, repeated per run
        each = [disturbances]
        viscous = np.repeat(disturbances.velocity_matrix()[np.newaxis], len(plants), axis=0)
        coulomb = np.repeat(disturbances.coulomb_vector()[np.newaxis], len(plants), axis=0)
    else:
        each = list(disturbances)
        viscous = np.array([d.velocity_matrix() for d in each])
        coulomb = np.array([d.coulomb_vector() for d in each])
    return (
        np.array([[p.mgL, p.I, p.J, p.K] for p in plants]),
        viscous,
        coulomb,
        np.ascontiguousarray(np.stack([d.time_signals(times) for d in each])),
    )


def batch_result(
    records: tuple[Array, Array, Array, NDArray[np.int64], NDArray[np.int64]],
    dt: float,
    q_ref: Array,
    duration: float,
    bound: float,
) -> BatchResult:
    """A kernel's ``(Q, TH, TAU, status, n_valid)`` trimmed to ``duration``, with the
    divergence messages (records every ``dt`` s)."""
    Q, TH, TAU, status, valid = records
    t = np.arange(Q.shape[1], dtype=np.float64) * dt
    keep = int(np.searchsorted(t, duration * (1 + 1e-12), side="right"))
    valid = np.minimum(valid, keep)
    messages = tuple(
        "" if code == STATUS_OK else divergence_message(int(code), float(n * dt), bound)
        for code, n in zip(status, valid, strict=True)
    )
    return BatchResult(
        t=t[:keep],
        q=Q[:, :keep],
        theta=TH[:, :keep],
        tau=TAU[:, :keep],
        q_ref=np.ascontiguousarray(q_ref[:keep]),
        status=status,
        n_valid=valid,
        messages=messages,
    )


@contextlib.contextmanager
def kernel_threads(threads: int | None) -> Iterator[None]:
    """Run the compiled kernels on ``threads`` threads (clamped to numba's), then restore."""
    previous = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    try:
        yield
    finally:
        numba.set_num_threads(previous)
