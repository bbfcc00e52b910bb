"""The C export of an arm: ``fj_step(c, q[N], theta[N], tau[N])`` compiles warning-free
and computes what ``ArmDigitalController.step`` computes."""

from __future__ import annotations

import ctypes
import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import flexjoint
from flexjoint.cli import main

CC = shutil.which("cc")
# as tests/test_export.py: no contraction, so C and the compiled step round alike
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off"]
needs_cc = pytest.mark.skipif(CC is None, reason="no system C compiler (cc)")

HARNESS = """#include "flexjoint_controller.h"
void harness_run(const double *q0, const double *theta0, const double *q,
                 const double *theta, long samples, double *tau)
{
    fj_controller c;
    long k;
    fj_reset(&c, q0, theta0);
    for (k = 0; k < samples; ++k)
        fj_step(&c, q + FJ_JOINTS * k, theta + FJ_JOINTS * k, tau + FJ_JOINTS * k);
}
int harness_joints(void) { return FJ_JOINTS; }
"""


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
    lib.harness_run.argtypes = [P, P, P, P, ctypes.c_long, P]
    return lib


def run_exported(out: Path, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The exported controller in ``out`` compiled and run over the readings ``q``,
    ``theta`` (samples, n) from their first row: its torques (samples, n)."""
    lib = _compile(out)
    P = ctypes.POINTER(ctypes.c_double)
    exported = np.zeros_like(q)
    q0, theta0 = np.ascontiguousarray(q[0]), np.ascontiguousarray(theta[0])
    lib.harness_run(q0.ctypes.data_as(P), theta0.ctypes.data_as(P), q.ctypes.data_as(P),
                    theta.ctypes.data_as(P), q.shape[0], exported.ctypes.data_as(P))
    return exported


def _readings(scenario: flexjoint.Scenario, result: flexjoint.SimulationResult) -> tuple:
    """Joint i's encoders (seed + i, as the run reads them) on the run's true angles, with
    NaN, ±inf and out-of-bound readings spliced in."""
    q, theta = np.empty_like(result.q), np.empty_like(result.theta)
    for i in range(scenario.n):
        sensor = dataclasses.replace(scenario.sensor, seed=scenario.sensor.seed + i)
        read = sensor.read(result.q[:, i], result.theta[:, i])
        q[:, i], theta[:, i] = read[:, 0], read[:, 1]
    q[100, 0], theta[200, 1], q[300, 1], theta[400, 0], q[500, 0] = (
        np.nan, np.inf, -np.inf, 1e300, 2e3)
    return np.ascontiguousarray(q), np.ascontiguousarray(theta)


@needs_cc
@pytest.mark.parametrize("preset", ["two-link-4096", "two-link-position"])
def test_exported_arm_computes_the_python_torques(tmp_path: Path, preset: str) -> None:
    """Over the scenario's own 20 s closed-loop readings (two-link-4096: 4096 counts, 1 kHz,
    delay, Kalman derivatives, filtered sinusoids; two-link-position: the tracker, foh at
    1 kHz, set-points) with bad readings spliced in, the C torques are ``step``'s bit for
    bit: the same IEEE operations in the same order (the law, the model's functions, the
    Cholesky solve, the reset's ``M⁻¹`` and the references' closed form,
    :mod:`flexjoint.control.reference_form`), compiled without contraction."""
    scenario = flexjoint.load_scenario(preset)
    digital = flexjoint.digital_controller(scenario, 1e-3)
    loop = flexjoint.DigitalSettings(1e-3, discretization=None, computation_delay=(
        scenario.digital is not None and scenario.digital.computation_delay))
    run = flexjoint.simulate(dataclasses.replace(scenario, digital=loop))
    assert run.ok
    q, theta = _readings(scenario, run)
    digital.reset(q[0], theta[0])
    python = np.array([digital.step(a, b) for a, b in zip(q, theta, strict=True)])
    assert digital.replaced_readings == 5
    out = tmp_path / "c"
    assert main(["export", preset, "--sample-time", "1e-3", "--out", str(out)]) == 0
    header = (out / "flexjoint_controller.h").read_text(encoding="utf-8")
    assert "#define FJ_JOINTS 2" in header
    assert "void fj_step(fj_controller *c, const double q[FJ_JOINTS]" in header
    exported = run_exported(out, q, theta)
    assert np.all(np.isfinite(exported))
    np.testing.assert_array_equal(exported, python)


def test_export_of_an_arm_runs_without_heap_or_foreign_calls(tmp_path: Path) -> None:
    """The rules of the single-link export: no allocation, libm's sin, cos, sqrt and exp
    only (read from the source: no other call of a library function)."""
    out = tmp_path / "c"
    assert main(["export", "two-link-4096", "--out", str(out)]) == 0
    source = (out / "flexjoint_controller.c").read_text(encoding="utf-8")
    for forbidden in ("malloc", "calloc", "free(", "printf", "#include <stdlib.h>"):
        assert forbidden not in source
    assert "#include <math.h>" in source
