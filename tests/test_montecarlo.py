"""Monte Carlo studies: batch engine accuracy, draws, determinism across
executors, resumption after a kill, and refusal of foreign directories."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import flexjoint
from flexjoint.analysis.montecarlo import Study, execute
from flexjoint.errors import ParameterError, ScenarioError
from flexjoint.model.uncertainty import SamplingDesign, UncertaintySet
from flexjoint.report.montecarlo import write_report
from flexjoint.sim.dispatch import simulate_batch, simulate_plant


@pytest.fixture(scope="module")
def short(position: flexjoint.Scenario) -> flexjoint.Scenario:
    """The position preset over 8 s: enough to settle, cheap to repeat."""
    return dataclasses.replace(position, duration=8.0)


def _plants(scenario: flexjoint.Scenario, n: int, seed: int = 3) -> list:
    box = scenario.uncertainty
    assert box is not None
    values = box.draw(SamplingDesign.LHS, n, seed, 0, n)
    return [box.plant(scenario.nominal, dict(zip(box.dimensions, v, strict=True))) for v in values]


@pytest.mark.parametrize("preset", ["paper-position", "paper-tracking"])
def test_batch_rows_equal_single_runs(preset: str) -> None:
    """Row i of the batch is the single-run engine on plants[i]: the same step, scheme
    and linear part, the step coefficients summed from the same Chebyshev series by
    the same compiled code, so they agree to rounding (measured 1e-12 and 2e-11 rad
    over 20 s; bound 1e-9 rad, far inside the 1e-6 rad accuracy bar of the engines)."""
    scenario = dataclasses.replace(flexjoint.load_scenario(preset), duration=6.0)
    plants = _plants(scenario, 11)
    batch = simulate_batch(scenario, plants)
    assert batch.ok.all()
    index = np.round(batch.t / scenario.output_step).astype(int)
    for i in (0, 5, 10):  # lanes 0 and 5 of block 0, lane 2 of the padded block 1
        single = simulate_plant(scenario, plants[i])
        assert np.max(np.abs(single.q[index] - batch.q[i])) < 1e-9
        assert np.max(np.abs(single.tau[index] - batch.tau[i])) < 1e-6


def test_sampled_data_batch_rows_equal_single_runs(short: flexjoint.Scenario) -> None:
    """With ``[controller] sample_time`` the batch runs the sampled-data engine per plant
    (same compiled loop, same encoder tables): rows equal single runs bit for bit."""
    scenario = dataclasses.replace(
        short,
        digital=flexjoint.DigitalSettings(1e-3, computation_delay=True),
        torque_limit=50.0,
        sensor=flexjoint.SensorModel(counts_per_revolution=2**16),
    )
    plants = _plants(scenario, 5)
    batch = simulate_batch(scenario, plants)
    index = np.round(batch.t / 1e-3).astype(int)
    for i in (0, 4):
        single = simulate_plant(scenario, plants[i])
        np.testing.assert_array_equal(single.q[index], batch.q[i])


THREADS_CHECK = """
import dataclasses, numba, numpy as np, flexjoint
from flexjoint.model.uncertainty import SamplingDesign
from flexjoint.sim.common import kernel_threads
from flexjoint.sim.dispatch import simulate_batch
short = dataclasses.replace(flexjoint.load_scenario("paper-position"), duration=8.0)
box = short.uncertainty
values = box.draw(SamplingDesign.LHS, 37, 3, 0, 37)
plants = [box.plant(short.nominal, dict(zip(box.dimensions, v))) for v in values]
with kernel_threads(2):
    assert numba.get_num_threads() == 2, numba.get_num_threads()
one = simulate_batch(short, plants, threads=1)
two = simulate_batch(short, plants, threads=2)
assert np.array_equal(one.q, two.q) and np.array_equal(one.tau, two.tau)
print("threads", numba.config.NUMBA_NUM_THREADS, "equal")
"""


def test_batch_does_not_depend_on_threads() -> None:
    """One thread against two, really two: numba clamps the thread count to its pool,
    which is one per core, so the check runs in a process whose pool has two threads
    (``NUMBA_NUM_THREADS=2``) whatever this machine's cores; 37 runs make 5 lane
    blocks to share."""
    env = {**os.environ, "NUMBA_NUM_THREADS": "2"}
    done = subprocess.run(
        [sys.executable, "-c", THREADS_CHECK], env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "threads 2 equal"


def test_a_diverging_run_is_marked_and_the_others_go_on(short: flexjoint.Scenario) -> None:
    """A motor inertia 100× below nominal puts the spring mode past RK4's stability
    at the preset's 6 ms step: that run diverges, its neighbours in the block do not."""
    plants = _plants(short, 8)
    plants[3] = dataclasses.replace(plants[3], I=0.005)
    batch = simulate_batch(short, plants)
    assert list(batch.ok) == [True, True, True, False, True, True, True, True]
    assert "diverged before t =" in batch.messages[3]
    assert np.all(np.isfinite(batch.q[batch.ok]))


