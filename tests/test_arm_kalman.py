"""The arm's EID on Kalman derivatives (``[controller] derivatives = "kalman"``)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

import flexjoint
from flexjoint._io import parse_toml
from flexjoint.arm_scenario_toml import arm_scenario_from_mapping
from flexjoint.control.arm_base import ArmLaw
from flexjoint.control.arm_eid import arm_eid_controller
from flexjoint.errors import DesignError, ScenarioError
from flexjoint.model.arm_dynamics import link_accelerations
from flexjoint.scenario_files import read_scenario_text
from flexjoint.sim.arm import simulate_arm
from flexjoint.sim.arm_dispatch import arm_run_options
from flexjoint.sim.parts import RunOptions

PRESET = "two-link-kalman"


def _data() -> dict:
    text, source = read_scenario_text(PRESET)
    return copy.deepcopy(parse_toml(text, source))


def test_link_jerk_is_the_rate_of_the_link_acceleration() -> None:
    # reference: central differences (step 1e-6 s, error ~1e-9 on O(10-100) rates) of
    # a(q, θ) = M⁻¹(K(θ − q) − g) along q + t q̇, θ + t θ̇, the velocities the Kalman
    # filters report
    scenario = flexjoint.load_scenario(PRESET)
    controller = arm_eid_controller(scenario.arm_design)
    assert controller.law is ArmLaw.KALMAN_CONVERTER
    arm, n = scenario.arm, scenario.n
    H, G, Ic = arm.dynamics_coefficients()
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, theta, q1, theta1 = rng.uniform(-1.5, 1.5, size=(4, n))
        x = np.zeros(controller.state_size)
        X = x.reshape(n, controller.chain_states)
        X[:, 2], X[:, 3] = q1, theta1  # q̇̂, θ̇̂

        def a(t: float, q=q, theta=theta, q1=q1, theta1=theta1) -> np.ndarray:
            qt, tht = q + t * q1, theta + t * theta1
            return link_accelerations(qt, np.zeros(n), arm.stiffness * (tht - qt), H, G, Ic, arm.g)

        acc, jerk = controller.link_features(q, theta, x)
        np.testing.assert_allclose(acc, a(0.0), rtol=1e-14, atol=1e-12)
        np.testing.assert_allclose(jerk, (a(1e-6) - a(-1e-6)) / 2e-6, rtol=1e-7, atol=1e-7)


def test_kalman_derivatives_pass_the_coupled_loop_check() -> None:
    # per-joint Kalman EID with its linear law fails this check at every point (+15 to +17
    # 1/s, test_arm_control); with the derivatives feeding the converter the nominal loop
    # is decoupled and every frozen point is stable
    verdict = flexjoint.load_scenario(PRESET).coupled_check
    assert verdict.unstable_fraction == 0.0 and verdict.largest_real_part < 0.0


def test_preset_tracks_and_the_estimate_cuts_the_error() -> None:
    # the tracker's start transient (two-link-tracking: 90 N·m on joint 1) is gone: the
    # Kalman filters start at the readings and differentiate nothing
    scenario = flexjoint.load_scenario(PRESET)
    result = flexjoint.simulate(scenario)
    without = simulate_arm(
        scenario.true_arm,
        arm_eid_controller(scenario.arm_design, False),
        scenario.references,
        scenario.joint_disturbances,
        scenario.initial_states,
        RunOptions(scenario.duration, scenario.output_step),
    )
    with_estimate = [m.max_error_after for m in result.joint_metrics()]
    no_estimate = [m.max_error_after for m in without.joint_metrics()]
    assert max(with_estimate) < 0.03
    assert all(b >= 5.0 * a for a, b in zip(with_estimate, no_estimate, strict=True))
    assert np.max(np.abs(result.tau)) < 30.0
    tracker = flexjoint.simulate(flexjoint.load_scenario("two-link-tracking"))
    assert np.max(np.abs(tracker.tau)) > 80.0


def test_engine_matches_an_independent_stiff_solve() -> None:
    # as for the tracker (test_arm_control): the loop in numpy, LSODA at rtol 1e-10; RK4 at
    # the automatic step is within 1e-8 rad over the first second
    from arm_loop_numpy import closed_loop_rhs
    from scipy.integrate import solve_ivp

    scenario = flexjoint.load_scenario(PRESET)
    controller = arm_eid_controller(scenario.arm_design)
    n = scenario.n
    duration = 1.0
    result = simulate_arm(
        scenario.true_arm,
        controller,
        scenario.references,
        scenario.joint_disturbances,
        scenario.initial_states,
        RunOptions(duration, scenario.output_step),
    )
    plant0 = np.array([s.as_array() for s in scenario.initial_states]).T.ravel()
    x0 = np.concatenate([plant0, result.controller_states[0]])
    sol = solve_ivp(
        closed_loop_rhs(scenario, controller),
        (0.0, duration),
        x0,
        method="LSODA",
        rtol=1e-10,
        atol=1e-10,
        t_eval=result.t,
    )
    assert sol.success
    assert np.max(np.abs(sol.y[:n].T - result.q)) < 1e-8


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda c: c.update(derivatives="spline"), "controller.derivatives' must be one of"),
        (lambda c: c.pop("kalman"), "controller.kalman' is required"),
        (lambda c: c.update(estimator="observer"), 'needs estimator = "tracker"'),
        (lambda c: c["kalman"].update(sample_time=-1.0), "kalman.sample_time"),
        (lambda c: c["kalman"].pop("sample_time"), "sample_time"),
    ],
)
def test_bad_kalman_derivative_settings_name_the_key(edit, message: str) -> None:
    data = _data()
    edit(data["controller"])
    with pytest.raises((ScenarioError, flexjoint.errors.ParameterError), match=message):
        arm_scenario_from_mapping(data, "test").arm_design  # noqa: B018 - designs on access


def test_digital_kalman_derivatives_follow_the_continuous_loop() -> None:
    # the features a, j evaluated at each sample and held, like the torque: foh at 1 ms
    # within 1e-3 rad of the continuous loop (measured 3.8e-4 rad; 8.4e-4 at 2 ms)
    from flexjoint.sim.arm_sampled import simulate_arm_sampled

    scenario = flexjoint.load_scenario(PRESET)
    digital = flexjoint.digital_controller(scenario, 1e-3)
    assert digital.discrete.method.value == "foh"
    sampled = simulate_arm_sampled(
        scenario.true_arm, digital, scenario.joint_disturbances, scenario.initial_states,
        arm_run_options(scenario),
    )
    continuous = flexjoint.simulate(scenario)
    assert sampled.ok
    assert np.max(np.abs(sampled.q - continuous.q)) < 1e-3


def test_sampled_check_refuses_where_the_forced_loop_diverges() -> None:
    # at 16 ms foh and zoh are unstable at every frozen point (tustin does not apply: the
    # Kalman filters read their own torque), and a forced foh run diverges before 6 s
    from flexjoint.control.discretize import Discretization
    from flexjoint.sim.arm_digital_build import arm_digital_controller
    from flexjoint.sim.arm_sampled import simulate_arm_sampled

    scenario = flexjoint.load_scenario(PRESET)
    with pytest.raises(DesignError, match="cannot work"):
        flexjoint.digital_controller(scenario, 16e-3)
    forced = arm_digital_controller(scenario, 16e-3, Discretization.FOH, allow_unworkable=True)
    run = simulate_arm_sampled(
        scenario.true_arm, forced, scenario.joint_disturbances, scenario.initial_states,
        arm_run_options(scenario),
    )
    assert not run.ok


def _variant(preset: str, edit) -> flexjoint.Scenario:
    text, source = read_scenario_text(preset)
    data = parse_toml(text, source)
    edit(data)
    return arm_scenario_from_mapping(data, "test")


def _variant_file(tmp_path, preset: str, edit):  # type: ignore[no-untyped-def]
    """``preset`` edited by ``edit`` and written as a scenario file; its path."""
    import tomli_w

    data = parse_toml(*read_scenario_text(preset))
    edit(data)
    path = tmp_path / f"{preset}-variant.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


def test_on_4096_count_encoders_kalman_derivatives_work_and_the_tracker_chatters() -> None:
    # two-link-4096: 1 kHz, one-sample delay, every angle quantised to 2π/4096. Torque
    # noise (RMS about a 50 ms moving average) after 5 s: 0 with exact readings, measured
    # 6.6 / 2.3 N·m quantised, and 1014 / 317 N·m with the tracker (13)
    from flexjoint.report.run import simulation_run

    def tracker(data: dict) -> None:  # two-link-tracking's controller
        for key in ("derivatives", "kalman"):
            data["controller"].pop(key)
        data["controller"]["filter"]["time_constant"] = 0.02

    kalman = simulation_run(flexjoint.load_scenario("two-link-4096"))[2]
    differentiated = simulation_run(_variant("two-link-4096", tracker))[2]
    assert kalman["counts_per_revolution"] == 4096 and kalman["computation_delay"] is True
    for joint in kalman["joints"]:
        assert joint["metrics"]["max_error_after"] < 0.03
        assert joint["torque_noise_after"] < 10.0
    assert differentiated["joints"][0]["torque_noise_after"] > 300.0


def test_lost_and_corrupt_readings_are_replaced_and_counted() -> None:
    # 2 % of the readings dropped (NaN) and 1 % corrupt (NaN, ±inf or 1e300): each is
    # replaced by the last good one; the run still tracks
    from flexjoint.report.run import simulation_run

    def lossy(data: dict) -> None:
        data["sensor"].update(dropout_probability=0.02, corrupt_probability=0.01, seed=3)

    result, _, summary = simulation_run(_variant("two-link-4096", lossy))
    assert result.ok
    samples = result.t.size * 2 * 2  # samples x joints x (q, θ)
    assert 0.02 * samples < summary["replaced_readings"] < 0.04 * samples
    assert max(j["metrics"]["max_error_after"] for j in summary["joints"]) < 0.05


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["controller"].update(sample_time=0.5), "controller.sample_time"),
        (lambda d: d["controller"].update(computation_delay=1), "controller.computation_delay"),
        (lambda d: d["sensor"].update(counts_per_revolution=2), "sensor.counts_per_revolution"),
        (lambda d: d["sensor"].update(resolution=12), "sensor.resolution"),
    ],
)
def test_bad_digital_loop_keys_name_the_key(edit, message: str) -> None:
    with pytest.raises((ScenarioError, flexjoint.errors.ParameterError), match=message):
        _variant("two-link-4096", edit)


def test_encoders_need_a_digital_loop(capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    from flexjoint import cli

    def continuous(data: dict) -> None:
        data["controller"].pop("sample_time")
        data["controller"].pop("computation_delay")  # needs a sample time, as on a link

    path = _variant_file(tmp_path, "two-link-4096", continuous)
    assert cli.main(["simulate", str(path)]) == 2
    assert "give [controller] sample_time or --sample-time" in capsys.readouterr().err
    for command in (
        ["compare", "two-link-4096"],
        ["montecarlo", "two-link-4096", "--runs", "2", "--out", str(tmp_path / "mc")],
    ):
        command[1] = str(path)
        assert cli.main(command) == 2
        assert "give [controller] sample_time" in capsys.readouterr().err


def test_design_prints_the_chains_the_kalman_poles_and_the_coupled_check(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from flexjoint import cli

    assert cli.main(["design", PRESET, "--json"]) == 0
    design = json.loads(capsys.readouterr().out)
    assert design["derivatives"] == "kalman" and design["certified"] is True
    assert design["refusal"] is None and not design["coupled_check"]["refused"]
    for joint in design["joints"]:
        assert joint["certified"] and joint["gf_hinf"] < 1.0
        assert len(joint["kalman_poles"]) == 7
        assert max(p[0] for p in joint["kalman_poles"]) < 0.0
    assert cli.main(["design", PRESET]) == 0
    assert "Kalman poles" in capsys.readouterr().out


def test_the_python_entry_runs_a_digital_scenario_as_the_command_does() -> None:
    # flexjoint.simulate of an arm with [controller] sample_time runs its digital loop on
    # its encoders, as it does for a single link
    from flexjoint.report.run import simulation_run
    from flexjoint.sim.arm_dispatch import simulate_arm_scenario

    scenario = flexjoint.load_scenario("two-link-4096")
    result = flexjoint.simulate(scenario)
    assert result.ok and np.allclose(np.diff(result.t), 1e-3)
    np.testing.assert_array_equal(result.q, simulation_run(scenario)[0].q)
    with pytest.raises(flexjoint.errors.ParameterError, match="use_estimate=False"):
        simulate_arm_scenario(scenario, use_estimate=False)


def test_a_digital_run_reports_its_progress_and_is_unchanged_by_it() -> None:
    # 3 s at 1 kHz: 3000 samples, reported at 0, 1000, 2000 and the end
    from flexjoint.sim.arm_sampled import simulate_arm_sampled

    scenario = flexjoint.load_scenario(PRESET)
    digital = flexjoint.digital_controller(scenario, 1e-3)
    args = (scenario.true_arm, digital, scenario.joint_disturbances, scenario.initial_states,
            RunOptions(3.0))
    calls: list[tuple[int, int]] = []
    reported = simulate_arm_sampled(*args, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(0, 3000), (1000, 3000), (2000, 3000), (3000, 3000)]
    np.testing.assert_array_equal(reported.q, simulate_arm_sampled(*args).q)


def test_a_long_digital_run_shows_a_bar(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path
) -> None:
    from flexjoint import cli

    def short(data: dict) -> None:
        data["duration"] = 1.0

    path = _variant_file(tmp_path, "two-link-4096", short)
    assert cli.main(["simulate", str(path)]) == 0
    assert "two-link-4096: digital loop" not in capsys.readouterr().err  # 1000 samples: no bar
    monkeypatch.setattr(cli, "ARM_BAR_SAMPLES", 500)
    assert cli.main(["simulate", str(path)]) == 0
    err = capsys.readouterr().err
    assert "two-link-4096: digital loop" in err
    assert "1000/1000" in err


def test_a_digital_run_beyond_the_sample_budget_is_refused(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # 20 s at 4 µs: 5e6 samples, beyond the 2e6 a run may take
    from flexjoint import cli

    assert cli.main(["simulate", "two-link-4096", "--sample-time", "4e-6"]) == 2
    err = capsys.readouterr().err
    assert "5e+06 samples" in err and "more than 2e+06" in err
    assert "two-link-4096: digital loop" not in err  # refused before any bar


def test_digital_controller_of_an_arm_honours_its_scenario() -> None:
    """two-link-4096 sets a 1 ms sample time and a one-sample delay: the controller that
    digital_controller builds has both, and equals, sample for sample, the one its own
    runs use (arm_digital_controller with the scenario's delay); without a sample time
    in the call it takes the scenario's."""
    from flexjoint.sim.arm_digital_build import arm_digital_controller

    scenario = flexjoint.load_scenario("two-link-4096")
    assert scenario.digital.computation_delay and scenario.sample_time == 1e-3
    built = flexjoint.digital_controller(scenario)
    assert built.computation_delay and built.sample_time == 1e-3
    own = arm_digital_controller(scenario, 1e-3, computation_delay=True)
    undelayed = arm_digital_controller(scenario, 1e-3, computation_delay=False)
    rng = np.random.default_rng(3)
    readings = 0.01 * rng.standard_normal((200, 2, 2))
    for ctrl in (built, own, undelayed):
        ctrl.reset([0.0, 0.0], [0.0, 0.0])
    steps = [[c.step(q, th) for q, th in readings] for c in (built, own, undelayed)]
    np.testing.assert_array_equal(steps[0], steps[1])
    assert not np.array_equal(steps[0], steps[2])


def test_compare_runs_every_controller_through_the_digital_loop(
    tmp_path, capsys: pytest.CaptureFixture[str],
) -> None:
    """On an arm with a sample time and encoders, compare's EID row is the scenario's own
    digital run (the same controller, delay, encoders and seed: its metrics to the last
    bit), and each baseline runs through the same loop."""
    from flexjoint import cli

    def short(data: dict) -> None:
        data["duration"] = 1.0
        data["metrics"]["after"] = 0.5

    path = _variant_file(tmp_path, "two-link-4096", short)
    assert cli.main(["compare", str(path), "--controllers", "eid,pd", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    scenario = flexjoint.load_scenario(path)
    own = flexjoint.simulate(scenario)
    assert own.t.size == 1001  # the digital loop: one row per 1 ms sample
    for joint, m in zip(data["eid"]["joints"], own.joint_metrics(0.5), strict=True):
        assert {key: joint[key] for key in m.as_dict()} == m.as_dict()
        assert joint["torque_noise"] > 0.0  # the one key a joint adds: τ minus its average
    assert data["pd"]["status"] == "ok" and len(data["pd"]["joints"]) == 2
    assert data["pd"]["nominal"]["status"] == "ok"


def test_montecarlo_of_a_digital_arm_rows_are_its_single_digital_runs(tmp_path) -> None:
    """Each row of a study of two-link-4096 (1 kHz, delay, encoders) is the digital run of
    its drawn arm under the scenario's own digital controller: metrics to the last bit."""
    from flexjoint.analysis.montecarlo import Study, run_study
    from flexjoint.sim.arm_sampled import simulate_arm_sampled

    def short(data: dict) -> None:
        data["duration"] = 0.5
        data["metrics"]["after"] = 0.25

    scenario = flexjoint.load_scenario(_variant_file(tmp_path, "two-link-4096", short))
    table, envelope = run_study(Study(scenario, 2, seed=3))
    assert (table["status"] == "ok").all() and envelope["t"].size == 501
    digital = flexjoint.digital_controller(scenario)
    box = scenario.arm_box
    for _, row in table.iterrows():
        arm = box.plant(scenario.arm, {name: row[f"drawn_{name}"] for name in box.dimensions})
        run = simulate_arm_sampled(arm, digital, scenario.joint_disturbances,
                                   scenario.initial_states, arm_run_options(scenario),
                                   sensor=scenario.sensor)
        for j, m in enumerate(run.joint_metrics(0.25)):
            assert row[f"max_error_after_{j + 1}"] == m.max_error_after
            assert row[f"peak_torque_{j + 1}"] == m.peak_torque


def test_an_arm_file_may_name_its_discretization(tmp_path) -> None:
    """[controller] discretization reaches every digital arm controller built from the
    scenario (here zoh, where the builder would take foh first); a bad value is refused
    naming the key."""
    def zoh(data: dict) -> None:
        data["controller"]["discretization"] = "zoh"

    scenario = flexjoint.load_scenario(_variant_file(tmp_path, "two-link-4096", zoh))
    assert flexjoint.digital_controller(scenario).discrete.method.value == "zoh"
    assert flexjoint.digital_controller(flexjoint.load_scenario("two-link-4096")
                                        ).discrete.method.value == "foh"

    def bad(data: dict) -> None:
        data["controller"]["discretization"] = "euler"

    with pytest.raises(ScenarioError, match=r"controller\.discretization' must be one of zoh"):
        flexjoint.load_scenario(_variant_file(tmp_path, "two-link-4096", bad))
