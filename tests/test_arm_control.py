"""EID control of n-link arms: the converter's algebra, n = 1 against the paper path,
the two-link presets' claims, scenario files and the command line."""

from __future__ import annotations

import copy
import dataclasses
import json

import numpy as np
import pytest

import flexjoint
from flexjoint import cli
from flexjoint._io import parse_toml
from flexjoint.arm_scenario_toml import arm_scenario_from_mapping
from flexjoint.control.arm_base import arm_converter
from flexjoint.control.arm_eid import arm_eid_controller
from flexjoint.design.arm_eid import ArmEIDDesign
from flexjoint.errors import ScenarioError
from flexjoint.model.arm_dynamics import inverse_dynamics, jerk_terms, mass_matrix
from flexjoint.scenario_files import read_scenario_text
from flexjoint.sim.arm import simulate_arm
from flexjoint.sim.arm_dispatch import arm_run_options, simulate_arm_scenario
from flexjoint.sim.parts import RunOptions
from flexjoint.solver import SolverOptions


def test_converter_leaves_decoupled_paper_chains() -> None:
    # with exact derivatives on the nominal arm: q⁽⁴⁾ − q_d⁽⁴⁾ = u_e − D (q̈ − q̈_d), per
    # joint ((17) with J = M_ii(0)); closed form from differentiating the link equation
    # twice, rounding only
    scenario = flexjoint.load_scenario("two-link-position")
    arm, design = scenario.arm, scenario.arm_design
    H, G, Ic = arm.dynamics_coefficients()
    K, I = arm.stiffness, arm.rotor_inertia  # noqa: E741 - the model's symbol
    rng = np.random.default_rng(7)
    for _ in range(10):
        q, q1, q2, q3 = rng.uniform(-1.5, 1.5, size=(4, 2))
        reference = rng.uniform(-1.0, 1.0, size=(2, 5))
        u_e = rng.uniform(-5.0, 5.0, size=2)
        theta = q + inverse_dynamics(q, q1, q2, H, G, Ic, arm.g) / K
        tau = arm_converter(u_e, q1, q2, q3, q, theta, reference, H, G, Ic, arm.g, K, I,
                            design.decoupling)
        theta2 = (tau + K * (q - theta)) / I
        q4 = np.linalg.solve(mass_matrix(q, H, Ic),
                             K * theta2 - K * q2 - jerk_terms(q, q1, q2, q3, H, G, arm.g))
        np.testing.assert_allclose(
            q4 - reference[:, 4], u_e - design.decoupling * (q2 - reference[:, 2]),
            rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize(
    ("preset", "printed"),
    [
        # (51)/(56) presets, the README's reproduced digits (Fig. 4, Fig. 5)
        ("paper-position", {"settling_time": 5.547, "max_error_after": 0.0707,
                            "peak_torque": 23.95}),
        ("paper-tracking", {"max_error_after": 0.0656, "peak_torque": 74.14}),
    ],
)
def test_one_link_arm_reproduces_the_paper_presets(preset: str, printed: dict) -> None:
    scenario = flexjoint.load_scenario(preset)
    single = flexjoint.simulate(scenario)
    design = ArmEIDDesign.from_settings(scenario.arm,
                                        scenario.controller)
    chain = design.chains[0]
    # the chain's design is the paper's, to the bit
    np.testing.assert_array_equal(chain.Kf, scenario.design.Kf)
    np.testing.assert_array_equal(chain.Kl, scenario.design.Kl)
    arm = simulate_arm(scenario.true_arm,
                       arm_eid_controller(design), scenario.references,
                       scenario.joint_disturbances, scenario.initial_states,
                       RunOptions(scenario.duration, scenario.output_step))
    assert arm.ok
    # two independent integrators (exponential RK vs RK4 at |λ|h <= 1); the single-run
    # engine is within 5e-8 rad of DOP853, so 1e-6 is the accuracy bar
    assert np.max(np.abs(arm.q[:, 0] - single.q)) < 1e-6
    metrics = arm.metrics()
    for key, value in printed.items():
        digits = len(str(value).split(".")[1])
        assert round(getattr(metrics, key), digits) == value, key


def test_two_link_position_settles_both_joints_by_6_s() -> None:
    # the claim: both joints within 2 % of their set-points by 6 s
    scenario = flexjoint.load_scenario("two-link-position")
    result = flexjoint.simulate(scenario)
    assert result.ok
    late = result.t >= 6.0
    for i, reference in enumerate(scenario.references):
        move = abs(reference.end - reference.start)  # type: ignore[attr-defined]
        assert np.max(np.abs(result.q[late, i] - reference.end)) < 0.02 * move  # type: ignore[attr-defined]


def test_two_link_tracking_estimate_cuts_the_error_fivefold() -> None:
    # the claim: the EID estimate cuts max |e| after 5 s by at least 5x per joint
    scenario = flexjoint.load_scenario("two-link-tracking")
    with_estimate = flexjoint.simulate(scenario).joint_metrics()
    without = simulate_arm_scenario(scenario, use_estimate=False).joint_metrics()
    for a, b in zip(with_estimate, without, strict=True):
        assert b.max_error_after >= 5.0 * a.max_error_after


def _preset_data(name: str) -> dict:
    text, source = read_scenario_text(name)
    return parse_toml(text, source)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["joint"].pop("stiffness"), r"'joint\.stiffness' is required"),
        (lambda d: d["joint"].update(stiffness=[100.0]), r"array of 2 numbers"),
        (lambda d: d["links"][0].update(mas=1.0), r"'links\[0\]\.mas' is unknown"),
        (lambda d: d["reference"].pop(), r"one \[\[reference\]\] table per joint"),
        (lambda d: d["links"][1].update(mass=-1.0), r"mass must be a finite number > 0"),
        (lambda d: d["perturbation"].update(stiffness=-2.0), r"stiffness"),
        (lambda d: d["uncertainty"].update(bogus=0.1), r"'uncertainty\.bogus' is unknown"),
        (lambda d: d.update(controller={"type": "pd", "kp": 10.0, "kd": 1.0}),
         r"the EID controller"),
        (lambda d: d["links"][0].update(mass=1e308), r"mass × length² overflows"),
        (lambda d: d["perturbation"].update(mass=-1.0), r"perturbed arm is not physical"),
        (lambda d: (d.update(links=d["links"] * 7),
                    d["joint"].update(stiffness=100.0, rotor_inertia=0.5)),
         r"at most 12 links"),
    ],
)
def test_arm_scenario_errors_name_the_key(edit, message: str) -> None:
    data = copy.deepcopy(_preset_data("two-link-position"))
    edit(data)
    with pytest.raises(ScenarioError, match=message):
        arm_scenario_from_mapping(data, "test")


