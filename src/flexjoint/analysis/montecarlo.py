"""Monte Carlo robustness studies: many plants from the scenario's uncertainty box.

A study is (scenario, runs, seed, design, chunk size). Runs are computed in
chunks by the batch engine (:func:`~flexjoint.sim.dispatch.simulate_batch`); each
chunk is a pure function of the study and its index, so the result does not
depend on the order, the executor (local threads or a Dask cluster) or on
interruptions. Chunks are written atomically (temporary file, then rename),
which makes ``resume`` recompute only the missing ones.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
import pandas as pd

from .._blas import with_one_blas_thread
from .._io import parse_json, quote, read_text
from .._validation import positive_int
from .._version import __version__
from ..control.registry import settings_for
from ..errors import DesignError, ParameterError, ScenarioError
from ..model.uncertainty import PLANT_KEYS, ArmBox, SamplingDesign, UncertaintySet
from ..sim.assembly import NO_ESTIMATE, without_estimate
from ..sim.dispatch import simulate_batch
from ..sim.result import BatchResult
from .metrics import METRIC_UNITS

if TYPE_CHECKING:
    from ..scenario import Scenario

MANIFEST = "study.json"
MAX_CHUNKS = 100_000
"""Most chunks a study may have (one directory holds two files per chunk)."""
CHUNK_DIR = "chunks"
FORMAT = 1
STABLE_BAND = 0.1
"""A completed run counts as stable if |e| stays within this (rad) over its last second."""
METRIC_COLUMNS = (
    "settling_time",
    "overshoot",
    "steady_state_error",
    "max_error_after",
    "iae",
    "peak_torque",
    "rms_torque",
    "peak_deflection",
)


CHUNK = 500
"""Runs per chunk of a single link's study."""
ARM_CHUNK = 200
"""Runs per chunk of a continuous arm's study: q, θ, τ of 200 two-link runs of 10 s at
1 ms are 96 MB."""
DIGITAL_ARM_CHUNK = 100
"""Runs per chunk of a digital arm's study: q, θ, τ of 100 two-link runs of 20 s at
1 kHz are 96 MB, about 10 s of the compiled batch on two cores, so progress and
resumption stay fine-grained."""


def default_chunk(scenario: Scenario) -> int:
    """:data:`CHUNK`, :data:`ARM_CHUNK` or :data:`DIGITAL_ARM_CHUNK`."""
    if not scenario.is_arm:
        return CHUNK
    return ARM_CHUNK if scenario.sample_time is None else DIGITAL_ARM_CHUNK


