"""The command line: contracts used by acceptance checks and error handling."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from flexjoint.cli import _percent, main


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "flexjoint.cli", *args], capture_output=True, text=True, timeout=300
    )


PRINTED = {
    # eig(A − K_l C) and eig(A + B K_f) as the paper prints them, (51) and (56), and its
    # ‖GF‖∞ (0.7708, 0.8729; ours 0.77098, 0.87301 by SLICOT: DESIGN notes)
    "paper-position": ([(-9.1849, 2.8473), (-9.1324, 0.4278)],
                       [(-11.7790, 0.0), (-1.0688, 0.0), (-0.7171, 0.6772)], 0.7708),
    "paper-tracking": ([(-6.5322, 2.8335), (-6.4602, 0.4277)],
                       [(-16.9964, 0.0), (-1.0321, 0.0), (-0.7126, 0.6926)], 0.8729),
}  # fmt: skip


@pytest.mark.parametrize("name", ["paper-position", "paper-tracking"])
def test_design_json_contract(name: str, capsys) -> None:
    """The keys, and the paper's printed numbers: poles to its four decimals (half a
    unit of the last printed digit, 5e-5), ‖GF‖∞ to 3e-4 (the paper's 0.7708 is below
    the certified norm by 2e-4, DESIGN notes)."""
    assert main(["design", name, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    observer, feedback, gf = PRINTED[name]
    for key, printed in (("observer_poles", observer), ("feedback_poles", feedback)):
        poles = [complex(re, abs(im)) for re, im in out[key]]
        expected = [complex(re, im) for re, im in printed]
        assert len(out[key]) == 4
        assert all(min(abs(p - e) for p in poles) <= 5e-5 * 2**0.5 for e in expected)
    assert out["gf_hinf"] == pytest.approx(gf, abs=3e-4)
    assert isinstance(out["gf_peak_frequency"], float) and out["gf_peak_frequency"] > 0
    assert out["certified"] is True


def test_simulate_writes_the_timeseries(tmp_path, capsys) -> None:
    assert main(["simulate", "paper-position", "--out", str(tmp_path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "ok"
    lines = (tmp_path / "timeseries.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:7] == ["t", "q", "theta", "q_dot", "theta_dot", "tau", "q_ref"]
    t = np.loadtxt(tmp_path / "timeseries.csv", delimiter=",", skiprows=1, usecols=0)
    assert np.max(np.diff(t)) <= 1e-3 + 1e-12
    assert (tmp_path / "metrics.json").exists() and (tmp_path / "response.png").exists()


def test_scenarios_lists_the_presets(capsys) -> None:
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "paper-position" in out and "paper-tracking" in out


def test_bad_input_exits_2_without_traceback(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[plant]\nm = -1.0\n')
    for args in (["design", "no-such-preset"], ["simulate", str(bad)]):
        proc = _run(*args)
        assert proc.returncode == 2
        assert "Traceback" not in proc.stderr and proc.stderr.startswith("flexjoint: error:")


def test_figures_have_the_papers_panels(position_run, tracking_run) -> None:
    """Fig. 4 (a)-(c) for the set-point, Fig. 5 (a)-(e) for the trajectory."""
    fig4 = position_run.plot(title="fig 4")
    assert [ax.get_title(loc="left")[:3] for ax in fig4.axes] == ["(a)", "(b)", "(c)"]
    fig5 = tracking_run.plot(title="fig 5")
    assert [ax.get_title(loc="left") for ax in fig5.axes][-1] == "(e) Control torque"
    assert fig5.get_suptitle() == "fig 5"
    assert all(ax.get_ylabel() for ax in fig5.axes)


def test_metrics_carry_their_units(capsys) -> None:  # type: ignore[no-untyped-def]
    """Every metric of ``simulate --json`` has a unit in ``units``; the table prints them."""
    from flexjoint.cli import main

    assert main(["simulate", "paper-position", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["metrics"]) <= set(data["units"])
    assert data["units"]["settling_time"] == "s" and data["units"]["overshoot"] == "%"
    assert main(["simulate", "paper-position"]) == 0
    assert "5.547 s" in capsys.readouterr().out


def test_dask_options_name_the_extra_when_dask_is_missing(capsys, monkeypatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A core install has no Dask: --dask-local says which extra to install, in one line."""
    import sys

    from flexjoint.cli import main

    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if absent
    argv = ["montecarlo", "paper-position", "--runs", "2", "--dask-local", "1"]
    assert main([*argv, "--out", str(tmp_path / "mc")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "flexjoint[dask]" in err and "--dask-local" in err


def test_version_and_help_examples(capsys) -> None:  # type: ignore[no-untyped-def]
    import flexjoint
    from flexjoint.cli import main

    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"flexjoint {flexjoint.__version__}"
    with pytest.raises(SystemExit):
        main(["montecarlo", "--help"])
    text = capsys.readouterr().out
    assert "(default 500; an arm 200" in text and "example:" in text
    assert "(default: None)" not in text


def test_listing_and_help_load_no_compiled_kernels() -> None:
    """``flexjoint scenarios`` and ``--help`` import neither numba nor the engines (the
    package exports its names lazily), and the help's controller list is the registry's."""
    check = (
        "import sys, contextlib, io, flexjoint.cli as cli\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert cli.main(['scenarios']) == 0\n"
        "    with contextlib.suppress(SystemExit):\n"
        "        cli.main(['--help'])\n"
        "heavy = [m for m in ('numba', 'scipy', 'control', 'flexjoint.sim') if m in sys.modules]\n"
        "print(heavy)\n"
    )
    command = [sys.executable, "-c", check]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]"
    from flexjoint.cli import BUILT_IN_CONTROLLERS
    from flexjoint.control.registry import CONTROLLER_NAMES

    assert ",".join(CONTROLLER_NAMES) == BUILT_IN_CONTROLLERS


def test_simulate_after_moves_the_metrics_window(capsys) -> None:  # type: ignore[no-untyped-def]
    """``--after 6`` is the window of ``Metrics`` (max |e| and RMS e from 6 s on): the
    JSON says so and holds the Python API's numbers of the same run; the run itself,
    and so every other metric, is the scenario's own."""
    import flexjoint

    assert main(["simulate", "paper-position", "--after", "6", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)["metrics"]
    run = flexjoint.simulate(flexjoint.load_scenario("paper-position"))
    m = run.metrics(after=6.0)
    assert shown["after"] == 6.0
    after = run.t >= 6.0
    assert shown["max_error_after"] == float(np.max(np.abs(run.q - run.q_ref)[after]))
    assert shown["max_error_after"] == m.max_error_after
    assert shown["settling_time"] == m.settling_time


@pytest.mark.parametrize("value", ["-1", "nan", "inf"])
def test_simulate_after_refuses_a_time_that_is_not_one(value: str, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["simulate", "paper-position", "--after", value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--after must be a finite time >= 0 s" in err


@pytest.mark.parametrize(
    ("name", "keys"),
    [
        ("paper-position", ("observer_poles", "feedback_poles")),
        ("position-4096", ("estimator_poles", "feedback_poles")),
    ],
)
def test_design_prints_poles_with_their_unit(name: str, keys: tuple, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["design", name]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    for key in keys:
        assert lines[key].endswith("j rad/s")


def test_a_study_share_is_printed_with_the_digits_that_keep_it_off_100_and_0() -> None:
    # 2 unstable runs of 100,000 must not read "100.0%" (a 100,000-run position-4096 study)
    assert _percent(99_998 / 100_000) == "99.998%"
    assert _percent(2 / 100_000) == "0.002%"
    assert _percent(1.0) == "100.0%" and _percent(0.0) == "0.0%"
    assert _percent(0.656) == "65.6%"  # README's paper-position study: one decimal
