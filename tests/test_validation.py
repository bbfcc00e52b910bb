"""Bad input gets a clear error naming the field and the allowed range."""

from __future__ import annotations

import math
import tomllib
from importlib import resources

import pytest
from hypothesis import given
from hypothesis import strategies as st

import flexjoint
from flexjoint.model import Perturbation, PerturbationMode, PlantParameters, Sinusoid
from flexjoint.scenario_toml import scenario_from_mapping

NOMINAL = dict(m=2.0, L=1.0, I=0.5, J=2.0, K=10.0, g=9.8)
bad_positive = st.one_of(
    st.floats(max_value=0.0), st.just(math.nan), st.just(math.inf), st.just(-math.inf)
)


@given(field=st.sampled_from(["m", "L", "I", "J", "K"]), value=bad_positive)
def test_plant_rejects_non_positive_or_non_finite(field: str, value: float) -> None:
    with pytest.raises(flexjoint.ParameterError, match=rf"^{field} must be a finite"):
        PlantParameters(**{**NOMINAL, field: value})


@given(value=st.one_of(st.floats(max_value=-1e-300), st.just(math.nan)))
def test_negative_gravity_is_rejected(value: float) -> None:
    with pytest.raises(flexjoint.ParameterError, match="g must be a finite number >= 0"):
        PlantParameters(**{**NOMINAL, "g": value})


@given(st.floats(min_value=1e-6, max_value=1e6), st.floats(min_value=1e-6, max_value=1e6))
def test_valid_parameters_are_kept_exactly(m: float, K: float) -> None:
    p = PlantParameters(**{**NOMINAL, "m": m, "K": K})
    assert (p.m, p.K) == (m, K)


def test_perturbation_of_48() -> None:
    """(48): +10 % and Ĵ = m̂ L̂² = 2.2 · 1.1² = 2.662 kg·m²."""
    p = Perturbation(PerturbationMode.RELATIVE, m=0.1, L=0.1, I=0.1, K=0.1, tie_J_to_mL2=True)
    true = p.apply(PlantParameters(**NOMINAL))
    assert pytest.approx(2.662) == true.J and pytest.approx(0.55) == true.I
    assert true.g == 9.8


def test_perturbation_that_makes_a_parameter_non_positive_is_rejected() -> None:
    p = Perturbation(PerturbationMode.ABSOLUTE, K=-10.0)
    with pytest.raises(flexjoint.ParameterError, match="perturbed K must be > 0"):
        p.apply(PlantParameters(**NOMINAL))


def test_disturbance_fields_are_validated() -> None:
    with pytest.raises(flexjoint.ParameterError, match=r"sinusoid\.frequency"):
        Sinusoid(amplitude=1.0, frequency=-1.0)


def _preset(name: str) -> dict:
    text = resources.files("flexjoint.scenarios").joinpath(f"{name}.toml").read_text()
    return tomllib.loads(text)


KEYS = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12)


@given(
    section=st.sampled_from(
        ["plant", "perturbation", "initial_state", "reference", "controller", "metrics"]
    ),
    key=KEYS,
)
def test_unknown_keys_are_rejected_with_their_path(section: str, key: str) -> None:
    data = _preset("paper-position")
    if key in data[section]:
        return
    data[section][key] = 1.0
    with pytest.raises(flexjoint.ScenarioError, match=rf"'{section}\.{key}' is unknown"):
        scenario_from_mapping(data)


@given(value=st.one_of(st.text(max_size=5), st.booleans(), st.lists(st.integers(), max_size=2)))
def test_wrong_types_are_rejected_with_the_expected_type(value: object) -> None:
    data = _preset("paper-position")
    data["plant"]["m"] = value
    with pytest.raises(flexjoint.ScenarioError, match=r"'plant\.m' must be a number"):
        scenario_from_mapping(data)


@given(value=st.floats(max_value=0.0))
def test_out_of_range_values_name_the_table(value: float) -> None:
    data = _preset("paper-position")
    data["controller"]["observer"]["rho"] = value
    with pytest.raises(flexjoint.ScenarioError, match=r"observer\.rho must be a finite number > 0"):
        scenario_from_mapping(data)


def test_unknown_enum_value_lists_the_choices() -> None:
    data = _preset("paper-position")
    data["controller"]["observer"]["weighting"] = "transposed"
    with pytest.raises(flexjoint.ScenarioError, match="must be one of swapped, literal"):
        scenario_from_mapping(data)


def test_code_in_a_scenario_is_never_evaluated() -> None:
    data = _preset("paper-position")
    data["reference"]["value"] = "__import__('os').system('false') or 1.57"
    with pytest.raises(flexjoint.ScenarioError, match="must be a number"):
        scenario_from_mapping(data)


def test_unknown_preset_and_missing_file(tmp_path) -> None:
    with pytest.raises(flexjoint.ScenarioError, match="unknown scenario 'nope'"):
        flexjoint.load_scenario("nope")
    with pytest.raises(flexjoint.ScenarioError, match="cannot read scenario file"):
        flexjoint.load_scenario(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [")
    with pytest.raises(flexjoint.ScenarioError, match="invalid TOML"):
        flexjoint.load_scenario(bad)


def test_presets_load_by_name_and_by_path(tmp_path) -> None:
    assert {"paper-position", "paper-tracking"} <= set(flexjoint.preset_names())
    text = resources.files("flexjoint.scenarios").joinpath("paper-tracking.toml").read_text()
    path = tmp_path / "copy.toml"
    path.write_text(text)
    by_path = flexjoint.load_scenario(path)
    by_name = flexjoint.load_scenario("paper-tracking")
    assert by_path.true_plant == by_name.true_plant
    assert by_path.disturbances.velocity_matrix().tolist() == [[0.4, 0.0], [0.0, 0.6]]