def chunk_count(runs: int, size: int) -> int:
    """Chunks of ``size`` runs that hold ``runs`` runs."""
    return -(-runs // size)


def chunk_range(runs: int, size: int, index: int) -> range:
    """Run indices of chunk ``index`` of ``runs`` runs in chunks of ``size``."""
    first = index * size
    return range(first, min(runs, first + size))


@dataclass(frozen=True)
class Study:
    """One Monte Carlo study of ``scenario`` over ``scenario.uncertainty``: a single
    link's :class:`~flexjoint.model.uncertainty.UncertaintySet` or an arm's
    :class:`~flexjoint.model.uncertainty.ArmBox`.

    Parameters
    ----------
    scenario : Scenario
        Must hold an ``[uncertainty]`` box; its own true plant is not used.
    runs : int
        Number of runs (≥ 1; exactly 2^d for the ``corners`` design).
    seed : int
        Seed of the draws (≥ 0).
    design : SamplingDesign
    chunk_size : int
        Runs per chunk (≥ 1): the unit of work, of storage and of resumption.
    controller : str, optional
        Run this registered controller instead of the scenario's own (its settings
        where the scenario holds them, else the entry's defaults), or
        ``"eid-no-estimate"``, the scenario's EID without its estimate
        (:func:`~flexjoint.sim.assembly.without_estimate`; an arm's
        :func:`~flexjoint.sim.arm_dispatch.arm_controller`).
    """

    scenario: Scenario
    runs: int
    seed: int = 0
    design: SamplingDesign = SamplingDesign.LHS
    chunk_size: int = 500
    controller: str | None = None

    def __post_init__(self) -> None:
        box = self.scenario.uncertainty
        if box is None or box.is_empty:
            raise ScenarioError(
                f"scenario {self.scenario.name!r} has no [uncertainty] box to draw plants from"
            )
        positive_int("runs", self.runs)
        positive_int("chunk_size", self.chunk_size)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"seed must be an integer >= 0, got {self.seed!r}")
        if not isinstance(self.design, SamplingDesign):
            allowed = ", ".join(d.value for d in SamplingDesign)
            raise ParameterError(f"design must be one of {allowed}, got {self.design!r}")
        if self.design is SamplingDesign.CORNERS and self.runs != self.box.corner_count():
            raise ParameterError(
                f"the corners design has 2^{len(self.box.dimensions)} = "
                f"{self.box.corner_count()} runs; pass runs = {self.box.corner_count()}"
            )
        if self.scenario.is_arm:
            from ..sim.arm_dispatch import arm_controller, check_sensor_loop

            if self.controller in (None, "eid") and self.scenario.refusal is not None:
                raise DesignError(f"refused: {self.scenario.refusal}")
            check_sensor_loop(self.scenario)
            arm_controller(self.controller or "eid", self.scenario)  # its refusal, up front
        elif self.controller == NO_ESTIMATE:
            without_estimate(self.scenario)  # its refusal, up front
        self.variant  # noqa: B018 - an unknown controller fails here, before any run

    @property
    def box(self) -> UncertaintySet | ArmBox:
        """The box the runs are drawn from."""
        box = self.scenario.uncertainty
        assert box is not None
        return box

    @cached_property
    def variant(self) -> Scenario:
        """The scenario with :attr:`controller` (a single link's), or as it is."""
        if self.controller in (None, NO_ESTIMATE) or self.scenario.is_arm:
            return self.scenario
        return dataclasses.replace(
            self.scenario, controller=settings_for(self.controller, self.scenario.controller)
        )

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return chunk_count(self.runs, self.chunk_size)

    def chunk_runs(self, index: int) -> range:
        """Run indices of chunk ``index``."""
        return chunk_range(self.runs, self.chunk_size, index)

    envelope_keys = frozenset({"t", "count", "q_min", "q_max", "e_min", "e_max"})
    """What a chunk's ``.npz`` holds (:func:`run_chunk`)."""

    def columns(self) -> list[str]:
        """The columns of a chunk's table (:func:`expected_columns`)."""
        return expected_columns(self)

    def run(self, index: int, threads: int | None = None) -> tuple[pd.DataFrame, dict]:
        """:func:`run_chunk` of this study."""
        return run_chunk(self, index, threads)

    def manifest(self) -> dict[str, object]:
        """What identifies the study; a results directory must match it to be resumed."""
        out: dict[str, object] = {
            "format": FORMAT,
            "flexjoint": __version__,
            "scenario": self.scenario.name,
            "scenario_sha256": hashlib.sha256(repr(self.scenario).encode()).hexdigest(),
            "runs": self.runs,
            "seed": self.seed,
            "design": self.design.value,
            "chunk_size": self.chunk_size,
            "dimensions": list(self.box.dimensions),
        }
        if self.controller is not None:
            out["controller"] = self.controller
        return out


def joint_column(name: str, joint: int, scenario: Scenario) -> str:
    """A per-run column of ``joint`` (0-based): ``name`` for a single link, ``name_j``
    (1-based) for an arm's joint."""
    return f"{name}_{joint + 1}" if scenario.is_arm else name


def metric_names(scenario: Scenario) -> list[str]:
    """The metric columns of a study's table: :data:`METRIC_COLUMNS`, per joint on an arm."""
    return [joint_column(name, j, scenario) for j in range(scenario.n) for name in METRIC_COLUMNS]


