"""The C export: it compiles warning-free and computes what ``DigitalController.step``
computes; python-control systems of the controller and the design."""

from __future__ import annotations

import ctypes
import dataclasses
import math
import shutil
import subprocess
from pathlib import Path

import control
import numpy as np
import pytest

import flexjoint
from flexjoint import AntiWindup, DigitalSettings, Discretization
from flexjoint.cli import main
from flexjoint.control.registry import settings_for
from flexjoint.errors import ParameterError
from flexjoint.export import export_c

CC = shutil.which("cc")
# -ffp-contract=off: the C is then the same IEEE operations in the same order as the
# compiled Python step (numba does not contract either), so their torques can be equal
# bit for bit; clang contracts a*b+c into one rounding by default, and GCC outside ISO C
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-ffp-contract=off"]
needs_cc = pytest.mark.skipif(CC is None, reason="no system C compiler (cc)")

HARNESS = """#include "flexjoint_controller.h"
void harness_run(double q0, double theta0, const double *q, const double *theta, long n,
                 double *tau)
{
    fj_controller c;
    long i;
    fj_reset(&c, q0, theta0);
    for (i = 0; i < n; ++i) tau[i] = fj_step(&c, q[i], theta[i]);
}

/* target[i] finite: fj_set_target before sample i; planner[i]: fj_step_reference with
 * r[5 i .. 5 i + 4] at sample i, else fj_step. Returns the count of refused targets. */
long harness_reference(double q0, double theta0, const double *q, const double *theta,
                       long n, const double *target, const int *planner, const double *r,
                       double *tau, double *faults)
{
    fj_controller c;
    long i, refused = 0;
    fj_reset(&c, q0, theta0);
    for (i = 0; i < n; ++i) {
        if (target[i] - target[i] == 0.0 && fj_set_target(&c, target[i]) != 0) ++refused;
        tau[i] = planner[i] ? fj_step_reference(&c, q[i], theta[i], r + 5 * i)
                            : fj_step(&c, q[i], theta[i]);
    }
    if (fj_set_target(&c, 0.0 / 0.0 * 0.0) != 0) ++refused; /* NaN: refused */
    if (fj_set_target(&c, 1e300) != 0) ++refused;          /* beyond the bound */
    *faults = c.faults;
    return refused;
}
"""


def _case(name: str, **changes: object) -> flexjoint.Scenario:
    return dataclasses.replace(flexjoint.load_scenario(name), **changes)  # type: ignore[arg-type]


def _cases() -> dict[str, flexjoint.Scenario]:
    pp, pt = (flexjoint.load_scenario(n) for n in ("paper-position", "paper-tracking"))
    foh = DigitalSettings(1e-3, Discretization.FOH)
    cases = {
        "position-4096": flexjoint.load_scenario("position-4096"),
        "tracking-4096": flexjoint.load_scenario("tracking-4096"),
        "tracking-observer": _case("tracking-observer", digital=DigitalSettings(1e-3)),
        "paper-position zoh": _case("paper-position", digital=DigitalSettings(1e-3)),
        "paper-tracking tustin": _case(
            "paper-tracking", digital=DigitalSettings(1e-3, Discretization.TUSTIN)
        ),
        "paper-position conditional": _case(
            "paper-position",
            digital=DigitalSettings(
                1e-3, computation_delay=True, anti_windup=AntiWindup.CONDITIONAL
            ),
            torque_limit=30.0,
        ),
        "paper-position applied-input, rate limit": dataclasses.replace(
            pp,
            digital=DigitalSettings(
                1e-3, Discretization.FOH, anti_windup=AntiWindup.APPLIED_INPUT
            ),
            torque_limit=30.0,
            actuator=flexjoint.ActuatorDynamics(rate_limit=2000.0),
        ),
    }
    for baseline in ("pd", "fl", "eso", "smc"):
        for base, label in ((pp, "position"), (pt, "tracking")):
            cases[f"{baseline} {label}"] = dataclasses.replace(
                base, controller=settings_for(baseline, base.controller), digital=foh
            )
    # on the encoder presets fl and smc read EID's Kalman filter (TorqueLaw.ESTIMATED)
    for baseline, name in (("fl", "position-4096"), ("smc", "tracking-4096")):
        base = flexjoint.load_scenario(name)
        cases[f"{baseline} kalman {name}"] = dataclasses.replace(
            base, controller=settings_for(baseline, base.controller)
        )
    return cases


CASES = _cases()


