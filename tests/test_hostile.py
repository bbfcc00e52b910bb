"""Hostile input: files that are not text or not files, types where the schema
branches, sizes nobody checked, messages that must stay one line, a damaged
Monte Carlo store, Python API misuse and statuses that must mean what they say."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import tempfile
from pathlib import Path

import hostile_inputs
import numpy as np
import pytest
from hostile_inputs import fuzz_documents, fuzz_invocations, fuzz_numbers
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import flexjoint
from flexjoint.cli import main
from flexjoint.errors import ParameterError, ScenarioError

PRESETS = Path(__file__).resolve().parents[1] / "src" / "flexjoint" / "scenarios"
PRESET = (PRESETS / "paper-position.toml").read_text(encoding="utf-8")


def _file(tmp_path: Path, data: bytes | str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return path


PROGRESS = re.compile(r"\d+/\d+ \[")
"""A tqdm frame (``12/40 [00:01<...]``); a long command's bar precedes its message."""


def _one_line_error(capsys, argv: list[str], code: int = 2) -> str:  # type: ignore[no-untyped-def]
    """Run ``argv``; its stderr must be exactly one printable line besides progress bars."""
    assert main(argv) == code
    err = capsys.readouterr().err
    lines = [line for line in err.split("\n") if line and not PROGRESS.search(line)]
    assert len(lines) == 1 and lines[0].isprintable(), err
    return lines[0]


# -- files that are not UTF-8 text, or not files ------------------------------------
@pytest.mark.parametrize(
    ("data", "needle"),
    [
        (bytes(range(256)), "is not UTF-8 text: byte 128 is 0x80"),
        (PRESET.encode("utf-16"), "is not UTF-8 text: byte 0 is 0xff"),
        (b"# caf\xe9\n" + PRESET.encode(), "is not UTF-8 text: byte 5 is 0xe9"),
        (b"a = " + b"[" * 3000 + b"]" * 3000, "nested deeper than 32 levels"),
        (b"a = " + b"{b = " * 40 + b"1" + b"}" * 40, "nested deeper than 32 levels"),
    ],
)
def test_files_that_are_not_text_are_refused(tmp_path: Path, data: bytes, needle: str) -> None:
    with pytest.raises(ScenarioError) as info:
        flexjoint.load_scenario(_file(tmp_path, data))
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_files_that_are_not_regular_are_refused_without_reading(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """/dev/zero would be read until memory runs out and a FIFO would block forever:
    both are refused from their stat, and so is a file over the limit: none is opened."""
    import flexjoint._io as io_module

    def no_open(*args: object, **kwargs: object) -> None:
        raise AssertionError(f"opened {args[0]!r}")

    monkeypatch.setattr(io_module, "open", no_open, raising=False)
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    big = _file(tmp_path, b"#" * (2 << 20), "big.toml")
    for path, needle in (
        (Path("/dev/zero"), "is not a regular file"),
        (fifo, "is not a regular file"),
        (tmp_path, "is not a regular file"),
        (big, "more than the 1048576"),
    ):
        with pytest.raises(ScenarioError, match=needle):
            flexjoint.load_scenario(path)


# -- types the schema does not expect where it branches -----------------------------
@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ('type = "eid"', "type = [1, 2]", "controller.type' must be one of"),
        ('type = "eid"', "type = {a = 1}", "controller.type' must be one of"),
        ('type = "setpoint"', "type = [1]", "reference.type' must be one of"),
        ('type = "sinusoid"\namplitude = 0.2', "type = {x = 1}\namplitude = 0.2", "type' must be"),
        ("gamma = 300.0", "gamma = " + "9" * 400, "an integer of 400 digits"),
        ('estimator = "x"', "", ""),
    ],
)
def test_types_where_the_schema_branches(tmp_path: Path, old: str, new: str, needle: str) -> None:
    if not needle:
        text = PRESET.replace('type = "eid"', 'type = "eid"\nestimator = ["observer"]')
        needle = "controller.estimator' must be one of tracker, observer"
    else:
        assert old in PRESET
        text = PRESET.replace(old, new, 1)
    with pytest.raises(ScenarioError) as info:
        flexjoint.load_scenario(_file(tmp_path, text))
    assert needle in str(info.value)