def test_uniform_draw_depends_only_on_seed_and_run_index(position: flexjoint.Scenario) -> None:
    box = position.uncertainty
    assert box is not None
    whole = box.draw(SamplingDesign.UNIFORM, 100, 5, 0, 100)
    np.testing.assert_array_equal(whole[40:60], box.draw(SamplingDesign.UNIFORM, 60, 5, 40, 60))
    assert not np.array_equal(whole, box.draw(SamplingDesign.UNIFORM, 100, 6, 0, 100))
    low = np.array([b[0] for b in (box.m, box.L, box.I, box.J, box.K)])  # type: ignore[index]
    high = np.array([b[1] for b in (box.m, box.L, box.I, box.J, box.K)])  # type: ignore[index]
    assert np.all((whole >= low) & (whole <= high))


def test_lhs_fills_every_stratum_once(position: flexjoint.Scenario) -> None:
    box = position.uncertainty
    assert box is not None
    n = 64
    values = box.draw(SamplingDesign.LHS, n, 2, 0, n)
    low = np.array([1.6, 0.8, 0.4, 1.6, 8.0])  # ±20 % of (48)'s nominal m, L, I, J, K
    unit = (values - low) / (0.4 * low / 0.8)
    for column in unit.T:
        assert sorted(np.floor(column * n).astype(int)) == list(range(n))


def test_lhs_chunks_are_slices_of_one_design_drawn_once(position: flexjoint.Scenario) -> None:
    """A chunk's LHS draw is its slice of the whole design, which is drawn once per study
    (not once per chunk); the reference is scipy's LatinHypercube called directly."""
    import scipy.stats.qmc

    from flexjoint.model import uncertainty

    box = position.uncertainty
    assert box is not None
    d, n, seed = len(box.dimensions), 40, 9
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    unit = scipy.stats.qmc.LatinHypercube(d=d, rng=rng).random(n)
    uncertainty._latin_hypercube.cache_clear()
    parts = [box.draw(SamplingDesign.LHS, n, seed, a, b) for a, b in ((0, 15), (15, 30), (30, 40))]
    assert uncertainty._latin_hypercube.cache_info().misses == 1
    low = np.array([box.m[0], box.L[0], box.I[0], box.J[0], box.K[0]])  # type: ignore[index]
    high = np.array([box.m[1], box.L[1], box.I[1], box.J[1], box.K[1]])  # type: ignore[index]
    want = low + unit * (high - low)
    np.testing.assert_allclose(np.vstack(parts), want, rtol=1e-15)
    parts[0][:] = 0.0  # a caller's draw is its own: the kept design is untouched
    np.testing.assert_allclose(box.draw(SamplingDesign.LHS, n, seed, 0, 15), want[:15], rtol=1e-15)


def test_corners_are_the_box_vertices(position: flexjoint.Scenario) -> None:
    box = UncertaintySet(m=(1.0, 3.0), K=(9.0, 11.0))
    corners = box.draw(SamplingDesign.CORNERS, 4, 0, 0, 4)
    np.testing.assert_array_equal(corners, [[1, 9], [1, 11], [3, 9], [3, 11]])
    with pytest.raises(ParameterError, match="2\\^5 = 32 runs"):
        Study(position, 100, design=SamplingDesign.CORNERS)


def test_tied_J_follows_m_and_L() -> None:
    nominal = flexjoint.load_scenario("paper-position").nominal
    box = UncertaintySet.relative(nominal, 0.2, tie_J_to_mL2=True)
    assert box.dimensions == ("m", "L", "I", "K")
    plant = box.plant(nominal, {"m": 2.2, "L": 1.1})
    assert pytest.approx(2.2 * 1.1**2) == plant.J


