"""One Scenario type for a link and an arm: the joint-axis views, the per-joint fields
of an arm built in Python, and what one kind asks of the other."""

from __future__ import annotations

import dataclasses

import pytest

import flexjoint
from flexjoint.errors import ParameterError, ScenarioError
from flexjoint.model.arm import ArmParameters


def test_a_link_is_the_one_joint_case_of_the_joint_axis_views() -> None:
    link = flexjoint.load_scenario("paper-position")
    assert (link.n, link.is_arm) == (1, False)
    assert link.references == (link.reference,)
    assert link.initial_states == (link.initial_state,)
    assert link.joint_disturbances == (link.disturbances,)
    # the one-link arm of the link: the same (3)-(4) (ArmParameters.from_single_link)
    assert link.arm == ArmParameters.from_single_link(link.nominal)
    assert link.true_arm == ArmParameters.from_single_link(link.true_plant)
    assert link.sample_time is None
    assert flexjoint.load_scenario("position-4096").sample_time == 1e-3


def test_an_arm_built_in_python_broadcasts_shared_entries() -> None:
    preset = flexjoint.load_scenario("two-link-position")
    built = flexjoint.Scenario(
        plant=preset.arm,
        reference=preset.reference,
        controller=preset.controller[0],  # one settings object: every joint's
        name=preset.name,
        description=preset.description,
        perturbation=preset.perturbation,
        initial_state=preset.initial_state,
        disturbances=preset.disturbances,
        duration=preset.duration,
        uncertainty=preset.arm_box,
        specification=preset.specification,
        metrics_after=preset.metrics_after,
    )
    assert built.n == 2 and built.is_arm
    assert built.controller == (preset.controller[0],) * 2
    assert built == preset  # the preset shares one [controller] table too
    assert hash(built) == hash(preset)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"reference": (flexjoint.SetPoint(0.1),)}, r"Scenario.reference must hold one entry "
                                                     r"per joint \(2 joints\), got 1"),
        ({"initial_state": ("rest", "rest")}, r"Scenario.initial_state\[0\] must be "
                                              "InitialState"),
        ({"controller": flexjoint.PDSettings()}, r"Scenario.controller\[0\] must be EIDSettings"),
        ({"perturbation": flexjoint.Perturbation(K=0.1)}, "must be ArmPerturbation"),
        ({"uncertainty": {"spring": 0.1}}, "uncertainty.spring is not an arm parameter"),
        ({"uncertainty": {"mass": 1.5}}, "uncertainty.mass"),
        ({"derivatives": "kalman"}, "Scenario.derivatives must be KalmanWeights"),
        ({"actuator": "dc-motor"}, "Scenario.actuator must be ActuatorDynamics"),
        ({"digital": 1e-3}, "Scenario.digital must be DigitalSettings or None"),
    ],
)
def test_an_arms_per_joint_fields_are_checked(change: dict, message: str) -> None:
    with pytest.raises(ParameterError, match=message):  # ScenarioError is one
        dataclasses.replace(flexjoint.load_scenario("two-link-position"), **change)


def test_what_one_kind_has_is_asked_of_the_other_with_a_pointer() -> None:
    arm = flexjoint.load_scenario("two-link-position")
    link = flexjoint.load_scenario("paper-position")
    for attribute, pointer in (("nominal", "Scenario.arm"), ("true_plant", "Scenario.true_arm"),
                               ("design", "Scenario.arm_design"),
                               ("uncertainty_set", "Scenario.arm_box")):
        with pytest.raises(ScenarioError, match=f"arm of 2 joints.*{pointer}"):
            getattr(arm, attribute)
    with pytest.raises(ScenarioError, match=r"single link: its box is Scenario\.uncertainty"):
        link.arm_box  # noqa: B018 - the property raises
    with pytest.raises(ScenarioError, match="belongs to an arm"):
        dataclasses.replace(link, derivatives=flexjoint.KalmanWeights(4.4e-4, 3e3, 50.0))


def _arm_file(tmp_path, edit) -> str:
    import tomli_w

    from flexjoint._io import parse_toml
    from flexjoint.scenario_files import read_scenario_text

    data = parse_toml(*read_scenario_text("two-link-4096"))
    edit(data)
    path = tmp_path / "arm.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return str(path)


def test_an_arm_file_reads_the_shared_tables_as_a_link_file_does(tmp_path) -> None:
    def edit(data: dict) -> None:
        data["controller"]["discretization"] = "tustin"
        data["controller"]["allow_uncertified"] = True
        data["solver"] = {"state_bound": 50.0}

    scenario = flexjoint.load_scenario(_arm_file(tmp_path, edit))
    assert scenario.digital is not None
    assert scenario.digital.discretization is flexjoint.Discretization.TUSTIN
    assert scenario.digital.computation_delay and scenario.allow_uncertified
    assert scenario.solver.state_bound == 50.0
    # without the key: the first discretisation that works, chosen when built
    assert flexjoint.load_scenario("two-link-4096").digital.discretization is None


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.setdefault("actuator", {}).update(time_constant=1e-3),
         "an arm's drive dynamics are its DC motor"),
        (lambda d: d["controller"].update(anti_windup="conditional"),
         "an arm's converter \\(15\\) mixes every joint's estimate"),
        (lambda d: d["controller"].pop("sample_time"),
         "'controller.computation_delay' needs 'controller.sample_time'"),
    ],
)
def test_what_an_arm_does_not_model_is_refused_naming_the_key(tmp_path, edit, message) -> None:
    with pytest.raises(ScenarioError, match=message):
        flexjoint.load_scenario(_arm_file(tmp_path, edit))


def test_an_arm_honours_its_measurement_bound_in_step_and_in_c(tmp_path) -> None:
    # [controller] measurement_bound as on a link: a reading of 5 rad is corrupt at a
    # 2 rad bound (replaced and counted), good at the default 1000 rad
    from flexjoint.export.arm_c_source import arm_controller_model

    def bounded(data: dict) -> None:
        data["controller"]["measurement_bound"] = 2.0

    counts = []
    for scenario in (flexjoint.load_scenario(_arm_file(tmp_path, bounded)),
                     flexjoint.load_scenario("two-link-4096")):
        ctrl = flexjoint.digital_controller(scenario)
        ctrl.reset([0.2, 0.1], [0.2, 0.1])
        ctrl.step([0.2, 0.1], [0.2, 0.1])
        ctrl.step([5.0, 0.1], [0.2, 0.1])
        counts.append(ctrl.replaced_readings)
        assert arm_controller_model(ctrl).measurement_bound == (
            scenario.digital.measurement_bound)
    assert counts == [1, 0]
