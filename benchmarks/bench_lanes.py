"""Where a sample of the encoder batch goes: the controller's update against the rest.

The digital batch engine (``sim.sampled_lanes_kernel``) advances eight plants a
thread, a sample at a time: the encoders' readings, the controller's update
(``control.digital_lanes.digital_step_lanes``), one RK4 step of the plants per
plant substep, the records. This times one group of eight lanes in one thread, all
of it, then the controller's update alone on the readings of that run (the same
compiled function, called from a loop compiled here with the same options), and
prints the split per sample of the group and per run-sample.

Both are compiled in this process, with LLVM's superword vectoriser on as the engine
compiles them, so the split compares like with like. Medians of repeated timings.

Run: ``.venv/bin/python benchmarks/bench_lanes.py [--preset position-4096]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba
import numpy as np
from bench_montecarlo import plants

import flexjoint
from flexjoint.control.digital_lanes import LANE_ROWS, LANES, digital_step_lanes
from flexjoint.control.digital_layout import MEMORY_SIZE
from flexjoint.sim.assembly import run_options, scenario_controller
from flexjoint.sim.compilation import superword_vectorisation
from flexjoint.sim.digital_build import link_digital_controller
from flexjoint.sim.sampled import digital_batch_arguments
from flexjoint.sim.sampled_lanes_kernel import run_sampled_lanes


@numba.njit(error_model="numpy")
def controller_only(q_read, theta_read, controller):  # pragma: no cover - compiled
    """The controller's update over ``q_read.shape[0]`` samples for :data:`LANES` lanes
    reading ``q_read[k]``, ``theta_read[k]`` (W,); returns the last commands."""
    block, xi0, scratch0, tables, law, law_params, limits, memory0 = controller
    n = xi0.shape[0]
    xi = np.empty((n, LANES))
    scratch = np.empty((n, LANES))
    memory = np.empty((MEMORY_SIZE, LANES))
    for w in range(LANES):
        xi[:, w] = xi0
        scratch[:, w] = scratch0
        memory[:, w] = memory0
    lanes = np.zeros((LANE_ROWS, LANES))
    command = np.empty(LANES)
    for k in range(q_read.shape[0]):
        digital_step_lanes(q_read[k], theta_read[k], k, block, xi, scratch, tables, law,
                           law_params, limits, memory, lanes, command)  # fmt: skip
    return command


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="position-4096")
    parser.add_argument("--repeats", type=int, default=9)
    args = parser.parse_args()
    scenario = flexjoint.load_scenario(args.preset)
    if scenario.is_arm or scenario.digital is None:
        raise SystemExit(f"{args.preset} is not a single link with a digital loop")
    controller, refusal = scenario_controller(scenario)
    if controller is None:
        raise SystemExit(refusal)
    ctrl = link_digital_controller(scenario, controller=controller)
    drawn = plants(scenario, LANES)
    kernel_args, _ = digital_batch_arguments(
        drawn, scenario.joint_disturbances[0], ctrl, scenario.initial_states[0],
        run_options(scenario), scenario.sensor, scenario.actuator, ctrl.sample_time,
    )  # fmt: skip
    x0, grid, models, sensor, lag, controller_args, every = kernel_args
    n_samples = grid[0]
    n_rec = n_samples // every + 1

    def records() -> tuple:
        return (np.zeros((LANES, n_rec)), np.zeros((LANES, n_rec)), np.zeros((LANES, n_rec)),
                np.zeros(LANES, dtype=np.int64), np.zeros(LANES, dtype=np.int64))  # fmt: skip

    with superword_vectorisation():  # as the engine compiles them
        done = records()
        run_sampled_lanes(x0, grid, models, sensor, lag, controller_args, every, 0, done)
        q_read = np.ascontiguousarray(done[0].T[: n_samples + 1])
        theta_read = np.ascontiguousarray(done[1].T[: n_samples + 1])
        controller_only(q_read[:2], theta_read[:2], controller_args)

    whole, alone = [], []
    for _ in range(args.repeats):  # interleaved
        out = records()
        start = time.perf_counter()
        run_sampled_lanes(x0, grid, models, sensor, lag, controller_args, every, 0, out)
        whole.append(time.perf_counter() - start)
        start = time.perf_counter()
        controller_only(q_read, theta_read, controller_args)
        alone.append(time.perf_counter() - start)
    per_sample = 1e9 / (n_samples + 1)
    t_whole = statistics.median(whole) * per_sample
    t_ctrl = statistics.median(alone) * per_sample
    print(f"{args.preset}: {LANES} lanes in one thread, {n_samples + 1} samples, "
          f"{grid[1]} plant substep(s) a sample (median of {args.repeats})")  # fmt: skip
    print(f"  a sample of the group   {t_whole:7.0f} ns   ({t_whole / LANES:5.1f} ns a run-sample)")
    print(f"  the controller's update {t_ctrl:7.0f} ns   ({t_ctrl / t_whole:5.1%})")
    print(f"  the rest (plant, encoders, records) {t_whole - t_ctrl:7.0f} ns")


if __name__ == "__main__":
    main()
