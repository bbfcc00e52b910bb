"""Speed of the exported C controller: ``fj_step`` over recorded readings.

Target: ``fj_step`` ≤ 0.5 µs per call, median. The
controller is ``flexjoint export position-4096 --sample-time 1e-3``, compiled
with ``cc -std=c99 -O2``; a C loop calls it over the readings of a 20 s
closed-loop run (20 001 samples), 31 times, and reports the median per call.
Baseline in the same session: ``DigitalController.step`` called from Python
over the same readings (its compiled update behind one Python call).

Run: ``.venv/bin/python benchmarks/bench_export.py``.
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import flexjoint
from flexjoint.export import export_c

TIMER = r"""#define _POSIX_C_SOURCE 199309L
#include "flexjoint_controller.h"
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

int main(int argc, char **argv)
{
    FILE *f = fopen(argv[1], "rb");
    long n = atol(argv[2]), repeat, i;
    double *q = malloc(sizeof(double) * n), *theta = malloc(sizeof(double) * n), sink = 0.0;
    fj_controller c;
    (void)argc;
    if (fread(q, sizeof(double), n, f) != (size_t)n) return 1;
    if (fread(theta, sizeof(double), n, f) != (size_t)n) return 1;
    fclose(f);
    for (repeat = 0; repeat < 31; ++repeat) {
        struct timespec a, b;
        fj_reset(&c, q[0], theta[0]);
        clock_gettime(CLOCK_MONOTONIC, &a);
        for (i = 0; i < n; ++i) sink += fj_step(&c, q[i], theta[i]);
        clock_gettime(CLOCK_MONOTONIC, &b);
        printf("%.17g\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / n);
    }
    fprintf(stderr, "%g\n", sink);
    return 0;
}
"""


def main() -> None:
    compiler = shutil.which("cc")
    if compiler is None:
        raise SystemExit("no C compiler (cc) on this machine")
    scenario = flexjoint.load_scenario("position-4096")
    run = flexjoint.simulate(scenario)
    q, theta = run.extra["q_measured"], run.extra["theta_measured"]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "ctrl"
        export_c(scenario, out, 1e-3)
        (out / "timer.c").write_text(TIMER, encoding="utf-8")
        binary = out / "timer"
        subprocess.run(
            [compiler, "-std=c99", "-O2", "-I", str(out), str(out / "timer.c"),
             str(out / "flexjoint_controller.c"), "-o", str(binary), "-lm"],
            check=True,
        )  # fmt: skip
        readings = out / "readings.bin"
        readings.write_bytes(np.concatenate([q, theta]).astype(np.float64).tobytes())
        printed = subprocess.run(
            [str(binary), str(readings), str(q.size)], capture_output=True, text=True, check=True
        ).stdout.split()
    c_ns = statistics.median(float(x) for x in printed)
    ctrl = flexjoint.digital_controller(scenario)
    python = []
    for _ in range(11):
        ctrl.reset(q[0], theta[0])
        start = time.perf_counter_ns()
        for a, b in zip(q, theta, strict=True):
            ctrl.step(a, b)
        python.append((time.perf_counter_ns() - start) / q.size)
    py_ns = statistics.median(python)
    print(f"fj_step (C, -O2):            {c_ns:7.1f} ns median per call (target ≤ 500 ns)")
    print(f"DigitalController.step:      {py_ns:7.1f} ns median -> C is {py_ns / c_ns:.0f}× faster")


if __name__ == "__main__":
    main()
