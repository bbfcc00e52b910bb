"""Many true plants under one continuous controller design, in one compiled call.

:func:`simulate_batch` is the engine of the Monte Carlo study. Each run is the
single-run engine's RK4 on its own plant (same step, same scheme), recorded
at the RK4 nodes only; the design and the reference are shared.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np
from numpy.typing import NDArray

from ..analysis.metrics import Metrics, metrics_from_series
from ..control.base import Controller
from ..errors import DesignError, ParameterError
from ..model.disturbance import Disturbances
from ..model.params import PlantParameters
from .assembly import (
    divergence_message,
    initial_state,
    kernel_controller,
    require_scenario,
    scenario_controller,
)
from .batch_kernel import BATCH_KERNELS
from .budget import check_memory
from .kernel import STATUS_OK

if TYPE_CHECKING:
    from ..scenario import Scenario

Array = NDArray[np.float64]

RECORD_STEP = 5e-3
"""Default spacing of the recorded nodes, s (rounded to a whole number of RK4 steps)."""


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Node series of N runs (rows), as recorded by :func:`simulate_batch`.

    ``q``, ``theta`` (rad) and ``tau`` (N·m) are (N, n_t) at times ``t`` (s);
    a diverged run's row is valid up to ``n_valid[i]`` and its ``status`` is
    non-zero (``messages[i]`` says when and why).
    """

    t: Array
    q: Array
    theta: Array
    tau: Array
    q_ref: Array
    status: NDArray[np.int64]
    n_valid: NDArray[np.int64]
    messages: tuple[str, ...]

    @property
    def ok(self) -> NDArray[np.bool_]:
        """True for the runs that completed."""
        return np.asarray(self.status == STATUS_OK)

    def metrics(self, i: int, after: float = 5.0, band: float = 0.02) -> Metrics:
        """Metrics of run ``i`` over its valid samples (as :func:`compute_metrics`)."""
        n = int(self.n_valid[i])
        return metrics_from_series(
            self.t[:n], self.q[i, :n], self.theta[i, :n], self.tau[i, :n], self.q_ref[:n],
            after=after, band=band,
        )  # fmt: skip


def simulate_batch(
    scenario: Scenario,
    plants: Sequence[PlantParameters],
    disturbances: Sequence[Disturbances] | None = None,
    *,
    record_step: float = RECORD_STEP,
    threads: int | None = None,
) -> BatchResult:
    """Simulate ``scenario``'s controller on each of ``plants``.

    Parameters
    ----------
    scenario : Scenario
        Design (from its nominal model), reference, initial state, duration,
        solver and torque limit; its own true plant is not used.
    plants : sequence of PlantParameters
        The true plant of each run.
    disturbances : sequence of Disturbances, optional
        One per run; default ``scenario.disturbances`` for all.
    record_step : float
        Spacing of the recorded nodes, s (a whole number of RK4 steps, at least one).
    threads : int, optional
        Threads of the compiled kernel (default: numba's, one per core). The
        result does not depend on it.

    Raises
    ------
    DesignError
        For an EID design refused by its certificate (unless the scenario allows it).
    """
    require_scenario(scenario, "simulate_batch")
    if not plants:
        raise ParameterError("simulate_batch needs at least one plant")
    if disturbances is not None and len(disturbances) != len(plants):
        raise ParameterError(
            f"disturbances must be one per plant: {len(disturbances)} for {len(plants)}"
        )
    records = scenario.duration / max(record_step, 1e-300) + 1
    check_memory(
        3 * records * len(plants) + (len(plants) if disturbances else 1) * 2 * records,
        f"{len(plants)} runs of {scenario.duration:g} s recorded every {record_step:g} s",
        "duration or the number of runs",
    )
    controller, refusal = scenario_controller(scenario)
    if controller is None:
        raise DesignError(refusal)
    previous = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    try:
        if scenario.sampling is not None:
            return _run_sampled(scenario, plants, disturbances, record_step)
        return _run(scenario, controller, plants, disturbances, record_step)
    finally:
        numba.set_num_threads(previous)


