"""Monte Carlo studies of arm scenarios: many true arms drawn from the ``[uncertainty]``
box, run on the batch engine, measured per joint.

A scenario with ``[controller] sample_time`` runs every arm through its digital
loop on its encoders (one realisation for all runs, as a single link's digital
batch), one run after the other in the compiled sampled-data loop.

Draws follow :mod:`flexjoint.model.uncertainty`: ``uniform`` gives run ``i``
``SeedSequence(seed, spawn_key=(i,))``; ``lhs`` is one Latin hypercube of all
runs from ``SeedSequence(seed)``; ``corners`` is every corner of the box
(``2^d`` runs for ``d`` drawn quantities). Every box key is drawn independently for
every link (``mass``, ``length``, ``com``, ``inertia``) or joint
(``stiffness``, ``rotor_inertia``): ``p̂ = (1 + u) p`` with ``u`` uniform in
``[−fraction, fraction]``, around the nominal arm.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from .._validation import positive_int
from ..arm_scenario import ArmScenario
from ..errors import DesignError, ParameterError
from ..model.arm import JOINT_FIELDS, ArmParameters, ArmPerturbation
from ..model.uncertainty import SamplingDesign, unit_cube
from ..sim.arm import simulate_arm_batch
from ..sim.arm_digital_build import arm_digital_controller
from ..sim.arm_dispatch import check_sensor_loop
from ..sim.arm_sampled import simulate_arm_sampled_batch
from ..sim.result import Status
from .arm_compare import arm_controller

MAX_ARM_RUNS = 1_000_000
CHUNK = 200
"""Runs per batch: q, θ, τ of 200 two-link runs of 10 s at 1 ms are 96 MB."""
DESIGNS = ("uniform", "lhs", "corners")
OUTLIERS = 10
"""Stable runs that miss the specification kept whole, for the figure."""


def box_dimensions(scenario: ArmScenario) -> list[tuple[str, int]]:
    """``(key, link or joint index)`` of every drawn quantity, in column order."""
    return [(key, i) for key in scenario.uncertainty for i in range(scenario.n)]


def draw_unit(runs: int, dimensions: int, seed: int, design: str) -> NDArray[np.float64]:
    """Points of the unit cube, one row per run (module docstring):
    :func:`~flexjoint.model.uncertainty.unit_cube` of ``design``."""
    if design not in DESIGNS:
        raise ParameterError(
            f"design must be one of {', '.join(DESIGNS)} for an arm, got {design!r}"
        )
    return unit_cube(SamplingDesign(design), dimensions, runs, seed)


def drawn_arm(
    scenario: ArmScenario, fractions: dict[tuple[str, int], float]
) -> ArmParameters:
    """The true arm with relative changes ``fractions[(key, index)]`` on the nominal one."""
    n = scenario.n
    links = tuple({k: u for (k, i), u in fractions.items() if i == j and k not in JOINT_FIELDS}
                  for j in range(n))
    joints = tuple({k: u for (k, i), u in fractions.items() if i == j and k in JOINT_FIELDS}
                   for j in range(n))
    return ArmPerturbation(links=links, joints=joints).apply(scenario.nominal)


@dataclass(frozen=True, eq=False)
class ArmStudy:
    """Per run: the draw, per-joint metrics, status and whether it met the specification.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per run: ``run``, the drawn fractions (``mass_1``, ``stiffness_2``, …),
        ``status``, per joint ``settling_time_j``, ``max_error_after_j``, ``peak_torque_j``
        and ``meets_specification``.
    seconds : float
        Wall time of the runs and their metrics.
    envelope : ndarray, shape (n, 2, N)
        Per joint the minimum and maximum error ``q − q_d`` over the runs that meet
        the specification, rad.
    outliers : ndarray, shape (k, N, n)
        The errors of up to :data:`OUTLIERS` stable runs that miss it, rad.
    t : ndarray, shape (N,)
    """

    scenario: ArmScenario
    table: pd.DataFrame
    seconds: float
    envelope: NDArray[np.float64]
    t: NDArray[np.float64]
    outliers: NDArray[np.float64]

    @property
    def runs(self) -> int:
        """Number of runs."""
        return len(self.table)

    @property
    def fraction_stable(self) -> float:
        """Share of runs that completed."""
        return float((self.table["status"] == Status.OK.value).mean())

    @property
    def fraction_meeting_spec(self) -> float:
        """Share of runs whose every joint met the scenario's specification."""
        return float(self.table["meets_specification"].mean())

    @property
    def runs_per_second(self) -> float:
        """Throughput of the batch engine with the metrics, runs/s."""
        return self.runs / self.seconds if self.seconds > 0 else float("nan")