def test_one_loader_and_one_simulate_serve_links_and_arms() -> None:
    # load_scenario reads both layouts into the one Scenario type (the link is n = 1);
    # simulate runs an arm exactly as the arm engine's entry does (bit for bit)
    arm = flexjoint.load_scenario("two-link-position")
    link = flexjoint.load_scenario("paper-position")
    assert type(arm) is type(link) is flexjoint.Scenario
    assert (arm.n, arm.is_arm, link.n, link.is_arm) == (2, True, 1, False)
    assert link.references == (link.reference,) and link.arm.n == 1
    short = dataclasses.replace(arm, duration=1.0)
    result = flexjoint.simulate(short)
    own = simulate_arm_scenario(short)
    assert result.ok and result.q.shape == own.q.shape == (1001, 2)
    np.testing.assert_array_equal(result.q, own.q)
    np.testing.assert_array_equal(result.tau, own.tau)


def test_cli_simulates_an_arm(capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    assert cli.main(["simulate", "two-link-position", "--json", "--out", str(tmp_path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "ok" and len(summary["joints"]) == 2
    assert summary["meets_specification"] is True
    assert all(j["estimate_reduction"] > 5.0 for j in summary["joints"])
    for name in ("timeseries.csv", "metrics.json", "response.png"):
        assert (tmp_path / name).stat().st_size > 0


def test_batch_rows_equal_single_runs() -> None:
    # the batch runs the same compiled step per arm, so rows equal single runs exactly
    from flexjoint.model.uncertainty import SamplingDesign
    from flexjoint.sim.arm import simulate_arm_batch

    scenario = flexjoint.load_scenario("two-link-position")
    box = scenario.arm_box
    draws = box.draw(SamplingDesign.UNIFORM, 3, 4, 0, 3)
    arms = [box.plant(scenario.arm, dict(zip(box.dimensions, row, strict=True)))
            for row in draws]
    controller = arm_eid_controller(scenario.arm_design)
    parts = (controller, scenario.references, scenario.joint_disturbances, scenario.initial_states,
             arm_run_options(scenario))
    batch = simulate_arm_batch(arms, *parts)
    for r, arm in enumerate(arms):
        single = simulate_arm(arm, *parts)
        np.testing.assert_array_equal(batch.q[r], single.q)
        np.testing.assert_array_equal(batch.tau[r], single.tau)


def test_uniform_draws_depend_on_seed_and_run_only() -> None:
    from flexjoint.model.uncertainty import SamplingDesign

    box = flexjoint.load_scenario("two-link-position").arm_box  # 12 draws: 6 keys, 2 joints
    assert len(box.dimensions) == 12 and box.dimensions[:2] == ("mass_1", "mass_2")

    def draw(runs: int, seed: int, design: SamplingDesign = SamplingDesign.UNIFORM):
        return box.draw(design, runs, seed, 0, runs)

    few, many = draw(3, 5), draw(10, 5)
    np.testing.assert_array_equal(few, many[:3])
    assert not np.array_equal(few, draw(3, 6))
    width = np.array([box[k] for k, _ in box.pairs])
    lhs = (draw(10, 5, SamplingDesign.LHS) + width) / (2 * width)  # back to the unit cube
    # one point per stratum in every dimension (the floor of u·10, to its rounding)
    assert all(sorted(np.floor(lhs[:, d] * 10 + 1e-9).astype(int)) == list(range(10))
               for d in range(12))


def test_cli_montecarlo_on_an_arm(capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    assert cli.main(["montecarlo", "two-link-position", "--runs", "12", "--seed", "1",
                     "--design", "uniform", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["runs"] == 12
    assert 0.0 <= summary["fraction_meeting_spec"] <= summary["fraction_stable"] <= 1.0
    # the same summary as a single link's, its metrics per joint
    assert set(summary["study"]["dimensions"]) == {
        f"{k}_{i}" for k in ("mass", "length", "com", "inertia", "stiffness", "rotor_inertia")
        for i in (1, 2)}  # fmt: skip
    assert {"max_error_after_1", "peak_torque_2", "iae_2"} <= set(summary["metrics"])
    import pandas as pd

    table = pd.read_parquet(tmp_path / "results.parquet")
    assert list(table["run"]) == list(range(12))
    assert summary["fraction_stable"] == pytest.approx(table["stable"].mean())
    assert summary["fraction_meeting_spec"] == pytest.approx(table["meets_spec"].mean())
    # a row is the single run of its drawn arm (the batch kernel is the single-run
    # kernel on each lane: equal to rounding, 1e-9 of the values)
    scenario = flexjoint.load_scenario("two-link-position")
    row = table.iloc[5]
    box = scenario.arm_box
    drawn = box.plant(scenario.arm, {name: float(row[f"drawn_{name}"])
                                     for name in box.dimensions})
    controller = arm_eid_controller(scenario.arm_design)
    single = simulate_arm(drawn, controller, scenario.references,
                          scenario.joint_disturbances, scenario.initial_states,
                          arm_run_options(scenario))  # fmt: skip
    for j, m in enumerate(single.joint_metrics(scenario.metrics_after, scenario.settling_band)):
        assert row[f"max_error_after_{j + 1}"] == pytest.approx(m.max_error_after, rel=1e-9)
        assert row[f"peak_torque_{j + 1}"] == pytest.approx(m.peak_torque, rel=1e-9)
        assert row[f"settling_time_{j + 1}"] == m.settling_time
    for name in ("envelope.png", "histograms.png", "worst.png", "report.html"):
        assert (tmp_path / name).stat().st_size > 0, name
    report = (tmp_path / "report.md").read_text()
    assert "histograms.png" in report and "worst.png" in report
    assert "joint 2: max \\|e\\| after" in report
    assert "meeting the spec" in capsys.readouterr().out
    # a complete study resumed: nothing to compute, the same table
    assert cli.main(["montecarlo", "two-link-position", "--runs", "12", "--seed", "1",
                     "--design", "uniform", "--out", str(tmp_path), "--resume"]) == 0
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "results.parquet"), table)


def test_engine_matches_an_independent_arm_and_controller() -> None:
    """The two-link arm and its per-joint EID written from the equations alone
    (tests/independent_arm.py: sympy's Euler–Lagrange model, the converter of
    docs/multilink.md, the paper's chains and gains; nothing of flexjoint) and solved
    by LSODA at rtol = atol = 1e-10, against the RK4 engine at its automatic step over
    the fast start and half the move (1 s). Bound: twice the engine's own error,
    estimated from a run at half its step (order 4: e_h ≈ 16/15 |x_h − x_h/2|), plus
    1e-9 rad for the reference solve (measured 3.9e-10 rad in q, 8.5e-9 in θ)."""
    from independent_arm import closed_loop
    from scipy.integrate import solve_ivp

    from flexjoint.sim.arm import _substeps

    scenario = flexjoint.load_scenario("two-link-position")
    controller = arm_eid_controller(scenario.arm_design)
    duration = 1.0
    automatic = _substeps(controller.fastest_mode, scenario.output_step, None)
    h = scenario.output_step / automatic
    result, finer = (
        simulate_arm(scenario.true_arm, controller, scenario.references,
                     scenario.joint_disturbances, scenario.initial_states,
                     RunOptions(duration, scenario.output_step, solver=SolverOptions(step=step)))
        for step in (h, h / 2)
    )  # fmt: skip
    rhs, x0, n = closed_loop("two-link-position")
    sol = solve_ivp(rhs, (0.0, duration), x0, method="LSODA", rtol=1e-10, atol=1e-10,
                    t_eval=result.t)  # fmt: skip
    assert sol.success
    for k, engine, half in ((0, result.q, finer.q), (1, result.theta, finer.theta)):
        estimate = 16 / 15 * np.max(np.abs(engine - half))
        assert np.max(np.abs(sol.y[k * n : (k + 1) * n].T - engine)) <= 2 * estimate + 1e-9


@pytest.mark.parametrize("baseline", ["pd", "fl", "smc"])
def test_one_link_baselines_equal_the_single_link_ones(baseline: str) -> None:
    """The arm PD (inverse-dynamics feed-forward), FL and SMC (through the converter) on
    one link are the single-link baselines: the same runs to the two engines' accuracy
    (1e-6 rad bar). The sliding mode's single link runs at a 1 ms step: at
    paper-position's 40 ms its own run is 0.012 rad from its converged one, while at
    1 ms and 0.1 ms it is within 1e-7 rad of the arm engine (measured 7.5e-11 rad)."""
    from flexjoint.control.arm_baselines import (
        arm_fl_controller,
        arm_pd_controller,
        arm_smc_controller,
    )
    from flexjoint.control.baselines.fl import FLSettings
    from flexjoint.control.baselines.pd import PDSettings
    from flexjoint.control.baselines.smc import SMCSettings

    builders = {"pd": (PDSettings(), arm_pd_controller), "fl": (FLSettings(), arm_fl_controller),
                "smc": (SMCSettings(), arm_smc_controller)}
    settings, build = builders[baseline]
    scenario = dataclasses.replace(flexjoint.load_scenario("paper-position"), controller=settings)
    if baseline == "smc":
        scenario = dataclasses.replace(scenario, solver=SolverOptions(step=1e-3))
    single = flexjoint.simulate(scenario)
    # the link's one-link arm: the same (3)-(4) (ArmParameters.from_single_link)
    controller = build(scenario.arm, settings)
    arm = simulate_arm(scenario.true_arm, controller, scenario.references,
                       scenario.joint_disturbances, scenario.initial_states,
                       RunOptions(scenario.duration, scenario.output_step))
    assert arm.ok and single.ok
    assert np.max(np.abs(arm.q[:, 0] - single.q)) < 1e-6
    assert np.max(np.abs(arm.tau[:, 0] - single.tau)) < 1e-3


def test_motor_reference_is_the_static_and_moving_inverse_dynamics() -> None:
    # at rest: θ_d = q_d + g(q_d)/K and τ_d = g(q_d); moving: θ̇_d is dθ_d/dt (central
    # differences on a 9th-order move, error O(h²) ≈ 1e-7 at h = 1e-4)
    from flexjoint.control.arm_base import motor_reference

    scenario = flexjoint.load_scenario("two-link-position")
    arm = scenario.arm
    H, G, Ic = arm.dynamics_coefficients()
    t = np.array([0.7, 0.7 + 1e-4, 0.7 - 1e-4, 3.0])
    reference = np.stack([r.evaluate(t) for r in scenario.references])
    motor = motor_reference(arm, reference)
    rest = reference[:, 0, 3]
    gravity = inverse_dynamics(rest, np.zeros(2), np.zeros(2), H, G, Ic, arm.g)
    np.testing.assert_allclose(motor[0, :, 3], rest + gravity / arm.stiffness, rtol=1e-14)
    np.testing.assert_allclose(motor[2, :, 3], gravity, rtol=1e-12)
    rate = (motor[0, :, 1] - motor[0, :, 2]) / 2e-4
    np.testing.assert_allclose(motor[1, :, 0], rate, rtol=1e-6)


def test_cli_compares_controllers_on_an_arm(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["compare", "two-link-position", "--controllers", "eid,pd", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"eid", "pd"}
    assert len(data["eid"]["joints"]) == 2 and data["eid"]["status"] == "ok"
    assert data["eid"]["nominal"]["status"] == "ok"
    # EID's perturbed row is the scenario's own run (the same engine, step and
    # controller): per joint, the metrics of simulate_arm_scenario, to the last bit
    scenario = flexjoint.load_scenario("two-link-position")
    own = flexjoint.simulate(scenario).joint_metrics(scenario.metrics_after)
    for joint, m in zip(data["eid"]["joints"], own, strict=True):
        assert {key: joint[key] for key in m.as_dict()} == m.as_dict()
        assert joint["torque_noise"] > 0.0  # the one key a joint adds: τ minus its average
    # a registered controller without an arm builder is listed, refused with its reason;
    # smc runs per joint (its gains: control.arm_baselines.ARM_SMC)
    assert cli.main(["compare", "two-link-position", "--controllers", "smc,fl-oracle",
                     "--json"]) == 0  # fmt: skip
    data = json.loads(capsys.readouterr().out)
    assert data["smc"]["status"] == "ok" and len(data["smc"]["joints"]) == 2
    assert data["fl-oracle"]["status"] == "refused"
    assert "reads the link and motor angles only" in data["fl-oracle"]["message"]
    assert cli.main(["compare", "two-link-position", "--controllers", "eid,lqg"]) == 2


def test_digital_arm_at_1_khz_follows_the_continuous_loop() -> None:
    # foh at 1 ms: the sampled loop within 1e-3 rad of the continuous one (measured
    # 1.5e-4 and 1.0e-4 rad; a single link at 1 kHz differs by 4e-3, DESIGN.md)
    from flexjoint.sim.arm_sampled import simulate_arm_sampled

    for name in ("two-link-position", "two-link-tracking"):
        scenario = flexjoint.load_scenario(name)
        digital = flexjoint.digital_controller(scenario, 1e-3)
        assert digital.discrete.method.value == "foh"
        sampled = simulate_arm_sampled(scenario.true_arm, digital, scenario.joint_disturbances,
                                       scenario.initial_states, arm_run_options(scenario))
        continuous = flexjoint.simulate(scenario)
        assert sampled.ok
        assert np.max(np.abs(sampled.q - continuous.q)) < 1e-3


def test_arm_loop_check_agrees_with_the_sampled_run() -> None:
    # the build-time check refuses 8 ms (foh) and the run there diverges; it accepts 4 ms
    # and the run there settles
    from flexjoint.control.discretize import Discretization
    from flexjoint.errors import DesignError
    from flexjoint.sim.arm_digital_build import arm_digital_controller
    from flexjoint.sim.arm_sampled import simulate_arm_sampled

    scenario = flexjoint.load_scenario("two-link-position")
    quiet = [flexjoint.Disturbances()] * 2
    with pytest.raises(DesignError, match="cannot work"):
        arm_digital_controller(scenario, 8e-3, Discretization.FOH)
    forced = arm_digital_controller(scenario, 8e-3, Discretization.FOH, allow_unworkable=True)
    run = simulate_arm_sampled(scenario.arm, forced, quiet, scenario.initial_states,
                               arm_run_options(scenario))
    assert not run.ok
    accepted = arm_digital_controller(scenario, 4e-3, Discretization.FOH)
    run = simulate_arm_sampled(scenario.arm, accepted, quiet, scenario.initial_states,
                               arm_run_options(scenario))
    assert run.ok and max(m.max_error_after for m in run.joint_metrics()) < 0.01


def test_one_link_digital_arm_equals_the_single_link_digital_controller() -> None:
    """The same linear part discretised the same way and the same law: equal commands
    for the same readings, to rounding. The two discretise differently laid-out
    matrices, and the matrix exponential's forward error is of order u·‖Ts·A‖₁ (u the
    unit roundoff; the tracker's γ⁴ entry makes ‖Ts·A‖₁ about 8e6 at 1 ms): the bound
    is 16 u·‖Ts·A‖₁ = 1.4e-8 of the largest command (measured 1.2e-10 of it over 3 s)."""
    import dataclasses

    from flexjoint.control.arm_digital import ArmDigitalController
    from flexjoint.control.digital import DigitalSettings
    from flexjoint.control.discretize import Discretization

    scenario = flexjoint.load_scenario("paper-position")
    settings = DigitalSettings(sample_time=1e-3, discretization=Discretization.FOH)
    single = flexjoint.digital_controller(dataclasses.replace(scenario, digital=settings))
    design = ArmEIDDesign.from_settings(scenario.arm,
                                        scenario.controller)
    arm = ArmDigitalController(arm_eid_controller(design), scenario.references, 1e-3,
                               Discretization.FOH)
    run = flexjoint.simulate(scenario)
    single.reset(run.q[0], run.theta[0])
    arm.reset([run.q[0]], [run.theta[0]])
    ours = np.array([arm.step([run.q[k]], [run.theta[k]])[0] for k in range(3000)])
    theirs = np.array([single.step(run.q[k], run.theta[k]) for k in range(3000)])
    u = np.finfo(float).eps / 2
    scale = np.linalg.norm(1e-3 * single.controller.linear.A, 1)
    assert np.max(np.abs(ours - theirs)) <= 16 * u * scale * np.max(np.abs(theirs))


def test_digital_arm_validates_its_readings() -> None:
    from flexjoint.errors import ParameterError

    scenario = flexjoint.load_scenario("two-link-position")
    digital = flexjoint.digital_controller(scenario, 1e-3)
    with pytest.raises(ParameterError, match="before reset"):
        digital.step([0.0, 0.0], [0.0, 0.0])
    digital.reset([0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ParameterError, match="q must hold 2 angles"):
        digital.step([0.0], [0.0, 0.0])
    tau = digital.step([float("nan"), 0.0], [0.0, 0.0])
    assert np.all(np.isfinite(tau)) and digital.replaced_readings == 1
    with pytest.raises(ParameterError, match="sample_time"):
        flexjoint.digital_controller(scenario)


def test_cli_runs_an_arm_as_a_digital_loop(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["simulate", "two-link-position", "--sample-time", "2e-3", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["sample_time"] == 2e-3 and summary["discretization"] == "foh"
    assert summary["meets_specification"] is True
    # a sampled loop that cannot work is a refused run (exit 1), as a single link's is
    assert cli.main(["simulate", "two-link-position", "--sample-time", "1e-2"]) == 1
    err = capsys.readouterr().err
    assert "cannot work" in err and len(err.strip().splitlines()) == 1


KALMAN = {
    "type": "eid", "estimator": "observer",
    "kalman": {"measurement_noise": 4.43e-4, "link_disturbance": 3e4,
               "motor_disturbance": 50.0, "sample_time": 0.001},
    "feedback": {"q2": 3.0, "r2": 1.0, "bandwidth": 9.0},
    "filter": {"time_constant": 0.01, "order": 1, "kind": "binomial"},
}
"""The Kalman-estimator settings of the tracking-observer preset."""


def test_one_link_kalman_estimator_equals_the_single_link_one() -> None:
    # the estimator choice carries over: one link through the arm path is the
    # tracking-observer preset (linearisation angle to the finite difference's 1e-11)
    scenario = flexjoint.load_scenario("tracking-observer")
    single = flexjoint.simulate(scenario)
    design = ArmEIDDesign.from_settings(scenario.arm,
                                        scenario.controller, scenario.references)
    assert design.estimator == "observer"
    assert design.chains[0].linearization_angle == pytest.approx(
        scenario.design.linearization_angle, abs=1e-9)
    arm = simulate_arm(scenario.true_arm,
                       arm_eid_controller(design), scenario.references,
                       scenario.joint_disturbances, scenario.initial_states,
                       RunOptions(scenario.duration, scenario.output_step))
    assert np.max(np.abs(arm.q[:, 0] - single.q)) < 1e-6
    assert np.max(np.abs(arm.tau[:, 0] - single.tau)) < 1e-3


def test_coupled_loop_check_refuses_what_the_chains_alone_would_pass() -> None:
    # per-joint Kalman EID with its linear law: each chain passes on its own model, the
    # coupled two-link loop is unstable and the forced run leaves the references; with a
    # light second link (weak coupling) the same design passes and tracks
    data = copy.deepcopy(_preset_data("two-link-position"))
    data["controller"] = copy.deepcopy(KALMAN)
    scenario = arm_scenario_from_mapping(data, "test")
    assert all(c.certified for c in scenario.arm_design.certificates)
    assert scenario.coupled_check.unworkable
    assert "coupled loop is unstable" in (scenario.refusal or "")
    refused = flexjoint.simulate(scenario)
    assert refused.status is flexjoint.Status.REFUSED and not refused.t.size
    forced = flexjoint.simulate(scenario, allow_uncertified=True)
    assert max(m.max_error_after for m in forced.joint_metrics()) > 1.0
    data["links"][1].update(mass=0.01, inertia=0.01 / 12)
    light = arm_scenario_from_mapping(data, "test")
    assert light.refusal is None
    light_run = flexjoint.simulate(light)
    assert max(m.max_error_after for m in light_run.joint_metrics()) < 0.05


@pytest.mark.parametrize("preset", ["two-link-position", "two-link-tracking"])
def test_presets_pass_the_coupled_loop_check(preset: str) -> None:
    verdict = flexjoint.load_scenario(preset).coupled_check
    assert verdict.unstable_fraction == 0.0 and verdict.largest_real_part < 0.0


def test_cli_refuses_an_unstable_coupled_arm(capsys: pytest.CaptureFixture[str],
                                             tmp_path) -> None:
    import tomli_w

    data = copy.deepcopy(_preset_data("two-link-position"))
    data["controller"] = copy.deepcopy(KALMAN)
    path = tmp_path / "kalman-arm.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    # design reports the verdict (exit 0): every chain certified, the coupled loop refused
    assert cli.main(["design", str(path), "--json"]) == 0
    design = json.loads(capsys.readouterr().out)
    assert all(j["certified"] for j in design["joints"])
    assert design["coupled_check"]["refused"] and not design["certified"]
    assert "coupled loop is unstable" in design["refusal"]
    assert cli.main(["simulate", str(path)]) == 1
    assert "coupled loop is unstable" in capsys.readouterr().err
    assert cli.main(["montecarlo", str(path), "--runs", "4", "--out", str(tmp_path / "mc")]) == 1
    assert not (tmp_path / "mc").exists()


def test_arm_runs_beyond_the_memory_budget_are_refused_before_allocating(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # 1000 s at 1 ms: 1e6 steps, within the step budget; their tables take 0.2 GiB
    from flexjoint.errors import ParameterError

    data = copy.deepcopy(_preset_data("two-link-position"))
    data["duration"] = 1000.0
    scenario = arm_scenario_from_mapping(data, "test")
    monkeypatch.setenv("FLEXJOINT_MAX_MEMORY_GB", "0.1")
    with pytest.raises(ParameterError, match="GiB limit"):
        flexjoint.simulate(scenario)
    data["duration"] = 1e7  # 1e10 steps: the step budget speaks first
    with pytest.raises(ParameterError, match="1e\\+10 steps"):
        flexjoint.simulate(arm_scenario_from_mapping(data, "test"))


def test_a_study_can_run_a_baseline_over_the_same_box() -> None:
    from flexjoint.analysis.montecarlo import Study, run_study
    from flexjoint.model.uncertainty import SamplingDesign

    scenario = flexjoint.load_scenario("two-link-position")
    uniform = SamplingDesign.UNIFORM
    eid, _ = run_study(Study(scenario, 4, 2, uniform))
    pd, _ = run_study(Study(scenario, 4, 2, uniform, controller="pd"))
    draws = [c for c in eid.columns if c.startswith("drawn_")]
    assert eid[draws].equals(pd[draws])  # the same arms
    assert not eid["max_error_after_1"].equals(pd["max_error_after_1"])
    with pytest.raises(ScenarioError, match="fl-oracle does not run on an arm: it measures"):
        Study(scenario, 2, controller="fl-oracle")
    with pytest.raises(ScenarioError, match="lqg"):
        Study(scenario, 2, controller="lqg")


def test_a_design_too_fast_for_the_arm_engine_is_refused_before_it_runs(
    capsys: pytest.CaptureFixture[str], tmp_path
) -> None:
    # found by the rescaling fuzzer: observer q1 = 1e-3 and feedback r2 = 4.5e3 give a
    # mode of 1.6e6 rad/s, so RK4's stable step is 0.64 µs: 3.1e7 steps, minutes per run
    import tomli_w

    from flexjoint import cli
    from flexjoint._io import parse_toml
    from flexjoint.scenario_files import read_scenario_text

    data = parse_toml(*read_scenario_text("two-link-position"))
    data["links"][0]["mass"] = 4.169
    data["controller"]["feedback"]["r2"] = 4511.4
    data["controller"]["observer"]["q1"] = 1.0173e-3
    path = tmp_path / "fast.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    assert cli.main(["simulate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "fastest mode (1.57e+06 rad/s)" in err and "more than 2e+06" in err


def test_corners_study_visits_every_corner_of_the_box() -> None:
    # stiffness ±10 % on two joints: 2² corners, each fraction at one end of its range
    from flexjoint.analysis.montecarlo import Study, run_study
    from flexjoint.errors import ParameterError
    from flexjoint.model.uncertainty import SamplingDesign

    data = copy.deepcopy(_preset_data("two-link-position"))
    data["duration"] = 1.0
    data["metrics"]["after"] = 0.5
    data["uncertainty"] = {"stiffness": 0.1}
    scenario = arm_scenario_from_mapping(data, "test")
    table, _ = run_study(Study(scenario, 4, design=SamplingDesign.CORNERS))
    corners = {(row["drawn_stiffness_1"], row["drawn_stiffness_2"])
               for _, row in table.iterrows()}  # fmt: skip
    assert corners == {(a, b) for a in (-0.1, 0.1) for b in (-0.1, 0.1)}
    with pytest.raises(ParameterError, match="pass runs = 4"):
        Study(scenario, 5, design=SamplingDesign.CORNERS)


def test_an_arm_study_resumes_and_recomputes_damaged_chunks(
    tmp_path, capsys: pytest.CaptureFixture[str]
) -> None:
    """In chunks on disk, as a single link's: an interrupted study completes with
    --resume, a truncated chunk is recomputed with a notice, and the table equals the
    in-memory study's run for run."""
    import pandas as pd
    import tomli_w

    from flexjoint.analysis.montecarlo import Study, run_study

    data = copy.deepcopy(_preset_data("two-link-position"))
    data["duration"] = 1.0
    data["metrics"]["after"] = 0.5
    path = tmp_path / "arm.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    out = tmp_path / "mc"
    argv = ["montecarlo", str(path), "--runs", "6", "--seed", "3", "--chunk-size", "2",
            "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0
    chunks = sorted((out / "chunks").glob("*.parquet"))
    assert len(chunks) == 3
    chunks[1].write_bytes(chunks[1].read_bytes()[:100])  # truncated
    (out / "chunks" / chunks[2].name).unlink()  # never written
    assert cli.main(argv) == 2  # the study is there: --resume completes it
    assert "pass --resume" in capsys.readouterr().err
    assert cli.main([*argv, "--resume"]) == 0
    assert "recomputing chunk 1" in capsys.readouterr().err
    stored = pd.read_parquet(out / "results.parquet")
    memory, _ = run_study(Study(arm_scenario_from_mapping(data, str(path)), 6, seed=3,
                                chunk_size=2))
    pd.testing.assert_frame_equal(stored.reset_index(drop=True), memory, check_dtype=False)


def test_an_arm_study_on_dask_equals_the_local_one(tmp_path) -> None:
    import pandas as pd

    from flexjoint.analysis.montecarlo import Study, execute

    distributed = pytest.importorskip("dask.distributed", reason="Dask is an optional extra")
    data = copy.deepcopy(_preset_data("two-link-position"))
    data["duration"] = 0.5
    plan = Study(arm_scenario_from_mapping(data, "test"), 4, seed=5, chunk_size=2)
    local = execute(plan, tmp_path / "local").table()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False) as cluster, \
            distributed.Client(cluster) as client:  # fmt: skip
        remote = execute(plan, tmp_path / "dask", client=client).table()
    pd.testing.assert_frame_equal(local, remote, check_exact=True)


def test_arm_scenarios_compare_by_value() -> None:
    # as single-link scenarios do: two loads of one file are equal and hash alike; a
    # changed field makes them differ
    first, second = (flexjoint.load_scenario("two-link-4096") for _ in range(2))
    assert first is not second and first == second and hash(first) == hash(second)
    assert dataclasses.replace(first, duration=5.0) != first
    assert dataclasses.replace(first, uncertainty={"stiffness": 0.3}) != first
    assert len({first, second}) == 1



def test_a_sampled_loop_is_checked_once_per_value() -> None:
    # the verdict is remembered by value: a second build of the same loop reuses it, a
    # loop at another sample time is checked on its own
    from flexjoint.control.discretize import Discretization
    from flexjoint.sim.arm_digital_build import _VERDICTS, arm_digital_controller, check_arm_loop

    scenario = dataclasses.replace(flexjoint.load_scenario("two-link-position"),
                                   duration=2.0)
    first = arm_digital_controller(scenario, 2e-3, Discretization.FOH)
    count = len(_VERDICTS)
    second = arm_digital_controller(scenario, 2e-3, Discretization.FOH)
    assert len(_VERDICTS) == count and first is not second
    verdict = check_arm_loop(second, scenario.arm, scenario.duration)
    assert verdict is check_arm_loop(first, scenario.arm, scenario.duration)
    other = arm_digital_controller(scenario, 4e-3, Discretization.FOH)
    assert len(_VERDICTS) == count + 1
    assert check_arm_loop(other, scenario.arm, 2.0).spectral_radius != verdict.spectral_radius
