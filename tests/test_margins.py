"""Margins at the plant input (``flexjoint analyze``): the loop broken at τ, linearised
at rest, against the same loop assembled here from python-control systems
(``to_statespace()`` of the controller, the plant linearised by hand), whose margins
``control.stability_margins`` gives. Both are one linear loop in two realizations
(their responses agree to 1e-8, evaluated in 40 digits); python-control's polynomial
method needs each balanced (a diagonal similarity: the same transfer function), and
then the margins agree to 1e-6."""

from __future__ import annotations

import json
import math
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.linalg

import flexjoint
from flexjoint.analysis.margins import input_margins
from flexjoint.cli import main
from flexjoint.sim.assembly import scenario_controller


def _plant(scenario: flexjoint.Scenario, angle: float) -> control.StateSpace:
    """(4)-(5) on the nominal plant linearised at rest at ``angle``: τ to [q, θ]."""
    p = scenario.nominal
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [-(p.K + p.mgL * math.cos(angle)) / p.J, p.K / p.J, 0, 0],
                  [p.K / p.I, -p.K / p.I, 0, 0]])  # fmt: skip
    B = np.array([[0.0], [0.0], [0.0], [1.0 / p.I]])
    return control.ss(A, B, np.eye(4)[:2], 0.0)


def _margins(L: control.StateSpace) -> tuple[float, float, float, float]:
    A, T = scipy.linalg.matrix_balance(L.A, permute=False)
    Ti = np.diag(1.0 / np.diag(T))
    gm, pm, _, wpc, wgc, _ = control.stability_margins(control.ss(A, Ti @ L.B, L.C @ T, L.D))
    return gm, pm, wgc, wpc


def _ours(name: str) -> tuple[float, float, float, float]:
    m = input_margins(flexjoint.load_scenario(name))
    return m.gain_margin, m.phase_margin, m.gain_crossover, m.phase_crossover


def test_kalman_design_margins_match_python_control() -> None:
    """position-4096's torque is the linear part's output v0 of [q, θ, sin q, τ]
    (docs/deploy.md's loop): at π/2, sin q is linearised to cos(π/2) q = 0."""
    scenario = flexjoint.load_scenario("position-4096")
    controller, _ = scenario_controller(scenario, True)
    K = controller.to_statespace()  # type: ignore[union-attr]
    angle = math.pi / 2
    P = _plant(scenario, angle)
    readings = control.ss(P.A, P.B, np.vstack([P.C, [math.cos(angle), 0, 0, 0]]), 0.0)
    L = -(control.series(readings, K[0, [0, 1, 2]]) + K[0, 3])
    np.testing.assert_allclose(_ours("position-4096"), _margins(L), rtol=1e-6)


def test_tracker_design_margins_match_python_control() -> None:
    """paper-position: at rest at π/2 the converter (15) is τ = (IJ/K) u_e − K(q − θ)
    plus constants (ξ_s and its derivatives vanish with z2 = z3 = 0 and cos q = 0)."""
    scenario = flexjoint.load_scenario("paper-position")
    controller, _ = scenario_controller(scenario, True)
    K = controller.to_statespace()  # type: ignore[union-attr]
    assert K.input_labels[:2] == ["q", "tau"] and K.output_labels[0] == "u_e"
    p = scenario.nominal
    P = _plant(scenario, math.pi / 2)
    u_e = control.series(P[0, 0], K[0, 0]) + K[0, 1]
    L = -(p.I * p.J / p.K * u_e - p.K * (P[0, 0] - P[1, 0]))
    np.testing.assert_allclose(_ours("paper-position"), _margins(L), rtol=1e-6)


