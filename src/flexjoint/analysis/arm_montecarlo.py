"""Monte Carlo studies of arm scenarios: many true arms drawn from the ``[uncertainty]``
box, run on the batch engine, measured per joint.

A scenario with ``[controller] sample_time`` runs every arm through its digital
loop on its encoders (one realisation for all runs, as a single link's digital
batch), one run after the other in the compiled sampled-data loop.

Draws come from the scenario's :class:`~flexjoint.model.uncertainty.ArmBox`
(``scenario.arm_box``), as a single link's from its ``UncertaintySet``: the designs of
:mod:`flexjoint.model.uncertainty`, every box key drawn independently for every link
or joint, ``p̂ = (1 + u) p`` with ``u`` uniform in ``[−fraction, fraction]``.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from .._validation import positive_int
from .._version import __version__
from ..errors import DesignError, ParameterError
from ..model.arm import ArmParameters
from ..model.uncertainty import SamplingDesign
from ..scenario import Scenario
from ..sim.arm_dispatch import check_sensor_loop, run_arm_batch
from ..sim.result import BatchResult, Status
from .arm_compare import arm_controller
from .montecarlo import chunk_count, chunk_range

Array = NDArray[np.float64]

MAX_ARM_RUNS = 1_000_000
CHUNK = 200
"""Runs per batch: q, θ, τ of 200 two-link runs of 10 s at 1 ms are 96 MB."""
ARM_CHUNK = CHUNK
"""The command line's chunk of a continuous arm's study."""
DIGITAL_ARM_CHUNK = 100
"""The command line's chunk of a digital arm's study: q, θ, τ of 100 two-link runs of
20 s at 1 kHz are 96 MB, about 10 s of the compiled batch on two cores, so progress
and resumption stay fine-grained."""
DESIGNS = ("uniform", "lhs", "corners")
OUTLIERS = 10
"""Stable runs that miss the specification kept whole, for the figure."""
JOINT_METRICS = ("settling_time", "max_error_after", "peak_torque")
"""The per-joint columns of a study's table."""
MANIFEST_FORMAT = 1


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

    scenario: Scenario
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


@dataclass(frozen=True, eq=False)
class ArmPlan:
    """One arm study, in chunks: what :func:`~flexjoint.analysis.montecarlo.execute`
    stores, resumes and distributes, as it does a single link's
    :class:`~flexjoint.analysis.montecarlo.Study`.

    Parameters
    ----------
    scenario : Scenario
        Must hold an ``[uncertainty]`` box; its own true arm is not used.
    runs, seed : int
    design : str
        One of :data:`DESIGNS` (``corners``: exactly ``2^d`` runs).
    chunk_size : int
        Runs per chunk: the unit of work, storage and resumption.
    controller : str
        One of :func:`~flexjoint.analysis.arm_compare.arm_controller_names`.
    """

    scenario: Scenario
    runs: int
    seed: int = 0
    design: str = "lhs"
    chunk_size: int = CHUNK
    controller: str = "eid"

    def __post_init__(self) -> None:
        positive_int("runs", self.runs, MAX_ARM_RUNS)
        positive_int("chunk_size", self.chunk_size)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"seed must be an integer >= 0, got {self.seed!r}")
        if not self.scenario.arm_box:
            raise ParameterError(f"{self.scenario.name} has no [uncertainty] box to draw from")
        if self.design not in DESIGNS:
            raise ParameterError(
                f"design must be one of {', '.join(DESIGNS)} for an arm, got {self.design!r}"
            )
        d = len(self.scenario.arm_box.pairs)
        if self.design == "corners" and self.runs != 2**d:
            raise ParameterError(
                f"the corners design has 2^{d} = {2**d} runs (every key for every link or "
                f"joint at either end); pass runs = {2**d}"
            )
        if self.controller == "eid" and self.scenario.refusal is not None:
            raise DesignError(f"refused: {self.scenario.refusal}")
        check_sensor_loop(self.scenario)

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return chunk_count(self.runs, self.chunk_size)

    def chunk_runs(self, index: int) -> range:
        """Run indices of chunk ``index``."""
        return chunk_range(self.runs, self.chunk_size, index)

    def manifest(self) -> dict[str, object]:
        """What identifies the study; a results directory must match it to be resumed."""
        return {
            "format": MANIFEST_FORMAT, "flexjoint": __version__, "scenario": self.scenario.name,
            "scenario_sha256": hashlib.sha256(repr(self.scenario).encode()).hexdigest(),
            "runs": self.runs, "seed": self.seed, "design": self.design,
            "chunk_size": self.chunk_size, "controller": self.controller,
            "dimensions": list(self.scenario.arm_box.dimensions),
        }  # fmt: skip

    def columns(self) -> list[str]:
        """The columns of a chunk's table, in order (:class:`ArmStudy`)."""
        n = self.scenario.n
        return ["run", *self.manifest()["dimensions"], "status",  # type: ignore[misc]
                *(f"{m}_{j + 1}" for j in range(n) for m in JOINT_METRICS),
                "meets_specification"]  # fmt: skip

    envelope_keys = frozenset({"t", "count", "e_min", "e_max", "outliers"})
    """What a chunk's ``.npz`` holds (:meth:`run`)."""

    def run(self, index: int, threads: int | None = None,
            done: Callable[[], None] | None = None) -> tuple[pd.DataFrame, dict[str, Array]]:
        """Rows and envelope of chunk ``index``: a pure function of the plan and the index.

        The envelope holds ``t``, ``count`` (runs meeting the specification), ``e_min``
        and ``e_max`` (N, n) over them and ``outliers`` (k, N, n): up to
        :data:`OUTLIERS` stable runs that miss it."""
        scenario, box = self.scenario, self.scenario.arm_box
        runs = self.chunk_runs(index)
        draws = box.draw(SamplingDesign(self.design), self.runs, self.seed, runs.start,
                         runs.stop)  # fmt: skip
        dims = box.dimensions
        arms = [box.plant(scenario.arm, dict(zip(dims, row, strict=True))) for row in draws]
        batch = self._batch(arms, threads, done)
        metrics = [batch.all_metrics(scenario.metrics_after, scenario.settling_band, joint=j)
                   for j in range(scenario.n)]  # fmt: skip
        error = batch.q - batch.q_ref[None]
        rows: list[dict[str, object]] = []
        outliers: list[Array] = []
        meeting = np.zeros(len(arms), dtype=bool)
        for r, row in enumerate(draws):
            entry: dict[str, object] = {"run": runs.start + r}
            entry.update({name: float(u) for name, u in zip(dims, row, strict=True)})
            entry["status"] = batch.statuses[r].value
            meets = bool(batch.ok[r])
            for j in range(scenario.n):
                m = metrics[j][r]
                entry[f"settling_time_{j + 1}"] = m.settling_time
                entry[f"max_error_after_{j + 1}"] = m.max_error_after
                entry[f"peak_torque_{j + 1}"] = m.peak_torque
                meets = meets and scenario.specification.met(m.settling_time,
                                                             m.max_error_after, m.peak_torque)
            entry["meets_specification"] = meets
            meeting[r] = meets
            if batch.ok[r] and not meets and len(outliers) < OUTLIERS:
                outliers.append(error[r])
            rows.append(entry)
        empty = np.full(error.shape[1:], np.nan)
        envelope = {
            "t": batch.t, "count": np.array([int(meeting.sum())]),
            "e_min": error[meeting].min(axis=0) if meeting.any() else empty,
            "e_max": error[meeting].max(axis=0) if meeting.any() else empty,
            "outliers": np.array(outliers) if outliers else np.zeros((0, *error.shape[1:])),
        }  # fmt: skip
        return pd.DataFrame(rows, columns=self.columns()), envelope

    def _batch(self, arms: list[ArmParameters], threads: int | None,
               done: Callable[[], None] | None) -> BatchResult:
        law = arm_controller(self.controller, self.scenario)
        return run_arm_batch(self.scenario, arms, law, threads=threads, done=done)


