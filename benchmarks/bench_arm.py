"""Speed of the two-link arm engine against scipy solve_ivp, in the same process.

Baseline: scipy.integrate.solve_ivp, LSODA at rtol = atol = 1e-10, with a
plain-numpy right-hand side of the same closed loop (the controller's
matrices, ``ArmController.torque`` and the model's link accelerations), over
the first second of ``two-link-position``; the two agree to about 4e-10 rad,
the RK4 engine's own error at its automatic step. Also the batch engine's
throughput on the preset (10 s runs), and its ratio to one-by-one runs. Last,
one 20 s run of ``two-link-kalman`` (Kalman derivatives: two more small solves
per evaluation) against ``two-link-tracking`` (the tracker), interleaved in the
same process. Medians of repeated runs.

Run: ``.venv/bin/python benchmarks/bench_arm.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from arm_loop_numpy import closed_loop_rhs
from timing import median_time

import flexjoint
from flexjoint.control.arm_eid import arm_eid_controller
from flexjoint.model.uncertainty import SamplingDesign
from flexjoint.sim.arm import simulate_arm, simulate_arm_batch
from flexjoint.sim.parts import RunOptions


def main() -> None:
    scenario = flexjoint.load_scenario("two-link-position")
    controller = arm_eid_controller(scenario.arm_design)
    arm, n = scenario.true_arm, scenario.n
    parts = (controller, scenario.references, scenario.joint_disturbances, scenario.initial_states)
    rhs = closed_loop_rhs(scenario, controller)

    second = RunOptions(1.0, scenario.output_step)
    short = simulate_arm(arm, *parts, second)
    x0 = np.concatenate([np.zeros(4 * n), short.controller_states[0]])

    def lsoda() -> np.ndarray:
        sol = solve_ivp(rhs, (0.0, 1.0), x0, method="LSODA", rtol=1e-10, atol=1e-10,
                        t_eval=short.t)
        return np.asarray(sol.y[:n].T)

    error = float(np.max(np.abs(lsoda() - short.q)))
    t_engine = median_time(lambda: simulate_arm(arm, *parts, second), 15)
    t_lsoda = median_time(lsoda, 3)
    print(f"1 s of two-link-position: engine {t_engine * 1e3:.1f} ms, LSODA {t_lsoda:.2f} s "
          f"({t_lsoda / t_engine:.0f}x), max |q_engine - q_lsoda| {error:.1e} rad")

    box = scenario.arm_box
    arms = [box.plant(scenario.arm, dict(zip(box.dimensions, row, strict=True)))
            for row in box.draw(SamplingDesign.LHS, 400, 0, 0, 400)]
    full = (RunOptions(scenario.duration, scenario.output_step),)
    simulate_arm_batch(arms[:2], *parts, *full)  # compile or load
    t_one = median_time(lambda: simulate_arm(arms[0], *parts, *full), 7)
    t_batch = median_time(lambda: simulate_arm_batch(arms, *parts, *full), 3)
    print(f"10 s runs: one run {t_one * 1e3:.0f} ms ({1 / t_one:.1f} runs/s), batch of "
          f"{len(arms)}: {len(arms) / t_batch:.1f} runs/s ({t_one * len(arms) / t_batch:.2f}x "
          "one by one)")

    times: dict[str, list[float]] = {"two-link-tracking": [], "two-link-kalman": []}
    runs = {}
    for name in times:
        preset = flexjoint.load_scenario(name)
        runs[name] = (preset.true_arm, arm_eid_controller(preset.arm_design), preset.references,
                      preset.disturbances, preset.initial_state,
                      RunOptions(preset.duration, preset.output_step))
        simulate_arm(*runs[name])  # compile or load
    for _ in range(3):  # interleaved: the machine's load drifts
        for name in times:
            times[name].append(median_time(lambda name=name: simulate_arm(*runs[name]), 3))
    tracker, kalman = (float(np.median(times[k])) for k in times)
    print(f"20 s run: two-link-tracking {tracker * 1e3:.0f} ms, two-link-kalman "
          f"{kalman * 1e3:.0f} ms ({kalman / tracker:.2f}x)")


if __name__ == "__main__":
    main()
