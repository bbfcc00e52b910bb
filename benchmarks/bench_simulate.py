"""Speed of one 20 s paper scenario against scipy solve_ivp, in the same process.

Baseline: scipy.integrate.solve_ivp, LSODA, with the plain-Python right-hand
side of tests/independent_solver.py, called as a user would (atol = rtol) and
with absolute tolerances scaled by γ^k on the tracker states (much faster for
LSODA), each at the loosest tolerance whose
link angle is (a) within 1e-6 rad, the accuracy bar of the tests, and (b) as
accurate as flexjoint's run, both against a DOP853 rtol-1e-10 reference.
Both are timed here, medians of repeated runs, and the ratio is printed.
Cold and warm whole-process times (numba cache empty, then filled) are
measured with fresh interpreters.

Run: ``make bench`` or ``.venv/bin/python benchmarks/bench_simulate.py``.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import independent_solver as ind  # noqa: E402
from timing import median_time  # noqa: E402

import flexjoint  # noqa: E402

CASES = {"paper-position": ind.POSITION, "paper-tracking": ind.TRACKING}


def loosest_lsoda(
    case: ind.PaperCase, q_ref: np.ndarray, bar: float, scaled: bool
) -> tuple[float, float]:
    """Loosest LSODA rtol (decades from 1e-6) whose |q error| is within ``bar``.

    The search stops at 1e-12 (scaled atol) or 1e-10 (atol = rtol, where each
    tighter decade costs 10x more and LSODA stalls near 1e-8 rad); if the bar is
    not reached there, the ratio printed is a lower bound.
    """
    rtol, floor = 1e-6, (1e-12 if scaled else 1e-10)
    while True:
        _, y = ind.solve(case, 20.0, method="LSODA", rtol=rtol, scaled_atol=scaled)
        error = float(np.max(np.abs(y[0] - q_ref)))
        if error <= bar or rtol <= floor * 1.0001:
            return rtol, error
        rtol /= 10


def whole_process(code: str, cache_dir: str) -> float:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    print("one 20 s run, 1 ms output grid; medians")
    for name, case in CASES.items():
        scenario = flexjoint.load_scenario(name)
        result = flexjoint.simulate(scenario)  # warm-up (compile or load cache)
        ours = median_time(lambda s=scenario: flexjoint.simulate(s), 51)
        _, y_ref = ind.solve(case, 20.0, method="DOP853", rtol=1e-10)
        our_error = float(np.max(np.abs(result.q - y_ref[0])))
        # the baseline at two accuracies: the tested bar (1e-6 rad) and equal to ours
        # (floored at 1e-9 rad: tighter tolerances only chase the γ³ rounding); with
        # atol scaled on the tracker states, and (position only: it takes minutes on
        # the tracking preset) as a user would call it, atol = rtol
        bars = (("1e-6 bar", 1e-6), ("equal accuracy", max(our_error, 1e-9)))
        modes = (True, False) if name == "paper-position" else (True,)
        for scaled in modes:
            for label, bar in bars:
                rtol, base_error = loosest_lsoda(case, y_ref[0], bar, scaled)
                repeats = 3 if rtol >= 1e-8 else 1
                base = median_time(
                    lambda c=case, r=rtol, a=scaled: ind.solve(
                        c, 20.0, method="LSODA", rtol=r, scaled_atol=a
                    ),
                    repeats,
                )
                atol = "scaled atol" if scaled else "atol = rtol"
                bound = "" if base_error <= bar else " (bar not reached: lower bound)"
                print(
                    f"{name:15s} {label:14s} flexjoint {ours * 1e3:6.2f} ms "
                    f"(|q err| {our_error:.1e}) | LSODA {atol} rtol {rtol:.0e} "
                    f"{base * 1e3:8.1f} ms (|q err| {base_error:.1e}) | ratio {base / ours:5.0f}x"
                    + bound
                )
    with tempfile.TemporaryDirectory() as cache:
        code = "import flexjoint; flexjoint.simulate(flexjoint.load_scenario('paper-position'))"
        cold = whole_process(code, cache)
        warm = statistics.median(whole_process(code, cache) for _ in range(3))
        print(
            f"whole process, one simulate: cold (empty numba cache) {cold:.2f} s, warm {warm:.2f} s"
        )
        with tempfile.TemporaryDirectory() as out:
            code = f"from flexjoint.cli import main; main(['reproduce', '--out', {out!r}])"
            cold = whole_process(code, cache + "-r")
            warm = statistics.median(whole_process(code, cache + "-r") for _ in range(3))
        print(f"whole process, flexjoint reproduce: cold {cold:.2f} s, warm {warm:.2f} s")


if __name__ == "__main__":
    main()