# -- sizes nobody checked before allocating -----------------------------------------
@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("duration = 20.0", "duration = 1e9"),
        ("output_step = 0.001", "output_step = 1e-12"),
        ("step = 0.04", "step = 1e-7"),
        ("[controller]           # (50)", "[controller]\nsample_time = 1e-9"),
    ],
)
def test_sizes_are_checked_before_allocating(capsys, tmp_path: Path, old: str, new: str) -> None:  # type: ignore[no-untyped-def]
    """Each request would take tens of GiB to terabytes: refused at once, with the size
    and the keys to change, and no memory taken (the budget is 4 GiB)."""
    assert old in PRESET
    path = _file(tmp_path, PRESET.replace(old, new, 1))
    err = _one_line_error(capsys, ["simulate", str(path)])
    assert "GiB" in err and "change" in err


def test_sample_time_argument_is_checked_too(capsys) -> None:  # type: ignore[no-untyped-def]
    err = _one_line_error(capsys, ["simulate", "paper-position", "--sample-time", "1e-9"])
    assert "GiB" in err and "--sample-time" in err


def test_monte_carlo_sizes_are_refused_up_front(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "mc"
    err = _one_line_error(capsys, ["montecarlo", "paper-position", "--runs", "1e10"])
    assert "invalid int value" in err
    argv = ["montecarlo", "paper-position", "--runs", "10000000000", "--chunk-size", "20"]
    err = _one_line_error(capsys, [*argv, "--out", str(out)])
    assert "raise --chunk-size" in err and not out.exists()


def test_chunk_listing_is_linear(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``done`` lists the chunk folder once: 10 000 stored chunks are found in one pass,
    and stray names (other studies' indices, temporaries, odd stems) are not counted."""
    from flexjoint.analysis.montecarlo import Study, StudyDirectory

    scenario = flexjoint.load_scenario("paper-position")
    study = Study(scenario, 200_000, chunk_size=20)
    directory = StudyDirectory(tmp_path, study)
    chunks = tmp_path / "chunks"
    chunks.mkdir()
    for i in range(10_000):
        for ext in (".parquet", ".npz"):
            (chunks / f"chunk-{i:05d}{ext}").touch()
    (chunks / "chunk-10000.parquet").touch()  # its .npz is missing: not done
    (chunks / "chunk-abc.parquet").touch()
    listings = []
    scandir = os.scandir

    def counted(path):  # type: ignore[no-untyped-def]
        listings.append(path)
        return scandir(path)

    monkeypatch.setattr(os, "scandir", counted)  # one listing, then set look-ups: linear
    done = directory.done()
    monkeypatch.undo()
    assert done == set(range(10_000))
    assert len(listings) == 1


# -- messages that are one clean line -----------------------------------------------
def test_hostile_keys_and_paths_stay_one_printable_line(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    text = PRESET.replace("[plant]", '[plant]\n"bad\\nkey\\u001b[2J" = 1', 1)
    path = _file(tmp_path, text, "odd\nname\x1b[31m.toml")
    err = _one_line_error(capsys, ["design", str(path)])
    assert "\\n" in err and "\\x1b" in err


@pytest.mark.parametrize("argv", [["identify", "\x00", "--out", "out"],
                                  ["simulate", "a\x00.toml"]])
def test_a_path_with_a_nul_is_one_line(capsys, argv: list[str]) -> None:  # type: ignore[no-untyped-def]
    # os.stat raises ValueError, not OSError, on a NUL (found by the property test below)
    assert "holds a NUL character" in _one_line_error(capsys, argv)


def test_argparse_errors_are_one_line(capsys) -> None:  # type: ignore[no-untyped-def]
    for argv in (["simulate"], ["bogus"], ["montecarlo", "paper-position", "--runs", "x"]):
        err = _one_line_error(capsys, argv)
        assert "usage:" not in err


def test_library_warnings_are_reported_once_in_the_tools_words(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """A disturbance at 5000 rad/s on a 6 ms RK4 step is under-resolved: the run completes
    and says so once, in one line."""
    text = PRESET.replace("frequency = 1.0", "frequency = 5000.0", 1)
    path = _file(tmp_path, text.replace("duration = 20.0", "duration = 1.0"))
    assert main(["simulate", str(path)]) == 0
    err = capsys.readouterr().err
    assert err.count("flexjoint: warning:") == 1 and "faster than the" in err


# -- the Monte Carlo store ------------------------------------------------------------
def test_damaged_chunks_are_recomputed_on_resume(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """A truncated parquet, a chunk of another chunk's rows and a garbage envelope are
    found on --resume, named on stderr, and recomputed: the study ends with its 40
    rows, equal to an undamaged study's."""
    import pandas as pd

    argv = ["montecarlo", "paper-position", "--runs", "40", "--chunk-size", "10", "--seed", "3"]
    clean, damaged = tmp_path / "clean", tmp_path / "damaged"
    assert main([*argv, "--out", str(clean)]) == 0
    assert main([*argv, "--out", str(damaged)]) == 0
    chunks = damaged / "chunks"
    data = (chunks / "chunk-00001.parquet").read_bytes()
    (chunks / "chunk-00001.parquet").write_bytes(data[:100])
    (chunks / "chunk-00002.parquet").write_bytes((chunks / "chunk-00000.parquet").read_bytes())
    (chunks / "chunk-00003.npz").write_bytes(b"not a zip")
    capsys.readouterr()
    assert main([*argv, "--out", str(damaged), "--resume"]) == 0
    err = capsys.readouterr().err
    for index in (1, 2, 3):
        assert f"recomputing chunk {index}" in err
    a = pd.read_parquet(clean / "results.parquet")
    b = pd.read_parquet(damaged / "results.parquet")
    pd.testing.assert_frame_equal(a, b)


def test_uncertified_study_writes_nothing_and_exits_1(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """ρ = 1e3 fails condition 2 (‖GF‖∞ ≈ 1.04, ``test_tuning``): refused before the
    study folder exists, with the contract's exit code 1."""
    path = _file(tmp_path, PRESET.replace("rho = 1e6", "rho = 1e3"))
    out = tmp_path / "mc"
    err = _one_line_error(
        capsys, ["montecarlo", str(path), "--runs", "4", "--out", str(out)], code=1
    )
    assert "refused" in err and not out.exists()


def test_interrupt_inside_a_compiled_kernel_exits_130(capsys, monkeypatch, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """Ctrl-C while numba runs surfaces as a SystemError whose context is the
    KeyboardInterrupt; it exits 130 with the resume hint, no traceback."""
    import flexjoint.analysis.montecarlo as mc

    def interrupted(*args: object, **kwargs: object) -> None:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise SystemError("returned a result with an exception set") from None

    monkeypatch.setattr(mc, "run_chunk", interrupted)
    err = _one_line_error(
        capsys,
        ["montecarlo", "paper-position", "--runs", "4", "--out", str(tmp_path / "mc")],
        code=130,
    )
    assert "--resume" in err


def test_analyze_refuses_before_creating_its_folder(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """A scenario analyze cannot serve (a PD controller: no EID design to analyse)."""
    head, _, _ = PRESET.partition("[controller]")
    pd = _file(tmp_path, head + '[controller]\ntype = "pd"\n', "pd.toml")
    out = tmp_path / "analysis"
    err = _one_line_error(capsys, ["analyze", str(pd), "--out", str(out)])
    assert "the EID design and its certificate need type 'eid'" in err
    assert not out.exists()


# -- Python API misuse ------------------------------------------------------------------
def test_python_api_misuse_gets_a_flexjoint_error() -> None:
    with pytest.raises(ParameterError, match=r"needs a flexjoint\.Scenario, got NoneType"):
        flexjoint.simulate(None)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="load_scenario"):
        flexjoint.simulate("paper-position")  # type: ignore[arg-type]
    ctrl = flexjoint.digital_controller(flexjoint.load_scenario("paper-position"), 1e-3)
    with pytest.raises(ParameterError, match="step before reset"):
        ctrl.step(0.0, 0.0)
    ctrl.reset(0.0, 0.0)
    with pytest.raises(ParameterError, match="q is str"):
        ctrl.step("x", 0.0)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="theta is NoneType"):
        ctrl.step(0.0, None)  # type: ignore[arg-type]
    assert math.isfinite(ctrl.step(0.0, 0.0))


# -- statuses that mean what they say ---------------------------------------------------
def test_a_run_whose_sensors_delivered_nothing_is_degraded() -> None:
    scenario = dataclasses.replace(
        flexjoint.load_scenario("paper-position"),
        duration=2.0,
        digital=flexjoint.DigitalSettings(1e-3),
        sensor=flexjoint.SensorModel(dropout_probability=1.0),
    )
    run = flexjoint.simulate(scenario)
    assert run.status is flexjoint.Status.DEGRADED and not run.ok
    assert "readings of q were replaced" in run.message


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"duration": 0.05, "digital": flexjoint.DigitalSettings(0.1)}, "must not exceed"),
        ({"duration": 0.001}, "solver.step (0.04 s) must not exceed"),
    ],
)
def test_steps_longer_than_the_run_are_refused(change: dict, needle: str) -> None:
    scenario = dataclasses.replace(flexjoint.load_scenario("paper-position"), **change)
    with pytest.raises(ParameterError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        flexjoint.simulate(scenario)


def test_initial_state_beyond_the_bound_is_refused(tmp_path: Path) -> None:
    text = PRESET.replace("[initial_state]     # (49)\nq = 0.0", "[initial_state]\nq = 2e6")
    with pytest.raises(ScenarioError, match=r"initial_state\.q = 2e\+06 lies beyond"):
        flexjoint.load_scenario(_file(tmp_path, text))


UNSTABLE = PRESET.replace(
    "[[disturbance.link]]   # (48): eps1 = 0.2 sin t\n",
    '[[disturbance.link]]\ntype = "viscous"\ncoefficient = 50.0\nvelocity = "q_dot"\n\n'
    "[[disturbance.link]]\n",
)
"""The position preset with a link 'damper' that pumps 50 N·m·s/rad of energy in:
no design holds it, and the loop diverges within 2 s."""


def test_a_diverged_run_reports_no_metrics(tmp_path: Path) -> None:
    """The run diverges, and metrics.json holds null, not numbers."""
    assert UNSTABLE != PRESET
    path = _file(tmp_path, UNSTABLE)
    assert main(["simulate", str(path), "--out", str(tmp_path / "o")]) == 1
    data = json.loads((tmp_path / "o" / "metrics.json").read_text(encoding="utf-8"))
    assert data["status"] == "diverged"
    assert all(value is None for value in data["metrics"].values())


def test_ill_conditioned_plant_names_the_keys(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    path = _file(tmp_path, PRESET.replace("K = 10.0  ", "K = 1e12  ", 1))
    err = _one_line_error(capsys, ["design", str(path)])
    assert "plant.K" in err and "condition number" in err


@pytest.mark.parametrize(
    "old, new, name",
    [("I = 0.5 ", "I = 1e308 ", "I·J/K = inf"), ("K = 10.0  ", "K = 1e-320  ", "I·J/K = inf")],
)
@pytest.mark.parametrize("digital", [False, True])
def test_a_plant_that_leaves_floating_point_is_refused(capsys, tmp_path: Path, old: str, new: str, name: str, digital: bool) -> None:  # type: ignore[no-untyped-def]  # noqa: E501
    """Each parameter finite, but I·J/K of the converter (15) not (found by the fuzzer:
    matrix_balance, eigvals and a linear solve raised from inside scipy and numpy)."""
    text = PRESET.replace(old, new, 1)
    if digital:
        text = text.replace("[controller]", "[controller]\nsample_time = 0.001", 1)
    err = _one_line_error(capsys, ["simulate", str(_file(tmp_path, text)), "--json"])
    assert name in err and "[1e-300, 1e308]" in err


@pytest.mark.parametrize("preset", ["paper-tracking", "two-link-kalman"])
def test_a_reference_that_grows_past_the_state_bound_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, preset: str
) -> None:
    """Found by the rescaling fuzzer: a0 = -4.8e5 makes the filter's mode grow as e^{690 t};
    the arm's loop check raised numpy's LinAlgError, the single link blamed the plant.
    A mildly unstable filter (a0 = -0.5: q_d about 300 rad at 20 s) still runs."""
    text = (PRESETS / f"{preset}.toml").read_text(encoding="utf-8")
    assert text.count("a0 = 0.5") >= 1
    key = "reference[0]" if preset.startswith("two-link") else "reference"
    err = _one_line_error(
        capsys, ["design", str(_file(tmp_path, text.replace("a0 = 0.5", "a0 = -4.8e5", 1)))]
    )
    assert f"{key}: q_d leaves solver.state_bound" in err and "growing mode" in err
    mild = text.replace("a0 = 0.5", "a0 = -0.5", 1)
    assert main(["design", str(_file(tmp_path, mild))]) == 0


def test_loops_whose_coefficients_overflow_are_refused(position: flexjoint.Scenario) -> None:
    """The engines' own guard, for a controller built by hand: gains that overflow stop
    the continuous split and the sampled loop with a ParameterError, not deep inside
    scipy or numpy."""
    from flexjoint.control.registry import design_controller
    from flexjoint.design.sampled_loop import SampledLoop
    from flexjoint.sim.common import closed_loop_start
    from flexjoint.sim.exponential import closed_loop_split

    controller = design_controller(position.design)
    broken = dataclasses.replace(controller, law_params=np.full_like(controller.law_params, 1e308))
    x0 = closed_loop_start(position.initial_state, position.reference, broken)
    with pytest.raises(ParameterError, match="overflows"):
        closed_loop_split(broken, position.plant, x0, position.reference.evaluate(0.0)[:, 0])
    inf = np.array([[math.inf]])
    with pytest.raises(ParameterError, match="overflows"):
        SampledLoop(inf, np.zeros((1, 1)), np.zeros(1), np.zeros(1))


# -- generated hostile input ----------------------------------------------------------------
def test_generated_scenario_documents_and_command_lines() -> None:
    """A short seeded fuzz run (the long one: ``python tests/hostile_inputs.py``): every
    case exits 0, 1 or 2, fails with one printable line, raises nothing, and writes
    nothing outside --out."""
    documents = fuzz_documents(300, seed=11)
    invocations = fuzz_invocations(40, seed=11)
    assert documents.problems == [] and invocations.problems == []
    assert documents.cases == 300 and invocations.cases == 40
    assert set(documents.codes) <= {0, 1, 2} and set(invocations.codes) <= {0, 1, 2}
    assert np.isfinite(documents.slowest)


def test_generated_documents_with_rescaled_numbers() -> None:
    """Well-formed documents whose numbers span 16 decades reach the design and the
    engines: the same rules as above, and at least one case of each outcome."""
    numbers = fuzz_numbers(20, seed=11)
    assert numbers.problems == [] and numbers.cases == 20
    assert set(numbers.codes) == {0, 1, 2}  # runs, diverged or refused runs, bad input


# -- property tests --------------------------------------------------------------------
TOML_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**400), max_value=10**400)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12),
    lambda children: (
        st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=6), children, max_size=3)
    ),
    max_leaves=8,
)
PRESET_PATHS = [
    path
    for path in hostile_inputs._paths(hostile_inputs.base_documents()[0])
    if all(isinstance(part, str) for part in path)
]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(PRESET_PATHS), TOML_VALUES)
def test_property_any_value_at_any_key_is_refused_or_runs(path: tuple, value: object) -> None:
    """Any TOML value (nested, huge, non-finite, unicode) at any key of a preset: the
    scenario loads and designs, or it is refused with one printable line, never with a
    traceback from below."""
    import copy

    import tomli_w

    doc = copy.deepcopy(hostile_inputs.base_documents()[0])
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    if value is None:
        parent.pop(path[-1], None)
    else:
        parent[path[-1]] = value
    try:
        text = tomli_w.dumps(doc)
    except (TypeError, ValueError):
        return  # not representable as TOML
    with tempfile.TemporaryDirectory() as tmp:
        file = Path(tmp) / "s.toml"
        file.write_text(text, encoding="utf-8")
        try:
            scenario = flexjoint.load_scenario(file)
            _ = scenario.design
        except flexjoint.FlexjointError as exc:
            message = str(exc)
            assert message and "\n" not in message and message.isprintable()


@settings(max_examples=100, deadline=None)
@given(
    st.sampled_from(["scenarios", "design", "simulate", "montecarlo", "export", "tune", "excite",
                     "identify", "x"]),
    st.lists(st.text(max_size=10), max_size=4),
)
def test_property_command_lines_exit_0_1_or_2_with_one_line(command: str, extra: list[str]) -> None:
    """Arbitrary extra arguments after a command (scenario, options or junk): exit 0, 1
    or 2, a failure is one printable line, nothing escapes, nothing is written outside
    the working folder's --out."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [command, *extra]
        if command in ("montecarlo", "tune", "simulate", "export", "excite", "identify"):
            argv += ["--out", "out"]
        code, _, problem = hostile_inputs.run_cli(argv, Path(tmp))
    assert problem is None, problem
    assert code in (0, 1, 2)