def test_same_seed_same_table_for_1_and_2_workers_and_dask(
    short: flexjoint.Scenario, tmp_path: Path
) -> None:
    distributed = pytest.importorskip("dask.distributed", reason="Dask is an optional extra")
    Client, LocalCluster = distributed.Client, distributed.LocalCluster

    study = Study(short, 60, seed=11, chunk_size=16)
    one = execute(study, tmp_path / "one", workers=1).table()
    two = execute(study, tmp_path / "two", workers=2).table()
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=False)
    with cluster, Client(cluster) as client:
        dask = execute(study, tmp_path / "dask", client=client).table()
    pd.testing.assert_frame_equal(one, two, check_exact=True)
    pd.testing.assert_frame_equal(one, dask, check_exact=True)
    assert list(one["run"]) == list(range(60))


def _restore_sigint() -> None:
    """In the child: Ctrl-C as at a terminal. A shell's background job inherits SIGINT
    ignored, and Python then installs no KeyboardInterrupt handler."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _cli(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "flexjoint.cli", "montecarlo", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=_restore_sigint,  # a signal disposition only: safe before exec
    )


INTERRUPTED_STUDY = [
    "paper-position",
    "--runs",
    "3000",
    "--seed",
    "4",
    "--chunk-size",
    "25",
    "--workers",
    "1",
]


@pytest.fixture(scope="module")
def uninterrupted_study(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    """The study of the interruption tests run whole, once for both signals."""
    whole = tmp_path_factory.mktemp("whole")
    assert _cli(*INTERRUPTED_STUDY, "--out", str(whole)).wait(timeout=600) == 0
    return pd.read_parquet(whole / "results.parquet")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_interrupted_study_resumes_bit_identical(
    tmp_path: Path, sig: signal.Signals, uninterrupted_study: pd.DataFrame
) -> None:
    args = INTERRUPTED_STUDY
    cut = tmp_path / "cut"
    proc = _cli(*args, "--out", str(cut))

    def stored() -> int:
        chunks = cut / "chunks"
        return len(list(chunks.glob("*.parquet"))) if chunks.is_dir() else 0

    deadline = time.monotonic() + 300
    while stored() < 3:
        assert time.monotonic() < deadline and proc.poll() is None, "study ended before the cut"
        time.sleep(0.005)
    os.kill(proc.pid, sig)
    proc.wait(timeout=60)
    assert 3 <= stored() < 120  # interrupted part-way
    assert not (cut / "results.parquet").exists()
    resumed = _cli(*args, "--out", str(cut), "--resume")
    assert resumed.wait(timeout=600) == 0, resumed.stderr.read() if resumed.stderr else ""  # type: ignore[union-attr]
    b = pd.read_parquet(cut / "results.parquet")
    pd.testing.assert_frame_equal(uninterrupted_study, b, check_exact=True)


def test_foreign_or_other_directories_are_refused_untouched(
    short: flexjoint.Scenario, tmp_path: Path
) -> None:
    study = Study(short, 20, seed=1, chunk_size=10)
    stranger = tmp_path / "stranger"
    stranger.mkdir()
    (stranger / "notes.txt").write_text("mine")
    with pytest.raises(ParameterError, match="not a flexjoint study"):
        execute(study, stranger)
    assert [p.name for p in stranger.iterdir()] == ["notes.txt"]

    done = tmp_path / "done"
    execute(study, done)
    before = {p: p.stat().st_mtime_ns for p in done.rglob("*") if p.is_file()}
    with pytest.raises(ParameterError, match="pass --resume"):
        execute(study, done)
    with pytest.raises(ParameterError, match="seed: 1 there, 2 here"):
        execute(dataclasses.replace(study, seed=2), done, resume=True)
    (done / "chunks" / "extra.parquet").write_text("x")
    with pytest.raises(ParameterError, match=r"not part of this study: chunks/extra\.parquet"):
        execute(study, done, resume=True)
    (done / "chunks" / "extra.parquet").unlink()
    assert {p: p.stat().st_mtime_ns for p in done.rglob("*") if p.is_file()} == before

    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "study.json").write_text("{not json")
    with pytest.raises(ParameterError, match="unreadable"):
        execute(study, broken, resume=True)


def test_report_summary_and_figures(short: flexjoint.Scenario, tmp_path: Path) -> None:
    study = Study(short, 40, seed=2, chunk_size=20)
    directory = execute(study, tmp_path / "mc")
    data = write_report(directory)
    assert data["runs"] == 40
    table = pd.read_parquet(tmp_path / "mc" / "results.parquet")
    assert data["fraction_meeting_spec"] == pytest.approx(table["meets_spec"].mean())
    spec_ok = table["stable"] & (table["settling_time"] <= 6.0)
    assert (table["meets_spec"] == spec_ok).all()  # the preset's [specification]
    assert set(data["metrics"]["settling_time"]) == {"p05", "p50", "p95", "max", "n_infinite"}
    for name in ("summary.json", "envelope.png", "histograms.png", "worst.png"):
        assert (tmp_path / "mc" / name).stat().st_size > 0
    assert json.loads((tmp_path / "mc" / "summary.json").read_text())["runs"] == 40


def test_scenario_without_box_is_refused(position: flexjoint.Scenario) -> None:
    with pytest.raises(ScenarioError, match="no \\[uncertainty\\] box"):
        Study(dataclasses.replace(position, uncertainty=None), 10)


PRESET = Path(flexjoint.__file__).parent / "scenarios" / "paper-position.toml"


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('mode = "absolute"\nm = [2.5, 1.5]\n', "low <= high"),
        ('mode = "absolute"\nm = 0.2\n', "array of two numbers"),
        ("m = 1.5\n", r"must lie in \[0, 1\)"),
        ("J = 0.1\ntie_J_to_mL2 = true\n", "J must be absent"),
        ('mode = "sideways"\n', "relative, absolute"),
    ],
)
def test_bad_uncertainty_tables_are_refused(tmp_path: Path, table: str, message: str) -> None:
    text = PRESET.read_text(encoding="utf-8").split("[uncertainty]")[0]
    path = tmp_path / "box.toml"
    path.write_text(text + "[uncertainty]\n" + table, encoding="utf-8")
    with pytest.raises(ScenarioError, match=message):
        flexjoint.load_scenario(path)


def test_absolute_box_and_disturbance_ranges(tmp_path: Path) -> None:
    text = PRESET.read_text(encoding="utf-8").split("[uncertainty]")[0]
    path = tmp_path / "box.toml"
    path.write_text(
        text + '[uncertainty]\nmode = "absolute"\nK = [9.0, 11.0]\n'
        "disturbance_amplitude = [0.0, 2.0]\ndisturbance_phase = [0.0, 3.0]\n",
        encoding="utf-8",
    )
    box = flexjoint.load_scenario(path).uncertainty
    assert box is not None
    assert box.dimensions == ("K", "disturbance_amplitude", "disturbance_phase")
    base = flexjoint.load_scenario("paper-position").disturbances
    scaled = box.disturbances(base, {"disturbance_amplitude": 2.0, "disturbance_phase": 1.0})
    t = np.linspace(0, 3, 7)
    expected = 2.0 * 0.2 * np.sin(t + 1.0)  # (48): ε1 = 0.2 sin t
    np.testing.assert_allclose(scaled.time_signals(t)[0], expected, rtol=1e-14)


def test_batch_result_shares_status_and_draws_its_runs(short: flexjoint.Scenario) -> None:
    """A batch speaks the single run's Status and draws chosen rows like a run."""
    plants = _plants(short, 4)
    plants[1] = dataclasses.replace(plants[1], I=0.005)  # diverges, as above
    batch = simulate_batch(short, plants)
    assert batch.statuses == (
        flexjoint.Status.OK, flexjoint.Status.DIVERGED, flexjoint.Status.OK, flexjoint.Status.OK
    )
    fig = batch.plot([0, 2], title="two runs")
    assert [ax.get_title(loc="left") for ax in fig.axes] == [
        "(a) Link angles", "(b) Angular error", "(c) Control torque"
    ]
    assert len(fig.axes[0].lines) == 3  # the reference and the two runs