def _compile(directory: Path) -> ctypes.CDLL:
    (directory / "harness.c").write_text(HARNESS, encoding="utf-8")
    library = directory / "controller.so"
    subprocess.run(
        [CC, *FLAGS, "-shared", "-fPIC", "-I", str(directory), str(directory / "harness.c"),
         str(directory / "flexjoint_controller.c"), "-o", str(library), "-lm"],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    lib = ctypes.CDLL(str(library))
    P = ctypes.POINTER(ctypes.c_double)
    lib.harness_run.argtypes = [ctypes.c_double, ctypes.c_double, P, P, ctypes.c_long, P]
    lib.harness_reference.argtypes = [ctypes.c_double, ctypes.c_double, P, P, ctypes.c_long,
                                      P, ctypes.POINTER(ctypes.c_int), P, P, P]  # fmt: skip
    lib.harness_reference.restype = ctypes.c_long
    return lib


def _c_torques(lib: ctypes.CDLL, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
    P = ctypes.POINTER(ctypes.c_double)
    tau = np.zeros(q.size)
    lib.harness_run(q[0], theta[0], q.ctypes.data_as(P), theta.ctypes.data_as(P), q.size,
                    tau.ctypes.data_as(P))  # fmt: skip
    return tau


@needs_cc
@pytest.mark.parametrize("label", list(CASES))
# fl on the tracking task passes its loop check with a warning (locally unstable near π/2)
@pytest.mark.filterwarnings("ignore::flexjoint.errors.FlexjointWarning")
def test_exported_controller_computes_the_python_torques(tmp_path: Path, label: str) -> None:
    """The export compiles with ``-std=c99 -Wall -Wextra -Werror -O2`` and, fed the
    readings of the scenario's 20 s closed-loop run with NaN, ±inf and out-of-bound
    readings spliced in, returns ``DigitalController.step``'s torques.

    Set-points: bit for bit (measured 0; bound 1e-12 of the largest |τ|). Moving
    references: the reference and its feed-forward differ from numpy's vectorised
    evaluation in the last bit, and that difference returns through the
    controller's own held torque into its slow modes; measured at most 1.5e-12 of
    the largest |τ| (paper-tracking tustin, tracking-4096), bound 1e-11."""
    scenario = CASES[label]
    export_c(scenario, tmp_path / "c")
    lib = _compile(tmp_path / "c")
    run = flexjoint.simulate(scenario, allow_uncertified=True)
    q = run.extra["q_measured"].copy()
    theta = run.extra["theta_measured"].copy()
    q[100], theta[200], q[300], theta[400], q[500] = np.nan, np.inf, -np.inf, 1e300, 2e3
    ctrl = flexjoint.digital_controller(scenario, allow_uncertified=True)
    ctrl.reset(q[0], theta[0])
    python = np.array([ctrl.step(a, b) for a, b in zip(q, theta, strict=True)])
    exported = _c_torques(lib, q, theta)
    assert np.all(np.isfinite(exported))
    moving = not isinstance(scenario.reference, flexjoint.reference.SetPoint)
    bound = 1e-11 if moving else 1e-12
    assert np.max(np.abs(exported - python)) <= bound * np.max(np.abs(python))


def test_export_refuses_bad_arguments_naming_them(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "ctrl"
    out.mkdir()
    (out / "x").write_text("keep", encoding="utf-8")
    oracle = tmp_path / "oracle.toml"
    oracle.write_text(
        'name = "o"\n[plant]\nm = 2.0\nL = 1.0\nI = 0.5\nJ = 2.0\nK = 10.0\n'
        '[reference]\ntype = "setpoint"\nvalue = 1.0\n[controller]\ntype = "fl"\n'
        'measurement = "oracle"\n',
        encoding="utf-8",
    )
    cases = [
        (["position-4096", "--out", str(out)], "--out"),
        (["position-4096", "--out", str(tmp_path / "a"), "--sample-time", "0.5"], "--sample-time"),
        (["position-4096", "--out", str(tmp_path / "b"), "--sample-time", "nan"], "--sample-time"),
        (["position-4096", "--out", str(tmp_path / "c"), "--name", "2fast"], "--name"),
        (["position-4096", "--out", str(tmp_path / "d"), "--name", "while"], "--name"),
        ([str(oracle), "--out", str(tmp_path / "e"), "--sample-time", "1e-3"], "velocities"),
    ]
    for argv, needle in cases:
        assert main(["export", *argv]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1
    assert sorted(p.name for p in out.iterdir()) == ["x"]
    assert not any((tmp_path / name).exists() for name in "abcdef")


@needs_cc
def test_export_command_writes_three_files_with_provenance(tmp_path: Path) -> None:
    out = tmp_path / "ctrl"
    assert main(["export", "position-4096", "--sample-time", "1e-3", "--out", str(out),
                 "--name", "rig"]) == 0  # fmt: skip
    assert sorted(p.name for p in out.iterdir()) == [
        "README.md", "flexjoint_controller.c", "flexjoint_controller.h"
    ]  # fmt: skip
    text = (out / "README.md").read_text(encoding="utf-8")
    assert "position-4096" in text and flexjoint.__version__ in text and "zoh" in text
    source = (out / "flexjoint_controller.c").read_text(encoding="utf-8")
    assert "static const double PHI" in source and "malloc" not in source
    for word in ("tan(", "pow(", "sqrt(", "fabs(", "log("):
        assert word not in source
    main_c = out / "main.c"
    main_c.write_text(
        '#include "flexjoint_controller.h"\n#include <stdio.h>\n'
        "int main(void) { rig_controller c; rig_reset(&c, 0.0, 0.0);\n"
        'printf("%.17g\\n", rig_step(&c, 0.0, 0.0)); return 0; }\n',
        encoding="utf-8",
    )
    subprocess.run([CC, *FLAGS, "-I", str(out), str(main_c), str(out / "flexjoint_controller.c"),
                    "-o", str(out / "main"), "-lm"], check=True)  # fmt: skip
    printed = float(subprocess.run([str(out / "main")], capture_output=True, text=True).stdout)
    ctrl = flexjoint.digital_controller(flexjoint.load_scenario("position-4096"))
    ctrl.reset(0.0, 0.0)
    assert printed == ctrl.step(0.0, 0.0)


def test_statespace_of_the_paper_design_reproduces_the_printed_numbers(
    position: flexjoint.Scenario,
) -> None:
    """Through python-control alone: ‖GF‖∞ of (51) (``control.norm``, 0.7708 printed,
    0.77098 with g = 9.8) and eig(A + B K_f) by closing the error system with K_f
    (``control.feedback``), eig(A − K_l C) as the poles of GF besides F's −1/T,
    all to the printed 4 decimals."""
    design = position.design
    gf = design.gf_statespace()
    assert control.norm(gf, p="inf") == pytest.approx(0.77098, abs=1e-5)
    closed = control.feedback(design.error_statespace(), control.ss([], [], [], design.Kf), sign=1)
    printed_feedback = [-11.7790, -1.0688, -0.7171 + 0.6772j, -0.7171 - 0.6772j]
    printed_observer = [-9.1324 + 0.4278j, -9.1324 - 0.4278j, -9.1849 + 2.8473j, -9.1849 - 2.8473j]
    for poles, printed in ((control.poles(closed), printed_feedback),
                           (control.poles(gf), [*printed_observer, -1 / 0.03])):  # fmt: skip
        for p in printed:
            assert np.min(np.abs(poles - p)) < 1e-4
    assert design.error_statespace().input_labels == ["u_e"]


def test_digital_statespace_is_the_zoh_of_the_continuous_one(
    position: flexjoint.Scenario,
) -> None:
    """``DigitalController.to_statespace()`` equals python-control's own ``c2d`` (zoh)
    of ``Controller.to_statespace()`` in the sampled inputs (an independent
    discretisation, matrix exponential of the balanced pair vs scipy's): Φ and Γ to
    1e-9 relative (the tracker's γ⁴ entries make the matrices span 12 decades)."""
    ctrl = flexjoint.digital_controller(position, 1e-3)
    continuous = ctrl.controller.to_statespace()
    assert continuous.input_labels[0] == "q" and "tau" in continuous.input_labels
    sampled = [i for i, name in enumerate(continuous.input_labels) if name != "tau"]
    reference = control.c2d(continuous[:, sampled], 1e-3, "zoh")
    digital = ctrl.to_statespace()
    assert digital.dt == 1e-3
    n_s = len(sampled)
    for mine, theirs in ((digital.A, reference.A), (digital.B[:, :n_s], reference.B)):
        row_scale = np.abs(theirs).max(axis=1, keepdims=True)
        assert np.all(np.abs(mine - theirs) <= 1e-9 * row_scale)


@needs_cc
@pytest.mark.parametrize("label", ["position-4096", "paper-position zoh"])
def test_exported_reference_input_equals_the_python_controller(tmp_path: Path, label: str) -> None:
    """``fj_set_target`` and ``fj_step_reference`` against ``set_target`` and
    ``step_reference`` of the digital controller, over 20 s of the scenario's own
    readings: three set-point changes (1.0, -0.5 and 0.8 rad at 2, 6 and 10 s), then
    the paper's trajectory (52) from a planner from 14 s on, one sample of it NaN.
    Set-points: bit for bit (the reference's parts are one product each, exact in any
    order). The planner's samples: numpy's five-term products and C's loops may round
    differently, and the loop carries that on; bound 1e-11 of the largest |τ|, as for
    the exported moving references. A NaN reference is not used and counts a fault;
    a target that is NaN or beyond the measurement bound is refused (C returns -1)."""
    scenario = CASES[label]
    export_c(scenario, tmp_path / "c")
    lib = _compile(tmp_path / "c")
    run = flexjoint.simulate(scenario, allow_uncertified=True)
    q = np.ascontiguousarray(run.extra["q_measured"][:20000])
    theta = np.ascontiguousarray(run.extra["theta_measured"][:20000])
    n, ts = q.size, scenario.digital.sample_time  # type: ignore[union-attr]
    target = np.full(n, np.nan)
    target[[2000, 6000, 10000]] = (1.0, -0.5, 0.8)
    planner = np.zeros(n, dtype=np.intc)
    planner[14000:] = 1
    r = np.zeros((n, 5))
    r[14000:] = flexjoint.reference.paper_trajectory().evaluate(np.arange(14000, n) * ts).T
    r[17000, 2] = np.nan
    P = ctypes.POINTER(ctypes.c_double)
    exported, faults = np.zeros(n), np.zeros(1)
    refused = lib.harness_reference(
        q[0], theta[0], q.ctypes.data_as(P), theta.ctypes.data_as(P), n,
        target.ctypes.data_as(P), planner.ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
        r.ctypes.data_as(P), exported.ctypes.data_as(P), faults.ctypes.data_as(P),
    )  # fmt: skip
    ctrl = flexjoint.digital_controller(scenario, allow_uncertified=True)
    ctrl.reset(q[0], theta[0])
    python = np.empty(n)
    for i in range(n):
        if np.isfinite(target[i]):
            ctrl.set_target(float(target[i]))
        python[i] = ctrl.step_reference(q[i], theta[i], r[i]) if planner[i] else ctrl.step(
            q[i], theta[i]
        )
    np.testing.assert_array_equal(exported[:14000], python[:14000])
    assert np.max(np.abs(exported - python)) <= 1e-11 * np.max(np.abs(python))
    assert refused == 2 and faults[0] == ctrl.events["faults"] == 1
    for bad in (math.nan, 1e300):
        with pytest.raises(ParameterError, match="set_target needs a finite q_target"):
            ctrl.set_target(bad)


@needs_cc
def test_export_without_a_discretization_takes_digital_controllers(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """paper-tracking sets no [controller] discretization: at 1 ms zoh's loop is unstable
    (spectral radius 1.0062), so ``digital_controller(scenario, 1e-3)`` takes foh; the
    export takes the same, says so, and computes its torques: to 1e-11 of the largest
    |τ| on this moving reference, as every exported moving reference."""
    out = tmp_path / "c"
    assert main(["export", "paper-tracking", "--sample-time", "1e-3", "--out", str(out)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("discretization foh at Ts = 0.001 s (the first of zoh, foh and")
    scenario = flexjoint.load_scenario("paper-tracking")
    ctrl = flexjoint.digital_controller(scenario, 1e-3)
    assert ctrl.settings.discretization is Discretization.FOH
    lib = _compile(out)
    run = flexjoint.simulate(dataclasses.replace(scenario, digital=ctrl.settings, duration=5.0))
    q, theta = run.extra["q_measured"].copy(), run.extra["theta_measured"].copy()
    ctrl.reset(q[0], theta[0])
    python = np.array([ctrl.step(a, b) for a, b in zip(q, theta, strict=True)])
    exported = _c_torques(lib, q, theta)
    assert np.max(np.abs(exported - python)) <= 1e-11 * np.max(np.abs(python))


def test_export_of_a_continuous_scenario_defaults_to_1_khz(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """Without --sample-time a scenario that sets none exports its 1 kHz loop, says so,
    and writes exactly the files --sample-time 1e-3 writes."""
    default, explicit = tmp_path / "default", tmp_path / "explicit"
    assert main(["export", "paper-position", "--out", str(default)]) == 0
    assert "Ts = 0.001 s" in capsys.readouterr().out
    assert main(["export", "paper-position", "--sample-time", "1e-3", "--out", str(explicit)]) == 0
    for name in ("flexjoint_controller.h", "flexjoint_controller.c"):
        assert (default / name).read_bytes() == (explicit / name).read_bytes()
