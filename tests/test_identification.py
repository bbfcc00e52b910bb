"""flexjoint identify on logs made independently of flexjoint (tests/rig_log.py: the
plant with viscous and Coulomb friction and a torque offset, a motor PD on a
multisine, 4096-count encoders at 1 kHz). The bars are the issue's: J, I, K and mgL
within 2 % of the truth, friction within 20 %, the truth inside the written box."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from rig_log import TRUE, make_log, write_log

from flexjoint import cli

GRAVITY = 9.8  # position-4096's g


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rig") / "rig.csv"
    write_log(path, make_log(duration=20.0))
    return path


def _identified(log: Path, out: Path, *extra: str) -> dict:
    assert cli.main(["identify", str(log), "--out", str(out), *extra]) == 0
    return json.loads((out / "identification.json").read_text(encoding="utf-8"))


def _check_accuracy(data: dict) -> None:
    values = {k: v["value"] for k, v in data["parameters"].items()}
    for name in ("J", "I", "K", "mgL"):
        assert values[name] == pytest.approx(TRUE[name], rel=0.02), name
    for name in ("b_link", "b_motor", "coulomb_motor"):
        assert values[name] == pytest.approx(TRUE[name], rel=0.2), name


def test_identifies_the_rig_and_writes_a_certified_scenario(rig: Path, tmp_path: Path) -> None:
    data = _identified(rig, tmp_path)
    _check_accuracy(data)
    assert data["condition_number"] < 1e3 and data["samples"] > 19000
    assert set(data["parameters"]["K"]) == {"value", "std", "unit"}
    plant = tomllib.loads((tmp_path / "plant.toml").read_text(encoding="utf-8"))
    box, model = plant["uncertainty"], plant["plant"]
    assert model["m"] * model["g"] * model["L"] == pytest.approx(
        data["parameters"]["mgL"]["value"], rel=1e-12)
    # the truth inside the written box
    for key, truth in (("J", TRUE["J"]), ("I", TRUE["I"]), ("K", TRUE["K"]),
                       ("m", TRUE["mgL"] / (GRAVITY * model["L"]))):
        assert abs(truth / model[key] - 1.0) <= box[key], key
    assert plant["friction"]["b_motor"] == pytest.approx(data["parameters"]["b_motor"]["value"])
    assert plant["disturbance"]["motor"][0]["value"] == pytest.approx(
        data["parameters"]["tau_offset"]["value"])
    # the true friction inside the written box's factors
    for name, scale in (("b_link", "viscous_scale"), ("b_motor", "viscous_scale"),
                        ("coulomb_motor", "coulomb_scale")):
        assert abs(TRUE[name] / plant["friction"][name] - 1.0) <= box[scale], name
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert "data:image/png;base64," in html and "coulomb_motor" in html
    assert cli.main(["design", str(tmp_path / "plant.toml")]) == 0


def test_another_experiment_gives_the_same_model(tmp_path: Path) -> None:
    # another multisine, stiffer PD gains and a torque limit that clips: the identifier
    # does not depend on one excitation
    log = make_log(duration=20.0, frequencies=(0.15, 0.35, 0.6, 1.1, 1.6, 2.3), amplitude=1.0,
                   kp=80.0, kd=4.0, limit=25.0, seed=3)
    assert np.mean(np.abs(log["tau"]) >= 25.0) > 0.001  # the limit acts
    path = tmp_path / "other.csv"
    write_log(path, log, names=("time", "link", "motor", "torque"))
    _check_accuracy(_identified(path, tmp_path / "out", "--columns",
                                "t=time,q=link,theta=motor,tau=torque"))


def test_degrees_and_counts_read_as_radians(rig: Path, tmp_path: Path) -> None:
    data = np.loadtxt(rig, delimiter=",", skiprows=1)
    counts = data.copy()
    counts[:, 1:3] = np.round(data[:, 1:3] / (2 * np.pi) * 4096)
    path = tmp_path / "counts.csv"
    np.savetxt(path, counts, delimiter=",", header="t,q,theta,tau", comments="", fmt="%.10g")
    result = _identified(path, tmp_path / "out", "--units", "counts",
                         "--counts-per-revolution", "4096")
    _check_accuracy(result)


BAD = [
    (b"t,q,theta,tau\n0,0,0,\xff\n", "not UTF-8"),
    (b"t,q,tau\n0,0,0\n0.001,0,0\n", "no column 'theta'"),
    (b"t,q,theta,tau\n0,0,0,0\n0.001,0,0,nan\n", "row 3, column 'tau': nan is not finite"),
    (b"t,q,theta,tau\n0,0,0,0\n0.001,0,0,0\n0.001,0,0,0\n", "row 4, column 't': time does"),
    (b"t,q,theta,tau\n0,0,0,0\n0.001,0,0,0\n0.002,0,0,0\n0.0035,0,0,0\n",
     "row 5, column 't': interval"),
    (b"t,q,theta,tau\n0,0,0,0\n0.001,x,0,0\n", "row 3, column 'q': 'x' is not a number"),
    ("t,q,theta,tau\n" + "".join(f"{k * 1e-3},0,0,0\n" for k in range(100)),
     "fewer than 32"),
]


@pytest.mark.parametrize(("content", "message"), BAD, ids=[m for _, m in BAD])
def test_bad_logs_are_refused_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          content: bytes | str, message: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_bytes(content.encode() if isinstance(content, str) else content)
    out = tmp_path / "out"
    assert cli.main(["identify", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_a_log_without_excitation_names_the_parameter(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the joint held at rest: nothing moves, so no parameter but the offset is excited
    t = np.arange(2000) * 1e-3
    path = tmp_path / "still.csv"
    np.savetxt(path, np.column_stack([t, np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)]),
               delimiter=",", header="t,q,theta,tau", comments="")
    assert cli.main(["identify", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "does not excite J" in err and not (tmp_path / "out").exists()


def test_bad_options_are_refused(rig: Path, tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    for extra, message in ((["--units", "counts"], "--counts-per-revolution"),
                           (["--columns", "q"], "NAME=HEADER"),
                           (["--columns", "x=q"], "--columns maps x"),
                           (["--gravity", "-1"], "--gravity must be a positive"),
                           (["--like", "no-such-preset"], "no-such-preset")):
        assert cli.main(["identify", str(rig), "--out", str(tmp_path / "o"), *extra]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
