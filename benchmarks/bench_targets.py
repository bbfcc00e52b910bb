"""The speed targets of the encoder and arm paths, as ratios to the paper's preset.

Two measures, each against a baseline timed in the same session, interleaved
(the machine is shared and its speed moves by half between sessions; ratios
hold better than absolute times):

* **Studies**: runs/s of ``flexjoint montecarlo PRESET`` as a whole process,
  measured as (N + M runs) minus (M runs) so that start-up and compilation cancel,
  against ``paper-position``'s.
* **One run**: the median in-process time of one ``flexjoint.simulate`` of each
  preset (20 s), against ``paper-position``'s.

Targets (issue 28): ``position-4096`` study ≥ 0.5×, ``two-link-position`` study
≥ 0.2×, one ``two-link-4096`` run ≤ 20× and one ``paper-position`` run ≤ 1 ms.

Run: ``.venv/bin/python benchmarks/bench_targets.py [--repeats 3]`` (a few minutes).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

from timing import median_time

import flexjoint

STUDIES = {  # preset -> (extra runs N, base runs M): N large enough to take about 2-5 s
    "paper-position": (4000, 200),
    "position-4096": (400, 40),
    "tracking-4096": (400, 40),
    "two-link-position": (100, 20),
    "two-link-4096": (60, 20),
}
RUNS = ("paper-position", "position-4096", "two-link-position", "two-link-4096")
FLEXJOINT = str(Path(sys.executable).with_name("flexjoint"))


def _study_seconds(preset: str, runs: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([FLEXJOINT, "montecarlo", preset, "--runs", str(runs), "--seed", "1",
                        "--out", out], check=True, capture_output=True)  # fmt: skip
        return time.perf_counter() - start


def study_rates(repeats: int) -> dict[str, float]:
    """Median runs/s of each study, the presets interleaved in every repeat."""
    rates: dict[str, list[float]] = {name: [] for name in STUDIES}
    for _ in range(repeats):
        for name, (extra, base) in STUDIES.items():
            many = _study_seconds(name, extra + base)
            few = _study_seconds(name, base)
            rates[name].append(extra / max(many - few, 1e-9))
    return {name: statistics.median(values) for name, values in rates.items()}


def run_times(repeats: int) -> dict[str, float]:
    """Median in-process seconds of one run of each preset, after a warm-up run."""
    scenarios = {name: flexjoint.load_scenario(name) for name in RUNS}
    times: dict[str, list[float]] = {name: [] for name in RUNS}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexjoint.FlexjointWarning)
        for scenario in scenarios.values():
            flexjoint.simulate(scenario)  # compile or load the kernels, fill the caches
        for _ in range(repeats):
            for name, scenario in scenarios.items():
                times[name].append(median_time(lambda s=scenario: flexjoint.simulate(s), 3))
    return {name: statistics.median(values) for name, values in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    runs = run_times(args.repeats)
    base = runs["paper-position"]
    print("one 20 s run, in-process (median):")
    for name, seconds in runs.items():
        print(f"  {name:18s} {seconds * 1e3:9.2f} ms   {seconds / base:8.1f}x paper-position")
    rates = study_rates(args.repeats)
    base_rate = rates["paper-position"]
    print("studies, whole processes, (N + M) - M runs (median runs/s):")
    for name, rate in rates.items():
        print(f"  {name:18s} {rate:9.1f} runs/s {rate / base_rate:8.4f}x paper-position")


if __name__ == "__main__":
    main()
