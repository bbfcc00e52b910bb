"""The public API: a scenario built in Python from ``flexjoint`` names only equals the
preset read from its TOML file; omitted parts take the dataclasses' defaults; wrong
types are refused naming the field."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import flexjoint


def _box(centre: float, spread: float = 0.2) -> tuple[float, float]:
    """A relative ``[uncertainty]`` entry as the file reader turns it into bounds."""
    return (centre * (1 - spread), centre * (1 + spread))


def paper_position_in_python() -> flexjoint.Scenario:
    """``paper-position.toml`` written with flexjoint names: (48)-(51) of the paper."""
    plant = flexjoint.PlantParameters(m=2.0, L=1.0, I=0.5, J=2.0, K=10.0, g=9.8)
    return flexjoint.Scenario(
        plant=plant,
        reference=flexjoint.SetPoint(math.pi / 2),
        controller=flexjoint.EIDSettings(
            gamma=300.0,
            observer=flexjoint.ObserverWeights(rho=1e6),
            feedback=flexjoint.FeedbackWeights(q2=150.0),
            lowpass=flexjoint.LowPassFilter(time_constant=0.03),
        ),
        name="paper-position",
        description="Position control, q: 0 -> pi/2, 10 % perturbed plant, (48)-(51), Fig. 4",
        perturbation=flexjoint.Perturbation(m=0.1, L=0.1, I=0.1, K=0.1, tie_J_to_mL2=True),
        disturbances=flexjoint.Disturbances(
            link=flexjoint.Sum((flexjoint.Sinusoid(amplitude=0.2, frequency=1.0),)),
            motor=flexjoint.Sum((flexjoint.Sinusoid(amplitude=0.1, frequency=2.0),)),
        ),
        solver=flexjoint.SolverOptions(step=0.04),
        uncertainty=flexjoint.UncertaintySet(
            m=_box(2.0), L=_box(1.0), I=_box(0.5), J=_box(2.0), K=_box(10.0)
        ),
        specification=flexjoint.Specification(settling_time=6.0),
    )


def test_python_scenario_equals_the_preset_and_runs_the_same(
    position: flexjoint.Scenario, position_run: flexjoint.SimulationResult
) -> None:
    built = paper_position_in_python()
    assert built == position
    run = flexjoint.simulate(built)
    np.testing.assert_array_equal(run.q, position_run.q)  # same data, same engine: bit-equal


def test_omitted_parts_take_the_dataclass_defaults(tmp_path: Path) -> None:
    """A file with only the required tables equals ``Scenario`` with only the required
    arguments: the defaults live in one place, the dataclasses."""
    path = tmp_path / "minimal.toml"
    path.write_text(
        'name = "minimal"\n[plant]\nm = 2.0\nL = 1.0\nI = 0.5\nJ = 2.0\nK = 10.0\n'
        '[reference]\ntype = "setpoint"\nvalue = 1.0\n[controller]\ntype = "pd"\n',
        encoding="utf-8",
    )
    built = flexjoint.Scenario(
        plant=flexjoint.PlantParameters(m=2.0, L=1.0, I=0.5, J=2.0, K=10.0),
        reference=flexjoint.SetPoint(1.0),
        controller=flexjoint.PDSettings(),
        name="minimal",
    )
    assert flexjoint.load_scenario(path) == built
    assert built.duration == 20.0 and built.solver.state_bound == 1e6


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("controller", "eid", "Scenario.controller must be the settings of a registered"),
        ("plant", {"m": 2.0}, "Scenario.plant must be PlantParameters or ArmParameters, got dict"),
        ("reference", 1.57, "Scenario.reference must be Reference, got float"),
        ("duration", "20", "Scenario.duration must be a number, got str"),
        ("digital", 1e-3, "Scenario.digital must be DigitalSettings or None"),
    ],
)
def test_wrong_types_name_the_field(field: str, value: object, message: str) -> None:
    arguments: dict[str, object] = {
        "plant": flexjoint.PlantParameters(m=2.0, L=1.0, I=0.5, J=2.0, K=10.0),
        "reference": flexjoint.SetPoint(1.0),
        "controller": flexjoint.PDSettings(),
        field: value,
    }
    with pytest.raises(flexjoint.ScenarioError, match=message):
        flexjoint.Scenario(**arguments)  # type: ignore[arg-type]


def test_every_exported_name_exists() -> None:
    assert sorted(flexjoint.__all__) == sorted(set(flexjoint.__all__))
    for name in flexjoint.__all__:
        assert getattr(flexjoint, name) is not None