def _tables(
    scenario: Scenario,
    plants: Sequence[PlantParameters],
    disturbances: Sequence[Disturbances] | None,
    times: Array,
) -> tuple[Array, Array, Array]:
    """Per-run plant rows and viscous matrices; disturbance time tables (shared: one row)."""
    each = [scenario.disturbances] if disturbances is None else list(disturbances)
    per_run = each * len(plants) if disturbances is None else each
    return (
        np.array([[p.mgL, p.I, p.J, p.K] for p in plants]),
        np.array([d.velocity_matrix() for d in per_run]),
        np.ascontiguousarray(np.stack([d.time_signals(times) for d in each])),
    )


def _run_sampled(
    scenario: Scenario,
    plants: Sequence[PlantParameters],
    disturbances: Sequence[Disturbances] | None,
    record_step: float,
) -> BatchResult:
    """The sampled-data engine on every plant (one sensor realisation for all)."""
    from .sampled import digital_controller, sampled_inputs, spring_frequency
    from .sampled_kernel import run_sampled_batch

    ctrl = digital_controller(scenario)
    inputs = sampled_inputs(scenario, ctrl, max(spring_frequency(p) for p in plants))
    every = max(1, round(record_step / ctrl.sample_time))
    Q, TH, TAU, status, valid = run_sampled_batch(
        inputs.x0,
        inputs.grid,
        _tables(scenario, plants, disturbances, inputs.half_times),
        inputs.sensor,
        inputs.lag,
        ctrl.kernel_arguments(),
        every,
    )
    dt = every * ctrl.sample_time
    return _result(scenario, Q, TH, TAU, status, valid, dt, ctrl.tables[2][::every, 0])


def _run(
    scenario: Scenario,
    controller: Controller,
    plants: Sequence[PlantParameters],
    disturbances: Sequence[Disturbances] | None,
    record_step: float,
) -> BatchResult:
    """The continuous engine's RK4 on every plant."""
    spring = max(math.sqrt(p.K / p.I + p.K / p.J) for p in plants)
    grid = scenario.solver.grid(
        scenario.output_step, max(controller.fastest_mode, spring), scenario.duration
    )
    half_times = grid.half_step_times()
    reference = scenario.reference.evaluate(half_times)
    tables = (
        *_tables(scenario, plants, disturbances, half_times),
        np.ascontiguousarray(reference.T),
        controller.state_drive(reference),
        controller.output_drive(reference),
    )
    parts = kernel_controller(controller, scenario.torque_limit)
    every = max(1, round(record_step / grid.step))
    x0 = initial_state(scenario, controller)
    X0 = np.ascontiguousarray(np.broadcast_to(x0, (len(plants), x0.size)))
    Q, TH, TAU, status, valid = BATCH_KERNELS[controller.law](
        X0, (grid.step, grid.n_steps, every, scenario.solver.state_bound), tables, parts
    )
    return _result(
        scenario, Q, TH, TAU, status, valid, every * grid.step, reference[0, :: 2 * every]
    )


def _result(
    scenario: Scenario,
    Q: Array,
    TH: Array,
    TAU: Array,
    status: NDArray[np.int64],
    valid: NDArray[np.int64],
    dt: float,
    q_ref: Array,
) -> BatchResult:
    """Records trimmed to the duration, with the divergence messages."""
    t = np.arange(Q.shape[1], dtype=np.float64) * dt
    keep = int(np.searchsorted(t, scenario.duration * (1 + 1e-12), side="right"))
    valid = np.minimum(valid, keep)
    bound = scenario.solver.state_bound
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


def single_run_scenario(
    scenario: Scenario, plant: PlantParameters, disturbances: Disturbances | None = None
) -> Scenario:
    """``scenario`` with true plant ``plant`` (and ``disturbances``), for the single-run engine.

    The same run as row ``i`` of :func:`simulate_batch` given ``plants[i]``.
    """
    import dataclasses

    from ..model.params import Perturbation, PerturbationMode

    nominal = scenario.nominal
    deltas = {k: getattr(plant, k) - getattr(nominal, k) for k in ("m", "L", "I", "J", "K")}
    return dataclasses.replace(
        scenario,
        perturbation=Perturbation(PerturbationMode.ABSOLUTE, **deltas),
        disturbances=scenario.disturbances if disturbances is None else disturbances,
    )
