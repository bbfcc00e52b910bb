"""One result type for a link and an arm: 1-D series for a single link, a joint axis
last for an arm (as python-control squeezes a SISO response and keeps a MIMO one's)."""

from __future__ import annotations

import numpy as np
import pytest

import flexjoint
from flexjoint.analysis.metrics import metrics_from_series
from flexjoint.errors import ParameterError
from flexjoint.sim.dispatch import simulate_batch, simulate_plant
from flexjoint.sim.result import BatchResult, SimulationResult


@pytest.fixture(scope="module")
def arm_run() -> SimulationResult:
    scenario = flexjoint.load_scenario("two-link-position")
    return flexjoint.simulate(scenario)


def test_an_arm_run_is_a_simulation_result_with_a_joint_axis(arm_run: SimulationResult) -> None:
    assert isinstance(arm_run, SimulationResult) and arm_run.joints == 2
    N = arm_run.t.size
    for name in ("q", "theta", "q_dot", "theta_dot", "tau", "delta_tilde", "error"):
        assert getattr(arm_run, name).shape == (N, 2), name
    assert arm_run.reference.shape == (5, N, 2)
    assert len(arm_run.controller_labels) == arm_run.controller_states.shape[1] > 0
    assert arm_run.controller_labels[0].endswith("_1")
    assert arm_run.controller_labels[-1].endswith("_2")


def test_one_joint_of_an_arm_is_its_column(arm_run: SimulationResult) -> None:
    second = arm_run.joint(1)
    assert second.joints == 1
    np.testing.assert_array_equal(second.q, arm_run.q[:, 1])
    np.testing.assert_array_equal(second.q_ref, arm_run.reference[0, :, 1])
    np.testing.assert_array_equal(second.error, arm_run.q[:, 1] - arm_run.reference[0, :, 1])
    # the metrics of a joint are those of its columns, computed as for a single link
    expected = metrics_from_series(arm_run.t, arm_run.q[:, 1], arm_run.theta[:, 1],
                                   arm_run.tau[:, 1], arm_run.reference[0, :, 1])
    assert arm_run.metrics(joint=1).as_dict() == expected.as_dict()
    assert arm_run.joint_metrics()[1].as_dict() == expected.as_dict()


def test_an_arm_needs_the_joint_its_metrics_are_of(arm_run: SimulationResult) -> None:
    with pytest.raises(ParameterError, match=r"2 joints: give joint \(0 to 1\)"):
        arm_run.metrics()
    for bad in (2, -1, 1.0, True):
        with pytest.raises(ParameterError, match=r"joint must be an integer in \[0, 1\]"):
            arm_run.joint(bad)  # type: ignore[arg-type]


def test_a_single_link_keeps_its_shapes() -> None:
    scenario = flexjoint.load_scenario("paper-position")
    run = flexjoint.simulate(scenario)
    assert run.joints == 1 and run.q.ndim == 1 and run.reference.shape == (5, run.t.size)
    assert run.joint(0) is run
    assert [m.as_dict() for m in run.joint_metrics()] == [run.metrics().as_dict()]
    assert list(run.signals())[:7] == ["t", "q", "theta", "q_dot", "theta_dot", "tau", "q_ref"]