@with_one_blas_thread
def run_chunk(study: Study, index: int, threads: int | None = None) -> tuple[pd.DataFrame, dict]:
    """Rows and envelope of chunk ``index``: a pure function of the study and the index.

    Returns a DataFrame (one row per run: ``run``, the drawn values, a single link's
    five plant parameters, metrics (per joint on an arm), ``stable``, ``meets_spec``,
    ``status``, ``message``) and the chunk's envelopes of q and e on the node grid
    (a joint axis last on an arm).
    """
    runs = study.chunk_runs(index)
    box, scenario = study.box, study.variant
    values = box.draw(study.design, study.runs, study.seed, runs.start, runs.stop)
    rows = [dict(zip(box.dimensions, v, strict=True)) for v in values.tolist()]
    if isinstance(box, ArmBox):
        from ..sim.arm_dispatch import arm_controller, run_arm_batch

        arms = [box.plant(scenario.arm, row) for row in rows]
        law = arm_controller(study.controller or "eid", scenario)
        batch = run_arm_batch(scenario, arms, law, threads=threads)
        return _table(study, runs, values, [], batch), _envelope(batch)
    plants = [box.plant(scenario.nominal, row) for row in rows]
    disturbances = None
    if any(k.startswith("disturbance_") for k in box.dimensions):
        disturbances = [box.disturbances(scenario.joint_disturbances[0], row) for row in rows]
    own = without_estimate(scenario) if study.controller == NO_ESTIMATE else None
    batch = simulate_batch(scenario, plants, disturbances, threads=threads, controller=own)
    return _table(study, runs, values, plants, batch), _envelope(batch)


def _table(
    study: Study, runs: range, values: np.ndarray, plants: list, batch: BatchResult
) -> pd.DataFrame:
    scenario = study.scenario
    data: dict[str, object] = {"run": np.arange(runs.start, runs.stop, dtype=np.int64)}
    for k, name in enumerate(study.box.dimensions):
        data[f"drawn_{name}"] = values[:, k]
    for name in () if scenario.is_arm else PLANT_KEYS:  # an arm's draws are its changes
        data[name] = np.array([getattr(p, name) for p in plants])
    ok = batch.ok
    tail = batch.t >= batch.t[-1] - 1.0
    stable, met = ok.copy(), ok.copy()
    spec = scenario.specification
    for j in range(scenario.n):
        metrics = batch.metric_columns(
            after=scenario.metrics_after, band=scenario.settling_band,
            joint=j if scenario.is_arm else None,
        )  # fmt: skip
        for name in METRIC_COLUMNS:
            data[joint_column(name, j, scenario)] = metrics[name]
        q, q_ref = (batch.q[..., j], batch.q_ref[..., j]) if scenario.is_arm else (
            batch.q, batch.q_ref)  # fmt: skip
        final_error = np.max(np.abs(q[:, tail] - q_ref[tail]), axis=1)
        stable &= final_error <= STABLE_BAND
        met &= spec.met_by(
            metrics["settling_time"], metrics["max_error_after"], metrics["peak_torque"]
        )
    data["stable"] = stable
    data["meets_spec"] = stable & met
    data["status"] = np.where(ok, "ok", "diverged")
    data["message"] = list(batch.messages)
    return pd.DataFrame(data)


def _envelope(batch: BatchResult) -> dict[str, np.ndarray]:
    """Elementwise min/max of q and e over the chunk's completed runs (per joint on an
    arm)."""
    q = batch.q[batch.ok]
    e = q - batch.q_ref
    empty = np.full(batch.q.shape[1:], np.nan)
    return {
        "t": batch.t,
        "count": np.array([q.shape[0]]),
        "q_min": q.min(axis=0) if q.size else empty,
        "q_max": q.max(axis=0) if q.size else empty,
        "e_min": e.min(axis=0) if e.size else empty,
        "e_max": e.max(axis=0) if e.size else empty,
    }


def run_study(study: Study, threads: int | None = None) -> tuple[pd.DataFrame, dict]:
    """Every chunk of ``study`` in memory, in order: the table of all runs and the
    merged envelope (:meth:`StudyDirectory.envelope`'s), nothing written."""
    tables: list[pd.DataFrame] = []
    envelope: dict[str, np.ndarray] = {}
    for index in range(study.n_chunks):
        table, part = study.run(index, threads)
        tables.append(table)
        envelope = merge_envelope(envelope, part)
    return pd.concat(tables, ignore_index=True), envelope