@pytest.mark.parametrize("preset", ["paper-position", "position-4096"])
def test_a_study_row_is_the_single_run_of_its_drawn_plant(preset: str, tmp_path: Path) -> None:
    """Each row's metrics are those of the single-run engine on the plant the row
    records (m, L, I, J, K), measured on the study's recorded nodes (every step of
    the preset's 40 ms, or every 5 ms of a digital loop). The batch row and the single
    run agree to 1e-9 rad and 1e-6 N·m (test_batch_rows_equal_single_runs; bit for bit
    on a digital loop), so the angle metrics agree to 1e-9 rad (the integrals to
    1e-9 rad times the duration, and t times that), the overshoot to 1e-9 rad of the
    move, the torque metrics to 1e-6 N·m, and the settling time is the same node."""
    from flexjoint.analysis.metrics import metrics_from_series

    scenario = flexjoint.load_scenario(preset)
    table = execute(Study(scenario, 4, seed=3), tmp_path / "mc", workers=1).table()
    T, move = scenario.duration, abs(scenario.reference.evaluate(0.0)[0])
    tolerance = {"steady_state_error": 1e-9, "max_error_after": 1e-9, "peak_deflection": 2e-9,
                 "iae": 1e-9 * T, "overshoot": 100 * 1e-9 / move, "peak_torque": 1e-6,
                 "rms_torque": 1e-6, "settling_time": 0.0}  # fmt: skip
    for _, row in table.iterrows():
        plant = dataclasses.replace(scenario.nominal, **{k: float(row[k]) for k in "mLIJK"})
        nodes = simulate_batch(scenario, [plant]).t
        single = simulate_plant(scenario, plant)
        i = np.round(nodes / scenario.output_step).astype(int)
        series = (single.q[i], single.theta[i], single.tau[i], single.q_ref[i])
        m = metrics_from_series(nodes, *series, scenario.metrics_after, scenario.settling_band)
        for key, atol in tolerance.items():
            assert abs(getattr(m, key) - row[key]) <= atol, (preset, key)