def test_an_arm_writes_one_column_a_joint(arm_run: SimulationResult, tmp_path) -> None:
    path = arm_run.to_csv(tmp_path / "arm.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[:5] == ["t", "q_1", "q_2", "theta_1", "theta_2"]
    assert {"tau_1", "tau_2", "q_ref_1", "q_ref_d4_2", "error_2", "delta_tilde_1"} <= set(header)
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    # written with 10 significant digits
    np.testing.assert_allclose(data[:, header.index("q_2")], arm_run.q[:, 1], rtol=1e-9,
                               atol=1e-300)
    frame = arm_run.to_pandas()
    assert list(frame.columns) == header


def test_a_refused_arm_keeps_the_joint_axis() -> None:
    refused = SimulationResult.refused("no", "arm", joints=3)
    assert refused.joints == 3 and refused.q.shape == (0, 3)
    assert refused.reference.shape == (5, 0, 3) and refused.status is flexjoint.Status.REFUSED


def test_figures_draw_a_column_a_joint(arm_run: SimulationResult) -> None:
    figure = arm_run.plot()
    assert len(figure.axes) == 3 * 2
    assert figure.axes[1].get_title(loc="left").startswith("joint 2")
    html = arm_run._repr_html_()
    assert "joint 1" in html and "joint 2" in html


def test_an_arm_batch_has_the_joint_axis_and_its_rows_metrics() -> None:
    scenario = flexjoint.load_scenario("two-link-position")
    from flexjoint.control.arm_eid import arm_eid_controller
    from flexjoint.sim.arm import simulate_arm, simulate_arm_batch
    from flexjoint.sim.arm_dispatch import arm_run_options

    arms = [scenario.arm, scenario.arm_box.plant(scenario.arm, {"stiffness_2": -0.2})]
    controller = arm_eid_controller(scenario.arm_design)
    options = arm_run_options(scenario)
    parts = (controller, scenario.references, scenario.joint_disturbances, scenario.initial_states,
             options)
    batch = simulate_arm_batch(arms, *parts)
    assert isinstance(batch, BatchResult) and batch.joints == 2
    assert batch.q.shape == (2, batch.t.size, 2) and batch.q_ref.shape == (batch.t.size, 2)
    single = simulate_arm(arms[1], *parts)
    np.testing.assert_array_equal(batch.q[1], single.q)
    # the rows' integrals (IAE, ISE, ...) are summed along the runs at once: the order of
    # a 20,001-sample sum differs, so they agree to its rounding bound N·u ≈ 2.2e-12
    for got, own in ((batch.metrics(1, joint=0), single.metrics(joint=0)),
                     (batch.all_metrics(joint=1)[1], single.metrics(joint=1))):
        assert got.as_dict() == pytest.approx(own.as_dict(), rel=2.2e-12)
    with pytest.raises(ParameterError, match="2 joints: give joint"):
        batch.all_metrics()
    assert len(batch.plot().axes) == 3 * 2


def test_an_arm_study_report_draws_each_joint_and_its_worst() -> None:
    # a hand-made table of three runs on two joints: the figures' data is read from it
    import pandas as pd

    from flexjoint.analysis.montecarlo import Study
    from flexjoint.report.montecarlo import histograms_figure, worst_metric

    scenario = flexjoint.load_scenario("two-link-position")
    table = pd.DataFrame({
        "run": [0, 1, 2], "status": ["ok"] * 3, "meets_spec": [True, False, True],
        **{f"drawn_{k}_{i}": [0.0, 0.1, -0.1] for k in scenario.arm_box for i in (1, 2)},
        "settling_time_1": [1.0, np.nan, 2.0], "settling_time_2": [1.5, 0.5, 1.0],
        "max_error_after_1": [0.01, 0.03, 0.02], "max_error_after_2": [0.02, 0.01, 0.04],
        "peak_torque_1": [10.0, 20.0, 30.0], "peak_torque_2": [5.0, 6.0, 7.0],
    })
    study = Study(scenario, 3)
    name, worst = worst_metric(table, study)
    # a set-point specification limits the settling time: the worst joint's, never = inf
    assert scenario.specification.settling_time is not None and name == "settling_time"
    np.testing.assert_array_equal(worst, [1.5, np.inf, 2.0])
    figure = histograms_figure(table, study)
    assert len(figure.axes) == 2 * 3
    assert figure.axes[3].get_title().startswith("joint 2: 2% settling time")
    # joint 1's settling histogram counts the run that never settled
    assert "(1 never/undefined)" in figure.axes[0].get_title()


@pytest.mark.parametrize("preset", ["two-link-position", "two-link-4096"])
def test_simulate_batch_and_simulate_plant_take_an_arm(preset: str) -> None:
    # the public batch entry runs an arm on the scenario's own engine (continuous, or the
    # digital loop on its encoders); each row is simulate_plant's single run, bit for bit
    import dataclasses

    scenario = dataclasses.replace(flexjoint.load_scenario(preset), duration=1.0)
    arms = [scenario.arm, scenario.arm_box.plant(scenario.arm, {"stiffness_1": -0.2})]
    step = scenario.sample_time or scenario.output_step
    batch = simulate_batch(scenario, arms, record_step=step)
    assert batch.joints == 2 and batch.ok.all()
    for r, arm in enumerate(arms):
        single = simulate_plant(scenario, arm)
        assert int(batch.n_valid[r]) == single.t.size
        np.testing.assert_array_equal(batch.q[r], single.q)
        np.testing.assert_array_equal(batch.tau[r], single.tau)
    np.testing.assert_array_equal(batch.q_ref, single.q_ref)
    # recorded every fifth node: the same values at those nodes
    coarse = simulate_batch(scenario, arms, record_step=5 * step)
    np.testing.assert_array_equal(coarse.q, batch.q[:, ::5])
    np.testing.assert_array_equal(coarse.t, batch.t[::5])
    assert list(coarse.n_valid) == [(int(v) - 1) // 5 + 1 for v in batch.n_valid]


def test_batch_entries_refuse_plants_of_the_other_kind() -> None:
    arm = flexjoint.load_scenario("two-link-position")
    link = flexjoint.load_scenario("paper-position")
    with pytest.raises(ParameterError, match="ArmParameters of 2 links"):
        simulate_batch(arm, [link.plant])
    with pytest.raises(ParameterError, match="per-joint disturbances on every arm"):
        simulate_batch(arm, [arm.arm], [flexjoint.Disturbances()])
    with pytest.raises(ParameterError, match="at least one plant"):
        simulate_batch(arm, [])
    with pytest.raises(ParameterError, match="PlantParameters for a single-link scenario"):
        simulate_batch(link, [arm.arm])
    with pytest.raises(ParameterError, match="PlantParameters for a single-link scenario"):
        simulate_plant(link, arm.arm)