def merge_envelope(into: dict[str, np.ndarray], part: dict[str, np.ndarray]) -> dict:
    """``into`` with chunk envelope ``part`` merged (counts added, min/max elementwise)."""
    if not into:
        return {k: np.array(v, copy=True) for k, v in part.items()}
    out = dict(into)
    for k, v in part.items():
        if k == "count":
            out[k] = out[k] + v
        elif k.endswith("_min"):
            out[k] = np.fmin(out[k], v)
        elif k.endswith("_max"):
            out[k] = np.fmax(out[k], v)
    return out


# -- storage -----------------------------------------------------------------------
class Chunked(Protocol):
    """What a results directory and the executors need of a study (:class:`Study`)."""

    @property
    def runs(self) -> int: ...

    @property
    def envelope_keys(self) -> frozenset[str]: ...

    @property
    def n_chunks(self) -> int: ...

    def chunk_runs(self, index: int) -> range: ...

    def manifest(self) -> dict[str, object]: ...

    def columns(self) -> list[str]: ...

    def run(self, index: int, threads: int | None = None) -> tuple[pd.DataFrame, dict]: ...




class StudyDirectory:
    """A results directory: ``study.json``, ``chunks/chunk-NNNNN.parquet`` and ``.npz``."""

    def __init__(self, path: Path, study: Chunked) -> None:
        self.path = Path(path)
        self.study = study

    def open(self, resume: bool) -> None:
        """Create the directory, or check that it holds this very study (``resume``).

        Raises
        ------
        ParameterError
            For a directory holding another study, something else, or a study
            without ``resume``; nothing is written or removed then.
        """
        manifest = self.path / MANIFEST
        where = quote(str(self.path))
        if self.path.exists() and not self.path.is_dir():
            raise ParameterError(f"--out {where} exists and is not a directory")
        if not self.path.exists() or not any(self.path.iterdir()):
            self.path.mkdir(parents=True, exist_ok=True)
            (self.path / CHUNK_DIR).mkdir(exist_ok=True)
            _atomic_write(manifest, json.dumps(self.study.manifest(), indent=2).encode())
            return
        if not manifest.is_file():
            raise ParameterError(
                f"--out {where} is not empty and holds no {MANIFEST}: not a flexjoint "
                "study; choose an empty or new directory"
            )
        try:
            found = parse_json(
                read_text(manifest, "study manifest"), f"study manifest {quote(str(manifest))}"
            )
        except ParameterError as exc:
            raise ParameterError(
                f"{exc}: the manifest is unreadable; refusing to touch the study"
            ) from None
        expected = self.study.manifest()
        if not isinstance(found, dict) or found.get("format") != FORMAT:
            raise ParameterError(f"{manifest} is not a flexjoint study manifest (format {FORMAT})")
        differ = [k for k in expected if found.get(k) != expected[k]]
        if differ:
            detail = ", ".join(f"{k}: {found.get(k)!r} there, {expected[k]!r} here" for k in differ)
            raise ParameterError(f"--out {where} holds a different study ({detail})")
        if not resume:
            raise ParameterError(
                f"--out {where} already holds this study; pass --resume to complete it"
            )
        self._check_files()

    def _check_files(self) -> None:
        where = quote(str(self.path))
        allowed = {MANIFEST, CHUNK_DIR, *REPORT_FILES}
        foreign = [p.name for p in self.path.iterdir() if p.name not in allowed]
        chunk_dir = self.path / CHUNK_DIR
        names = {self.chunk_file(i, ext).name for i in range(self.study.n_chunks) for ext in EXTS}
        for p in chunk_dir.iterdir() if chunk_dir.is_dir() else ():
            if p.name.endswith(".tmp"):
                p.unlink()  # an interrupted write of ours: never renamed, never counted
            elif p.name not in names:
                foreign.append(f"{CHUNK_DIR}/{p.name}")
        if foreign:
            raise ParameterError(
                f"--out {where} holds files that are not part of this study: "
                f"{', '.join(sorted(foreign))}"
            )
        (self.path / CHUNK_DIR).mkdir(exist_ok=True)

    def chunk_file(self, index: int, ext: str) -> Path:
        """Path of chunk ``index``'s ``.parquet`` or ``.npz``."""
        return self.path / CHUNK_DIR / f"chunk-{index:05d}{ext}"

    def done(self) -> set[int]:
        """Chunks stored (the parquet is written last, so it marks completion).

        One directory listing, so the cost is linear in the number of files.
        """
        chunk_dir = self.path / CHUNK_DIR
        if not chunk_dir.is_dir():
            return set()
        names = {entry.name for entry in os.scandir(chunk_dir)}
        out = set()
        for name in names:
            if name.startswith("chunk-") and name.endswith(".parquet"):
                stem = name[len("chunk-") : -len(".parquet")]
                if stem.isdigit() and f"chunk-{stem}.npz" in names:
                    index = int(stem)
                    if index < self.study.n_chunks:
                        out.add(index)
        return out

    def damaged(self, indices: set[int]) -> dict[int, str]:
        """Stored chunks among ``indices`` that are truncated or foreign, with the reason.

        A chunk must have this study's columns, exactly its number of rows and
        runs, and a readable envelope.
        """
        import pyarrow.parquet as pq

        expected = self.study.columns()
        out: dict[int, str] = {}
        for index in sorted(indices):
            runs = self.study.chunk_runs(index)
            try:
                meta = pq.read_metadata(self.chunk_file(index, ".parquet"))
                names = list(meta.schema.names)
                if names != expected:
                    out[index] = "its columns are not this study's"
                    continue
                if meta.num_rows != len(runs):
                    out[index] = f"it holds {meta.num_rows} rows, not {len(runs)}"
                    continue
                column = pq.read_table(self.chunk_file(index, ".parquet"), columns=["run"])
                stored = column.column("run").to_numpy()
                if not np.array_equal(stored, np.arange(runs.start, runs.stop)):
                    out[index] = "its runs are not this chunk's"
                    continue
                with np.load(self.chunk_file(index, ".npz")) as part:
                    if set(part.files) != self.study.envelope_keys:
                        out[index] = "its envelope is not this study's"
            except Exception as exc:  # pyarrow, zipfile and numpy each raise their own
                out[index] = f"it cannot be read ({type(exc).__name__})"
        return out

    def discard(self, index: int) -> None:
        """Remove chunk ``index``'s files (a damaged chunk, to be recomputed)."""
        for ext in EXTS:
            self.chunk_file(index, ext).unlink(missing_ok=True)

    def store(self, index: int, table: pd.DataFrame, envelope: dict[str, np.ndarray]) -> None:
        """Write chunk ``index`` atomically: envelope first, then the table."""
        npz = self.chunk_file(index, ".npz")
        tmp = npz.with_name(npz.name + ".tmp")
        with open(tmp, "wb") as handle:
            np.savez(handle, **envelope)  # type: ignore[arg-type]
        os.replace(tmp, npz)
        parquet = self.chunk_file(index, ".parquet")
        tmp = parquet.with_name(parquet.name + ".tmp")
        table.to_parquet(tmp, index=False)
        os.replace(tmp, parquet)

    def table(self) -> pd.DataFrame:
        """All stored rows, ordered by run."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        parts = [pq.read_table(self.chunk_file(i, ".parquet")) for i in sorted(self.done())]
        frame = pa.concat_tables(parts).to_pandas()
        return frame.sort_values("run", ignore_index=True)

    def envelope(self) -> dict[str, np.ndarray]:
        """Envelopes of q and e over all stored chunks."""
        out: dict[str, np.ndarray] = {}
        for i in sorted(self.done()):
            with np.load(self.chunk_file(i, ".npz")) as part:
                out = merge_envelope(out, {k: part[k] for k in part.files})
        return out


EXTS = (".parquet", ".npz")
ENVELOPE_KEYS = frozenset({"t", "count", "q_min", "q_max", "e_min", "e_max"})


def expected_columns(study: Study) -> list[str]:
    """The columns of a chunk's table, in order (see :func:`run_chunk`)."""
    return [
        "run",
        *(f"drawn_{name}" for name in study.box.dimensions),
        *(() if study.scenario.is_arm else PLANT_KEYS),
        *metric_names(study.scenario),
        "stable",
        "meets_spec",
        "status",
        "message",
    ]