def test_analyze_of_a_kalman_design_writes_its_numbers(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Once refused ("use flexjoint design"): the sampled loop, the noise and the margins,
    with units; the JSON holds the certificate's own numbers."""
    assert main(["analyze", "position-4096", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "analysis.json").read_text(encoding="utf-8"))
    cert = flexjoint.load_scenario("position-4096").certificate
    assert data["loop_margin"] == cert.loop_margin  # type: ignore[union-attr]
    assert data["noise_rms_torque"] == pytest.approx(cert.noise_gain * 2 * math.pi / 4096)  # type: ignore[union-attr]
    m = data["input_margins"]
    assert m["phase_margin"] == pytest.approx(66.338, abs=1e-3)  # docs/deploy.md's 66.3 deg
    assert m["delay_margin"] == pytest.approx(math.radians(m["phase_margin"]) / m["gain_crossover"])
    assert data["units"]["input_margins.delay_margin"] == "s"
    assert f"phase margin {m['phase_margin']:.1f} deg at {m['gain_crossover']:.4g} rad/s" in out
    for name in ("poles.png", "margins.png", "analysis.md", "report.html"):
        assert (tmp_path / name).stat().st_size > 0


@pytest.mark.parametrize("preset", ["paper-position", "tracking-observer", "paper-tracking"])
def test_one_link_arm_has_the_single_link_margins(preset: str) -> None:
    """The arm's linearisation (every torque broken, the plant and law differenced) of a
    one-link arm against the single link's (the plant closed form, the law differenced
    in its outputs): two realizations of one loop. Central differences at 1e-6 carry
    O(1e-10) relative error into the entries, so 1e-6 on the margins (python-control's
    bar above) is what two correct linearisations meet."""
    from flexjoint.analysis.margins import arm_open_loop, joint_loop, margins_of
    from flexjoint.control.arm_eid import arm_eid_controller
    from flexjoint.design.arm_eid import ArmEIDDesign
    from flexjoint.model.arm import ArmParameters

    scenario = flexjoint.load_scenario(preset)
    single = input_margins(scenario)
    design = ArmEIDDesign.from_settings(ArmParameters.from_single_link(scenario.nominal),
                                        scenario.controller, scenario.references)
    loop = joint_loop(arm_open_loop(arm_eid_controller(design), np.array([single.angle])), 0)
    arm = margins_of(loop, single.angle)
    for key in ("gain_margin", "phase_margin", "gain_crossover", "phase_crossover"):
        assert getattr(arm, key) == pytest.approx(getattr(single, key), rel=1e-6), key


def test_arm_gain_crossovers_are_every_unit_crossing() -> None:
    """Each crossover the Hamiltonian gives has |L| = 1 by a direct solve, to the
    bisection's rounding, and a log grid of 20,000 points between 0.01 and 1e4 rad/s
    finds no sign change of |L| − 1 that is not next to one: none is missed."""
    from flexjoint.analysis.margins import arm_loops, balanced, gain_crossovers, response

    loops, _ = arm_loops(flexjoint.load_scenario("two-link-tracking"))
    for loop in loops:
        system = balanced(loop)
        crossings = gain_crossovers(system)
        assert crossings
        for w in crossings:
            assert abs(abs(response(system, w)) - 1.0) < 1e-9
        grid = np.logspace(-2, 4, 20_000)
        gain = np.array([abs(response(system, w)) for w in grid]) - 1.0
        changes = grid[np.nonzero(np.diff(np.sign(gain)))[0]]
        assert len(changes) == len(crossings)
        for w in changes:
            assert min(abs(np.log(w / c)) for c in crossings) < np.log(grid[1] / grid[0])


def test_analyze_of_an_arm_gives_each_joints_margins(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Per joint the margins of the loop broken at its torque with the other closed;
    closing it too gives the coupled loop, whose poles at rest must be stable: the
    sum of the broken loops is the whole loop the coupled check scans."""
    from flexjoint.analysis.margins import arm_open_loop
    from flexjoint.control.arm_eid import arm_eid_controller

    out = tmp_path / "a"
    assert main(["analyze", "two-link-4096", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    data = json.loads((out / "analysis.json").read_text(encoding="utf-8"))
    assert len(data["joints"]) == 2 and "joint 2 at the plant input" in printed
    scenario = flexjoint.load_scenario("two-link-4096")
    for joint in data["joints"]:
        m = joint["input_margins"]
        assert m["phase_margin"] > 30.0 and m["delay_margin"] > 2 * scenario.sample_time
    angles = np.array([j["input_margins"]["angle"] for j in data["joints"]])
    P = arm_open_loop(arm_eid_controller(scenario.arm_design), angles)
    assert np.max(np.linalg.eigvals(P.A + P.B @ P.C).real) < 0.0
    for name in ("margins.png", "poles.png", "analysis.md", "report.html"):
        assert (out / name).stat().st_size > 0


def test_crossings_on_imaginary_axis_poles_are_not_gain_margins() -> None:
    """quanser-rotflex's free link (g = 0) and undamped nominal spring put open-loop
    poles at ω = 0 and ±35 rad/s: python-control finds phase crossings there with
    ``1/|L|`` of about 1e-14 (an unbounded |L|), which is no margin; the phase margin
    is python-control's own."""
    import control

    from flexjoint.analysis.margins import balanced, input_margins, scenario_loop

    scenario = flexjoint.load_scenario("quanser-rotflex")
    loop, _ = scenario_loop(scenario)
    gms, _, _, _, _, _ = control.stability_margins(balanced(loop), returnall=True)
    assert len(gms) >= 1 and np.all(np.asarray(gms) < 1e-8)
    margins = input_margins(scenario)
    assert margins.gain_margin == np.inf and np.isnan(margins.phase_crossover)
    _, pm, _, _, _, _ = control.stability_margins(balanced(loop))
    assert margins.phase_margin == pytest.approx(pm, abs=1e-6)