def merge_envelopes(parts: list[dict[str, Array]]) -> dict[str, Array]:
    """The envelope of several chunks (:meth:`ArmPlan.run`), in chunk order."""
    out = {k: np.array(v, copy=True) for k, v in parts[0].items()}
    for part in parts[1:]:
        out["count"] = out["count"] + part["count"]
        out["e_min"] = np.fmin(out["e_min"], part["e_min"])
        out["e_max"] = np.fmax(out["e_max"], part["e_max"])
        out["outliers"] = np.concatenate([out["outliers"], part["outliers"]])[:OUTLIERS]
    return out


def arm_study(plan: ArmPlan, table: pd.DataFrame, envelope: dict[str, Array],
              seconds: float) -> ArmStudy:
    """The :class:`ArmStudy` of ``plan``'s stored or computed chunks."""
    bands = np.stack([envelope["e_min"], envelope["e_max"]]).transpose(2, 0, 1)
    return ArmStudy(plan.scenario, table.sort_values("run", ignore_index=True), seconds,
                    bands, envelope["t"], envelope["outliers"])  # fmt: skip


def run_arm_study(
    scenario: Scenario,
    runs: int,
    seed: int = 0,
    design: str = "lhs",
    threads: int | None = None,
    progress: Callable[[int], None] | None = None,
    controller: str = "eid",
) -> ArmStudy:
    """Run ``runs`` true arms drawn from ``scenario.arm_box`` in memory (the chunks of
    :class:`ArmPlan`); see the module docstring.

    ``controller`` names one of :func:`~flexjoint.analysis.arm_compare.arm_controller_names`
    (default the scenario's EID design, which must not be refused).
    """
    plan = ArmPlan(scenario, runs, seed, design, CHUNK, controller)
    start = time.perf_counter()
    tables, envelopes = [], []
    for index in range(plan.n_chunks):
        table, envelope = plan.run(index, threads)
        tables.append(table)
        envelopes.append(envelope)
        if progress is not None:
            progress(len(plan.chunk_runs(index)))
    seconds = time.perf_counter() - start
    return arm_study(plan, pd.concat(tables, ignore_index=True), merge_envelopes(envelopes),
                     seconds)  # fmt: skip
