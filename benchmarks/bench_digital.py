"""Speed of the digital controller: ``ctrl.step()`` and a 20 s sampled-data run.

Targets: ``step()`` from a plain Python loop
≤ 5 µs median; a 20 s run of the position preset at 1 kHz with 4 plant
substeps ≤ 20 ms in-process after warm-up. The Kalman-estimator controller
of ``position-4096`` (10 states, three measured inputs): ``step()`` ≤ 5 µs,
timed against the paper's tracker controller in the same process.

Baselines, timed in the same process:
* step: the same update written with numpy in Python (``x = Φx + Γu``,
  ``v = C_d x``, then the converter (15) with ``math``), what a user would
  write without the compiled step;
* run: the continuous engine on the same preset (``flexjoint.simulate``).
Medians of repeated timings; the machine is shared, so ratios matter more
than absolute times.

Run: ``.venv/bin/python benchmarks/bench_digital.py``.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time

import numpy as np

import flexjoint
from flexjoint import DigitalSettings

CALLS = 20_000


def step_times(step, readings: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    """Median seconds per call over ``readings`` (one call timed at a time)."""
    times = []
    clock = time.perf_counter_ns
    for q in readings:
        start = clock()
        step(q, 0.0)
        times.append(clock() - start)
    return statistics.median(times) * 1e-9


def numpy_step(ctrl: flexjoint.DigitalController):  # type: ignore[no-untyped-def]
    """The baseline: the zoh update and the converter in numpy/Python."""
    d = ctrl.discrete
    n = ctrl.controller.state_size
    Phi, G_q, C = d.Phi, d.Gamma_s[:, 0], d.C_d[:4]
    drive, out, ref = (table[0] for table in ctrl.tables)  # a set-point: constant rows
    p = ctrl.controller.law_params
    x = np.zeros(n)

    def step(q: float, theta: float) -> float:
        nonlocal x
        v = C @ x + out
        xi_s = p[3] * (v[1] * v[1] * math.sin(q) - v[2] * math.cos(q))
        tau = p[0] * (v[0] + ref[4] - xi_s) - p[1] * (q - theta) + p[2] * ref[2]
        x = Phi @ x + G_q * q + drive
        return float(tau)

    return step


def main() -> None:
    position = flexjoint.load_scenario("paper-position")
    ctrl = flexjoint.digital_controller(position, 1e-3)
    ctrl.reset(0.0, 0.0)
    readings = np.linspace(0.0, 1.5, CALLS)
    step_times(ctrl.step, readings[:2000])  # warm-up
    compiled = step_times(ctrl.step, readings)
    baseline = step_times(numpy_step(ctrl), readings)
    print(f"ctrl.step():      {compiled * 1e6:6.2f} µs median (target ≤ 5 µs)")
    print(f"numpy baseline:   {baseline * 1e6:6.2f} µs median -> {baseline / compiled:.1f}× slower")
    kalman = flexjoint.digital_controller(flexjoint.load_scenario("position-4096"))
    kalman.reset(0.0, 0.0)
    step_times(kalman.step, readings[:2000])
    observer = step_times(kalman.step, readings)
    print(
        f"position-4096:    {observer * 1e6:6.2f} µs median (target ≤ 5 µs) -> "
        f"{observer / compiled:.2f}× the tracker controller's step"
    )

    sampled = dataclasses.replace(
        position, digital=DigitalSettings(1e-3, computation_delay=True), torque_limit=50.0
    )
    run = flexjoint.simulate(sampled)
    assert run.ok  # the benchmark times a completed run
    times = []
    for _ in range(21):
        start = time.perf_counter()
        flexjoint.simulate(sampled)
        times.append(time.perf_counter() - start)
    continuous = []
    flexjoint.simulate(position)
    for _ in range(21):
        start = time.perf_counter()
        flexjoint.simulate(position)
        continuous.append(time.perf_counter() - start)
    t_run, t_cont = statistics.median(times), statistics.median(continuous)
    print(f"20 s at 1 kHz:    {t_run * 1e3:6.2f} ms median (target ≤ 20 ms; 4 substeps)")
    ratio = t_run / t_cont
    print(f"continuous run:   {t_cont * 1e3:6.2f} ms median -> sampled/continuous {ratio:.2f}")


if __name__ == "__main__":
    main()
