"""flexjoint excite: the experiment it designs, run by flexjoint simulate on the
scenario's perturbed plant (its digital loop, delay, 4096-count encoders and
disturbances), is identified to the issue's bars: J, I, K, mgL within 2 % of the
true plant. The multisine's derivatives against central differences."""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import flexjoint
from flexjoint import cli
from flexjoint.errors import ParameterError
from flexjoint.model.friction import Friction
from flexjoint.model.params import Perturbation, PerturbationMode


def test_multisine_derivatives_are_the_derivatives() -> None:
    # central differences of step 1e-5 s: truncation ~ h² f''' / 6, rounding ~ eps/h;
    # both below 1e-7 of each derivative's peak here
    reference = flexjoint.Multisine(amplitude=0.3, lowest=0.1, highest=3.0, tones=8,
                                    offset=0.2, fade_in=2.0)
    t = np.linspace(0.0, 6.0, 601)
    values = reference.evaluate(t)
    h = 1e-5
    for k in range(4):
        rate = (reference.evaluate(t + h)[k] - reference.evaluate(t - h)[k]) / (2 * h)
        assert np.max(np.abs(rate - values[k + 1])) <= 1e-7 * np.max(np.abs(values[k + 1]))
    np.testing.assert_allclose(reference.evaluate(0.0).ravel(), [0.2, 0, 0, 0, 0], atol=1e-15)
    plain = flexjoint.Multisine(amplitude=0.3, lowest=0.1, highest=3.0, tones=8)
    late = np.linspace(2.5, 40.0, 4001)  # after the fade-in the two agree
    np.testing.assert_allclose(reference.evaluate(late)[0] - 0.2, plain.evaluate(late)[0],
                               atol=1e-12)
    # the RMS over many periods of the slowest tone approaches the stated one
    long = np.linspace(0.0, 400.0, 400001)
    assert np.sqrt(np.mean(plain.evaluate(long)[0] ** 2)) == pytest.approx(0.3, rel=0.02)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"amplitude": 0.0}, "reference.amplitude"),
    ({"highest": 0.05}, "reference.highest"),
    ({"tones": 0}, "reference.tones"),
    ({"fade_in": -1.0}, "reference.fade_in"),
])
def test_bad_multisines_are_refused(kwargs: dict, message: str) -> None:
    fields = {"amplitude": 0.3, "lowest": 0.1, "highest": 3.0} | kwargs
    with pytest.raises(ParameterError, match=message):
        flexjoint.Multisine(**fields)


@pytest.fixture(scope="module")
def experiment(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("excite") / "experiment"
    assert cli.main(["excite", "position-4096", "--out", str(out), "--duration", "20"]) == 0
    return out


def test_excite_writes_a_safe_experiment(experiment: Path) -> None:
    summary = json.loads((experiment / "excite.json").read_text(encoding="utf-8"))
    assert summary["margins"]["phase_margin_deg"] >= 45.0
    assert summary["nominal_run"]["peak_torque"] <= 0.8 * 50.0
    assert summary["condition_number"] < 1e4
    reference = np.loadtxt(experiment / "reference.csv", delimiter=",", skiprows=1)
    assert reference.shape == (20001, 6)
    assert (experiment / "pd" / "flexjoint_controller.c").stat().st_size > 0
    data = tomllib.loads((experiment / "experiment.toml").read_text(encoding="utf-8"))
    assert data["reference"]["type"] == "multisine" and data["controller"]["type"] == "pd"
    assert data["controller"]["sample_time"] == 1e-3  # the scenario's digital loop


RIG_FRICTION = {"b_link": 0.3, "b_motor": 0.2, "coulomb_motor": 0.5}
"""The rig's friction, which the engines simulate and the designs do not know."""


def test_the_experiment_identifies_the_true_plant(experiment: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    with_friction = tmp_path / "experiment.toml"
    with_friction.write_text(
        (experiment / "experiment.toml").read_text(encoding="utf-8")
        + "\n[friction]\n" + "".join(f"{k} = {v}\n" for k, v in RIG_FRICTION.items()),
        encoding="utf-8",
    )
    assert cli.main(["simulate", str(with_friction), "--out", str(run)]) == 0
    assert cli.main(["identify", str(run / "timeseries.csv"), "--columns",
                     "q=q_measured,theta=theta_measured", "--out", str(tmp_path / "id")]) == 0
    found = json.loads((tmp_path / "id" / "identification.json").read_text(encoding="utf-8"))
    rig = flexjoint.load_scenario("position-4096")
    truth = rig.true_plant
    for name, value in (("J", truth.J), ("I", truth.I), ("K", truth.K), ("mgL", truth.mgL)):
        assert found["parameters"][name]["value"] == pytest.approx(value, rel=0.02), name
    for name, value in RIG_FRICTION.items():
        assert found["parameters"][name]["value"] == pytest.approx(value, rel=0.2), name
    # the design of the identified plant.toml meets its specification on the true plant,
    # its encoders, friction and the rig's disturbances (an absolute perturbation:
    # truth − model)
    identified = flexjoint.load_scenario(tmp_path / "id" / "plant.toml")
    model = identified.nominal
    on_truth = dataclasses.replace(
        identified, disturbances=Friction(**RIG_FRICTION).added_to(rig.disturbances),
        perturbation=Perturbation(PerturbationMode.ABSOLUTE, m=truth.m - model.m,
                                  L=truth.L - model.L, I=truth.I - model.I,
                                  J=truth.J - model.J, K=truth.K - model.K))
    assert on_truth.true_plant.mgL == pytest.approx(truth.mgL, rel=1e-12)
    result = flexjoint.simulate(on_truth)
    metrics = result.metrics(after=on_truth.metrics_after)
    assert result.ok and identified.specification.met_by(
        metrics.settling_time, metrics.max_error_after, metrics.peak_torque)


def test_excite_refuses_what_it_cannot_serve(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    for args, message in (
        (["two-link-4096"], "an arm's joints are identified one at a time"),
        (["position-4096", "--duration", "1"], "--duration must lie in [5, 600] s"),
        (["position-4096", "--amplitude", "-0.1"], "--amplitude must be a positive"),
    ):
        assert cli.main(["excite", *args, "--out", str(tmp_path / "x")]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "file").write_text("x")
    assert cli.main(["excite", "position-4096", "--out", str(tmp_path / "full")]) == 2
    assert "not an empty directory" in capsys.readouterr().err
