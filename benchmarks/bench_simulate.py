"""Speed of one 20 s paper scenario against scipy solve_ivp, in the same process.

Baseline: scipy.integrate.solve_ivp, LSODA, with the plain-Python right-hand
side of tests/independent_solver.py, at the loosest tolerance whose link angle
is within 1e-6 rad of a DOP853 rtol-1e-10 reference (the accuracy bar the
flexjoint engine is tested to). Both are timed here, medians of repeated runs,
and the ratio is printed. Cold and warm whole-process times (numba cache
empty, then filled) are measured with fresh interpreters.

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

import flexjoint  # noqa: E402

CASES = {"paper-position": ind.POSITION, "paper-tracking": ind.TRACKING}


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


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
        rtol = 1e-6
        while True:
            _, y = ind.solve(case, 20.0, method="LSODA", rtol=rtol)
            base_error = float(np.max(np.abs(y[0] - y_ref[0])))
            if base_error <= 1e-6 or rtol <= 1e-10:
                break
            rtol /= 10
        base = median_time(lambda c=case, r=rtol: ind.solve(c, 20.0, method="LSODA", rtol=r), 3)
        print(
            f"{name:15s} flexjoint {ours * 1e3:7.2f} ms (|q err| {our_error:.1e} rad)   "
            f"LSODA rtol {rtol:.0e} {base * 1e3:8.1f} ms (|q err| {base_error:.1e})   "
            f"ratio {base / ours:6.0f}x"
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