REPORT_FILES = (
    "results.parquet",
    "summary.json",
    "envelope.png",
    "histograms.png",
    "worst.png",
    "report.md",
    "report.html",
)


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


# -- executors ---------------------------------------------------------------------
Progress = Callable[[int], None]


def run_local(
    study: Chunked, chunks: list[int], threads: int | None
) -> Iterator[tuple[int, pd.DataFrame, dict]]:
    """Chunks one after the other in this process, ``threads`` compiled threads each."""
    for index in chunks:
        table, envelope = study.run(index, threads)
        yield index, table, envelope


def _task(study: Chunked, index: int) -> tuple[pd.DataFrame, dict]:
    return study.run(index, 1)


def run_dask(
    study: Chunked, chunks: list[int], client: object
) -> Iterator[tuple[int, pd.DataFrame, dict]]:
    """Chunks as tasks of a Dask distributed ``client`` (one compiled thread per task)."""
    from dask.distributed import as_completed

    futures = {
        client.submit(_task, study, index, key=f"flexjoint-chunk-{index}", pure=False): index  # type: ignore[attr-defined]
        for index in chunks
    }
    for future in as_completed(futures):
        table, envelope = future.result()
        yield futures[future], table, envelope


def execute(
    study: Chunked,
    out: Path,
    *,
    resume: bool = False,
    workers: int | None = None,
    client: object | None = None,
    progress: Progress | None = None,
    notice: Callable[[str], None] | None = None,
) -> StudyDirectory:
    """Run the missing chunks of ``study`` into ``out``; return the directory.

    Parameters
    ----------
    workers : int, optional
        Compiled threads of the local executor (default: one per core).
    client : dask.distributed.Client, optional
        Run the chunks on this cluster instead.
    progress : callable, optional
        Called with the number of runs of each chunk as it is stored.
    notice : callable, optional
        Called with one line for each damaged or foreign chunk found on resume
        (it is removed and recomputed).
    """
    if workers is not None:
        positive_int("workers", workers)
    directory = StudyDirectory(out, study)
    directory.open(resume)
    done = directory.done()
    for index, why in directory.damaged(done).items():
        if notice is not None:
            notice(f"recomputing chunk {index}: {why}")
        directory.discard(index)
        done.discard(index)
    missing = [i for i in range(study.n_chunks) if i not in done]
    if progress is not None:
        progress(sum(len(study.chunk_runs(i)) for i in done))
    source = (
        run_dask(study, missing, client)
        if client is not None
        else run_local(study, missing, workers)
    )
    for index, table, envelope in source:
        directory.store(index, table, envelope)
        if progress is not None:
            progress(len(study.chunk_runs(index)))
    return directory


