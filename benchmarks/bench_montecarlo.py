"""Throughput of the batch engine on the 20 s position preset, and memory at scale.

Target: ≥ 2000 runs/s on this 2-core machine,
continuous, each run within 1e-6 rad of the single-run engine; memory bounded
(chunking) for 100 000 runs.

Baseline, timed in the same process: the same RK4, the same controller
matrices and the same plant and converter sources (both are written to take
numpy arrays), vectorised across the runs with numpy — what one would write
without a compiled kernel. Medians of repeated timings.

Run: ``.venv/bin/python benchmarks/bench_montecarlo.py [--scale-runs 100000]``.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import median_time

import flexjoint
from flexjoint.analysis.montecarlo import Study, execute
from flexjoint.control.converter import converter_torque
from flexjoint.control.registry import design_controller
from flexjoint.model.plant import plant_accelerations
from flexjoint.model.uncertainty import SamplingDesign
from flexjoint.sim.common import closed_loop_start
from flexjoint.sim.dispatch import simulate_batch, simulate_plant


def plants(scenario: flexjoint.Scenario, n: int) -> list:
    box = scenario.uncertainty
    assert box is not None
    values = box.draw(SamplingDesign.LHS, n, 1, 0, n)
    return [box.plant(scenario.nominal, dict(zip(box.dimensions, v, strict=True))) for v in values]


def numpy_batch(scenario: flexjoint.Scenario, runs: list) -> np.ndarray:
    """Classical RK4 across all runs at once with numpy, at the step its stability needs
    (``h·λ_max = 1``, λ_max the controller's fastest mode); returns q at the nodes."""
    ctrl = design_controller(scenario.design)
    rk4 = flexjoint.SolverOptions(step=1.0 / ctrl.fastest_mode)
    grid = rk4.grid(scenario.output_step, ctrl.fastest_mode, scenario.duration)
    times = grid.half_step_times()
    ref = scenario.reference.evaluate(times)
    drive, out_drive = ctrl.state_drive(ref), ctrl.output_drive(ref)
    dist = scenario.disturbances.time_signals(times)
    visc = scenario.disturbances.velocity_matrix()
    blockT, n_c, m = ctrl.block_transposed, ctrl.state_size, ctrl.n_meas
    p = ctrl.law_params
    mgL, I, J, K = (np.array([getattr(r, k) for r in runs]) for k in ("mgL", "I", "J", "K"))  # noqa: E741 - the paper's symbol
    limit = scenario.torque_limit

    def f(X: np.ndarray, j: int) -> np.ndarray:
        acc = np.concatenate([X[:, 4:], X[:, :m]], axis=1) @ blockT
        v = acc[:, n_c : n_c + 4] + out_drive[j]
        q, theta, q_dot, theta_dot = X[:, 0], X[:, 1], X[:, 2], X[:, 3]
        tau = converter_torque(v[:, 0], q, theta, v[:, 1], v[:, 2], ref[2, j], ref[4, j], *p)
        tau = np.clip(tau, -limit, limit)
        eps1 = dist[0, j] + visc[0, 0] * q_dot + visc[0, 1] * theta_dot
        eps2 = dist[1, j] + visc[1, 0] * q_dot + visc[1, 1] * theta_dot
        q_ddot, theta_ddot = plant_accelerations(q, theta, tau, eps1, eps2, mgL, I, J, K)
        dxc = acc[:, :n_c] + drive[j] + np.outer(tau, ctrl.b_tau)
        return np.column_stack([q_dot, theta_dot, q_ddot, theta_ddot, dxc])

    X = np.tile(closed_loop_start(scenario.initial_state, scenario.reference, ctrl), (len(runs), 1))
    h = grid.step
    Q = np.empty((len(runs), grid.n_steps + 1))
    Q[:, 0] = X[:, 0]
    k1 = f(X, 0)
    for step in range(grid.n_steps):
        j = 2 * step
        k2 = f(X + 0.5 * h * k1, j + 1)
        k3 = f(X + 0.5 * h * k2, j + 1)
        k4 = f(X + h * k3, j + 2)
        X = X + h / 6 * (k1 + 2 * (k2 + k3) + k4)
        k1 = f(X, j + 2)
        Q[:, step + 1] = X[:, 0]
    return Q


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=2000)
    parser.add_argument("--scale-runs", type=int, default=100_000)
    args = parser.parse_args()
    scenario = flexjoint.load_scenario("paper-position")
    simulate_batch(scenario, plants(scenario, 16))  # compile / load the cache
    # first, so the peak RSS is the chunked study's own; a tenth, then all: bounded
    # memory shows as the same peak
    for n in (args.scale_runs // 10, args.scale_runs):
        study = Study(scenario, n, seed=1)  # the command line's chunks (its default size)
        start = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            execute(study, Path(tmp) / "mc")
        elapsed = time.perf_counter() - start
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(
            f"{n:7d} runs in chunks of {study.chunk_size}: {elapsed:6.1f} s "
            f"({n / elapsed:.0f} runs/s "
            f"with metrics and storage), peak RSS so far {peak:.0f} MB"
        )

    runs = plants(scenario, args.runs)
    t_batch = median_time(lambda: simulate_batch(scenario, runs), 5)
    base_runs = runs[:500]
    t_numpy = median_time(lambda: numpy_batch(scenario, base_runs), 3) * len(runs) / len(base_runs)
    print(f"batch engine:    {len(runs) / t_batch:8.0f} runs/s  ({t_batch:.3f} s for {len(runs)})")
    print(
        f"numpy baseline:  {len(runs) / t_numpy:8.0f} runs/s  -> batch is "
        f"{t_numpy / t_batch:.1f}x faster"
    )
    batch = simulate_batch(scenario, runs[:64])
    index = np.round(batch.t / scenario.output_step).astype(int)
    worst = max(
        float(
            np.max(
                np.abs(
                    simulate_plant(scenario, runs[i]).q[index] - batch.q[i]
                )
            )
        )
        for i in (0, 13, 63)
    )
    print(f"accuracy:        max |q_batch - q_single| = {worst:.1e} rad (target <= 1e-6)")


if __name__ == "__main__":
    main()