def run_arm_study(
    scenario: ArmScenario,
    runs: int,
    seed: int = 0,
    design: str = "lhs",
    threads: int | None = None,
    progress: Callable[[int], None] | None = None,
    controller: str = "eid",
) -> ArmStudy:
    """Run ``runs`` true arms drawn from ``scenario.uncertainty``; see the module docstring.

    ``controller`` names one of :data:`~flexjoint.analysis.arm_compare.ARM_CONTROLLERS`
    (default the scenario's EID design, which must not be refused).
    """
    runs = positive_int("runs", runs, MAX_ARM_RUNS)
    if not scenario.uncertainty:
        raise ParameterError(f"{scenario.name} has no [uncertainty] box to draw from")
    if controller == "eid" and scenario.refusal is not None:
        raise DesignError(f"refused: {scenario.refusal}")
    check_sensor_loop(scenario)
    dims = box_dimensions(scenario)
    if design == "corners" and runs != 2 ** len(dims):
        raise ParameterError(
            f"the corners design has 2^{len(dims)} = {2 ** len(dims)} runs (every key for every "
            f"link or joint at either end); pass runs = {2 ** len(dims)}"
        )
    unit = draw_unit(runs, len(dims), seed, design)
    width = np.array([scenario.uncertainty[key] for key, _ in dims])
    draws = -width + 2.0 * width * unit
    law = arm_controller(controller, scenario)
    digital = None if scenario.sample_time is None else arm_digital_controller(
        scenario, scenario.sample_time, computation_delay=scenario.computation_delay,
        controller=law,
    )  # fmt: skip
    spec = scenario.specification
    rows: list[dict[str, object]] = []
    lows: list[NDArray[np.float64]] = []
    highs: list[NDArray[np.float64]] = []
    outliers: list[NDArray[np.float64]] = []
    t = np.zeros(0)
    start = time.perf_counter()
    for first in range(0, runs, CHUNK):
        chunk = draws[first : first + CHUNK]
        arms = [drawn_arm(scenario, dict(zip(dims, row, strict=True))) for row in chunk]
        if digital is not None:
            batch = simulate_arm_sampled_batch(
                arms, digital, scenario.disturbances, scenario.initial_state,
                scenario.duration, bound=scenario.state_bound, sensor=scenario.sensor,
                done=None if progress is None else lambda: progress(1),
            )  # fmt: skip
        else:
            batch = simulate_arm_batch(
                arms, law, scenario.references, scenario.disturbances,
                scenario.initial_state, scenario.duration, scenario.output_step,
                step=scenario.step, torque_limit=scenario.torque_limit,
                bound=scenario.state_bound, threads=threads,
            )  # fmt: skip
        t = batch.t
        metrics = [batch.metrics(j, scenario.metrics_after, scenario.settling_band)
                   for j in range(scenario.n)]
        ok = batch.ok
        error = batch.q - batch.reference[:, 0, :].T[None]
        meeting = np.zeros(len(chunk), dtype=bool)
        for r, row in enumerate(chunk):
            entry: dict[str, object] = {"run": first + r}
            entry.update({f"{key}_{i + 1}": float(u) for (key, i), u in zip(dims, row,
                                                                             strict=True)})
            entry["status"] = batch.status[r].value
            meets = bool(ok[r])
            for j in range(scenario.n):
                m = metrics[j][r]
                entry[f"settling_time_{j + 1}"] = m.settling_time
                entry[f"max_error_after_{j + 1}"] = m.max_error_after
                entry[f"peak_torque_{j + 1}"] = m.peak_torque
                meets = meets and spec.met(m.settling_time, m.max_error_after, m.peak_torque)
            entry["meets_specification"] = meets
            meeting[r] = meets
            if ok[r] and not meets and len(outliers) < OUTLIERS:
                outliers.append(error[r])
            rows.append(entry)
        if meeting.any():
            lows.append(error[meeting].min(axis=0))
            highs.append(error[meeting].max(axis=0))
        if progress is not None and digital is None:
            progress(len(chunk))
    seconds = time.perf_counter() - start
    if lows:
        envelope = np.stack([np.min(lows, axis=0), np.max(highs, axis=0)]).transpose(2, 0, 1)
    else:
        envelope = np.full((scenario.n, 2, t.size), np.nan)
    kept = np.array(outliers) if outliers else np.zeros((0, t.size, scenario.n))
    return ArmStudy(scenario, pd.DataFrame(rows), seconds, envelope, t, kept)