def test_torque_limited_study_shows_rms_torque_not_one_bar(tmp_path: Path) -> None:
    """position-4096 holds |τ| at its 50 N·m limit in every run: a histogram of the peak
    would be one bar, so the panel shows the RMS torque and counts those runs."""
    from flexjoint.report.montecarlo import histograms_figure

    scenario = flexjoint.load_scenario("position-4096")
    study = Study(scenario, 6, seed=1)
    table = execute(study, tmp_path / "mc", workers=1).table()
    at_limit = int((table["peak_torque"] == scenario.torque_limit).sum())
    assert at_limit == 6
    titles = [ax.get_title() for ax in histograms_figure(table, study).axes]
    assert titles[-1] == "RMS τ, N·m\n(peak |τ| at the 50 N·m limit in 6 of 6 runs)"
    fig = histograms_figure(table, Study(flexjoint.load_scenario("paper-position"), 6, seed=1))
    assert fig.axes[-1].get_title() == "peak |τ|, N·m"  # no limit: the peak itself


def test_a_study_with_runs_that_never_settle_reports_without_numeric_warnings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Unsettled runs have an infinite settling time; the worst-runs figure picks its
    threshold among them without interpolating inf − inf (it printed "invalid value
    encountered in scalar subtract")."""
    import tomllib
    from importlib import resources

    import tomli_w

    from flexjoint import cli

    text = resources.files("flexjoint.scenarios").joinpath("quanser-rotflex.toml").read_text()
    data = tomllib.loads(text)
    data["duration"] = 2.0
    data["controller"]["feedback"]["bandwidth"] = 30.0  # measured: a quarter of the box unstable
    data["controller"]["filter"]["time_constant"] = 0.01
    path = tmp_path / "fragile.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    out = tmp_path / "study"
    assert cli.main(["montecarlo", str(path), "--runs", "60", "--seed", "1",
                               "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["fraction_stable"] < 1.0  # unsettled runs are there
    assert "warning" not in capsys.readouterr().err


def test_a_single_link_study_can_run_another_controller_over_the_same_box() -> None:
    # controller= as on an arm: the registered controller's settings (the entry's
    # defaults here), the same drawn plants; each row is simulate_plant of that variant
    from flexjoint.analysis.montecarlo import run_study
    from flexjoint.control.baselines.pd import PDSettings

    scenario = dataclasses.replace(flexjoint.load_scenario("paper-position"), duration=4.0,
                                   metrics_after=2.0)
    own, _ = run_study(Study(scenario, 3, 1, chunk_size=2))
    pd_table, _ = run_study(Study(scenario, 3, 1, chunk_size=2, controller="pd"))
    drawn = [c for c in own.columns if c.startswith("drawn_")]
    assert own[drawn].equals(pd_table[drawn])
    assert not own["max_error_after"].equals(pd_table["max_error_after"])
    variant = dataclasses.replace(scenario, controller=PDSettings())
    row = pd_table.iloc[2]
    plant = dataclasses.replace(scenario.nominal, **{k: float(row[k]) for k in "mLIJK"})
    single = simulate_plant(variant, plant)
    # batch row against single run: the bound of test_batch_rows_equal_single_runs on τ
    assert row["peak_torque"] == pytest.approx(single.metrics(after=2.0).peak_torque, abs=1e-6)
    with pytest.raises(ScenarioError, match="lqg"):
        Study(scenario, 2, controller="lqg")