def quantiles(values: pd.Series) -> dict[str, float | None] | None:
    """5/50/95 % quantiles and the maximum of the finite values (None where none);
    ``None`` for a metric that applies to no run (every value NaN)."""
    raw = values.to_numpy(dtype=float)
    if raw.size and np.isnan(raw).all():
        return None
    finite = values[np.isfinite(raw)]
    if finite.empty:
        return {"p05": None, "p50": None, "p95": None, "max": None, "n_infinite": int(values.size)}
    q = finite.quantile([0.05, 0.5, 0.95]).to_numpy()
    return {
        "p05": float(q[0]),
        "p50": float(q[1]),
        "p95": float(q[2]),
        "max": float(finite.max()),
        "n_infinite": int(values.size - finite.size),
    }


def summary(study: Study, table: pd.DataFrame) -> dict[str, object]:
    """The JSON summary: fractions stable and meeting the spec, metric quantiles."""
    spec = study.scenario.specification
    return {
        "study": study.manifest(),
        "runs": len(table),
        "fraction_completed": float((table["status"] == "ok").mean()),
        "fraction_stable": float(table["stable"].mean()),
        "fraction_meeting_spec": float(table["meets_spec"].mean()),
        "specification": {k: v for k, v in vars(spec).items() if v is not None},
        "stable_definition": f"completed and |e| <= {STABLE_BAND} rad over the last second",
        "metrics": {name: quantiles(table[name]) for name in metric_names(study.scenario)},
        "units": {joint_column(name, j, study.scenario): METRIC_UNITS[name]
                  for j in range(study.scenario.n) for name in METRIC_COLUMNS},
    }
