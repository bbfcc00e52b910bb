"""Speed of an arm's digital loop on encoders, against named baselines in one process.

- The compiled sampled-data loop (``flexjoint.sim.arm_sampled``) on
  ``two-link-4096`` (20 s, 1 kHz, 4096 counts, delay), against the same loop
  driven from Python: ``ArmDigitalController.step`` and the plant's compiled
  ``plant_held`` once per sample (the way the engine ran before it was
  compiled end to end). Both read exact angles here; the torques agree to the bit.
- The same run against one 20 s ``paper-position`` run (the continuous single
  link), the ratio the speed targets are stated in.
- The compiled batch (``simulate_arm_sampled_batch``, threaded across runs) of 40
  drawn arms on the preset's encoders, against the same 40 single runs one after
  the other (rows identical), in runs/s.

Interleaved, medians of repeated runs. Run: ``.venv/bin/python benchmarks/bench_arm_digital.py``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import median_time

import flexjoint
from flexjoint.control.arm_digital import ArmDigitalController
from flexjoint.control.arm_law_kernel import WORK_ROWS
from flexjoint.sim.arm_kernel import plant_held, plant_of, quiet_disturbances
from flexjoint.sim.arm_sampled import PLANT_RESOLUTION, simulate_arm_sampled
from flexjoint.sim.parts import RunOptions
from flexjoint.sim.result import BatchResult, SimulationResult


def numpy_step(digital: object) -> object:
    """The step as it was before it was compiled: numpy's ``evaluate`` and ``advance``."""
    state = {}

    def reset(q: np.ndarray, theta: np.ndarray) -> None:
        digital.reset(q, theta)  # type: ignore[attr-defined]
        state.update(xi=digital._xi.copy(), pending=np.zeros(q.size), k=0)  # type: ignore[attr-defined]

    def step(q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        r = digital._reference(state["k"])  # type: ignore[attr-defined]
        tau, s, f = digital.evaluate(state["xi"], q, theta, r)  # type: ignore[attr-defined]
        acting = state["pending"] if digital.computation_delay else tau  # type: ignore[attr-defined]
        state.update(xi=digital.advance(state["xi"], s, acting, f), pending=tau,  # type: ignore[attr-defined]
                     k=state["k"] + 1)
        return acting

    return type("NumpyStep", (), {"reset": staticmethod(reset), "step": staticmethod(step),
                                  "sample_time": digital.sample_time})()  # type: ignore[attr-defined]


def python_loop(scenario: flexjoint.Scenario, digital: object) -> np.ndarray:
    """The baseline: ``step()`` from Python and ``plant_held`` per sample, no disturbances."""
    arm, n, Ts = scenario.true_arm, scenario.n, digital.sample_time  # type: ignore[attr-defined]
    m = max(1, math.ceil(Ts * arm.spring_frequency() / PLANT_RESOLUTION))
    samples = round(scenario.duration / Ts)
    plant = plant_of(arm)
    quiet = quiet_disturbances(n, 2 * m * samples + 1)
    work = (np.zeros((5, 4 * n)), np.zeros((WORK_ROWS, n)), np.zeros((3, n, n)))
    x = np.concatenate([[s.q for s in scenario.initial_states],
                        [s.theta for s in scenario.initial_states], np.zeros(2 * n)])
    torques = np.zeros((samples + 1, n))
    digital.reset(x[:n], x[n : 2 * n])  # type: ignore[attr-defined]
    for k in range(samples + 1):
        tau = digital.step(x[:n], x[n : 2 * n])  # type: ignore[attr-defined]
        torques[k] = tau
        if k < samples:
            plant_held(x, tau, 2 * m * k, m, Ts / m, plant, quiet, work, math.inf)
    return torques


def main() -> None:
    scenario = flexjoint.load_scenario("two-link-4096")
    exact = dataclasses.replace(scenario, sensor=flexjoint.SensorModel(),
                                disturbances=(flexjoint.Disturbances(),) * scenario.n)
    digital = flexjoint.digital_controller(exact)
    paper = flexjoint.load_scenario("paper-position")

    def compiled() -> object:
        return simulate_arm_sampled(exact.true_arm, digital, exact.disturbances,
                                    exact.initial_state, RunOptions(exact.duration))

    same = np.array_equal(compiled().tau, python_loop(exact, digital))
    flexjoint.simulate(paper)
    old = numpy_step(digital)
    close = np.max(np.abs(python_loop(exact, old) - compiled().tau))  # type: ignore[attr-defined]
    times: dict[str, list[float]] = {"compiled": [], "python": [], "numpy": [], "paper": []}
    for _ in range(3):  # interleaved
        times["compiled"].append(median_time(compiled, 3))
        times["python"].append(median_time(lambda: python_loop(exact, digital), 1))
        times["numpy"].append(median_time(lambda: python_loop(exact, old), 1))
        times["paper"].append(median_time(lambda: flexjoint.simulate(paper), 20))
    med = {k: float(np.median(v)) for k, v in times.items()}
    print(f"two-link-4096, 20 s at 1 kHz: compiled loop {med['compiled'] * 1e3:.0f} ms; "
          f"compiled step() from Python {med['python'] * 1e3:.0f} ms "
          f"({med['python'] / med['compiled']:.1f}x, torques identical: {same}); numpy step "
          f"from Python {med['numpy'] * 1e3:.0f} ms ({med['numpy'] / med['compiled']:.1f}x, "
          f"torques within {close:.1e} N·m)")
    print(f"one 20 s paper-position run {med['paper'] * 1e3:.2f} ms: the arm's digital run is "
          f"{med['compiled'] / med['paper']:.0f}x it")
    batch_against_singles(scenario, digital)


def batch_against_singles(scenario: flexjoint.Scenario, digital: ArmDigitalController) -> None:
    """runs/s of the threaded batch and of single runs on 40 arms of the box."""
    from flexjoint.model.uncertainty import SamplingDesign
    from flexjoint.sim.arm_sampled import simulate_arm_sampled_batch

    box = scenario.arm_box
    arms = [box.plant(scenario.arm, dict(zip(box.dimensions, row, strict=True)))
            for row in box.draw(SamplingDesign.LHS, 40, 0, 0, 40)]
    options = RunOptions(scenario.duration)
    parts = (scenario.joint_disturbances, scenario.initial_states, options)

    def batch() -> BatchResult:
        return simulate_arm_sampled_batch(arms, digital, *parts, sensor=scenario.sensor)

    def singles() -> list[SimulationResult]:
        return [simulate_arm_sampled(arm, digital, *parts, sensor=scenario.sensor)
                for arm in arms]

    rows, runs = batch(), singles()
    same = all(np.array_equal(rows.q[r], run.q) for r, run in enumerate(runs))
    times: dict[str, list[float]] = {"batch": [], "singles": []}
    for _ in range(3):  # interleaved
        times["batch"].append(median_time(batch, 1))
        times["singles"].append(median_time(singles, 1))
    b, o = (float(np.median(times[k])) for k in ("batch", "singles"))
    print(f"40 drawn arms of two-link-4096 on its encoders: batch {len(arms) / b:.1f} runs/s, "
          f"single runs {len(arms) / o:.1f} runs/s ({o / b:.1f}x; rows identical: {same})")


if __name__ == "__main__":
    main()
