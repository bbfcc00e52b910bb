"""The speed targets of the encoder and arm paths, as ratios to the paper's preset.

Two measures, each against a baseline timed in the same session, interleaved
(the machine is shared and its speed moves by half between sessions; ratios
hold better than absolute times):

* **Studies**: runs/s of ``flexjoint montecarlo PRESET`` as a whole process,
  measured as (N + M runs) minus (M runs) so that start-up and compilation cancel,
  against ``paper-position``'s.
* **One run**: the median in-process time of one ``flexjoint.simulate`` of each
  preset (20 s), and of one with every series read, in a fresh process per tree
  (the same script for both), against ``paper-position``'s.

Targets (issue 28): ``position-4096`` study ≥ 0.5×, ``two-link-position`` study
≥ 0.2×, one ``two-link-4096`` run ≤ 20× and one ``paper-position`` run ≤ 1 ms.

``--against SRC`` (the ``src`` directory of another checkout, e.g. ``git worktree add
/tmp/before main`` then ``--against /tmp/before/src``) measures that tree too, each of
its processes right after this tree's, and prints both: the before/after figures of
a change in one session.

Run: ``.venv/bin/python benchmarks/bench_targets.py [--repeats 3] [--against SRC]
[--one-run-only]`` (a few minutes; twice that with ``--against``; one run only: one
minute).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_versions import CHILD

STUDIES = {  # preset -> (extra runs N, base runs M): N takes a few seconds, well above the
    # noise of a process's start (imports, kernel loading, the report: about 4 s)
    "paper-position": (40000, 400),  # 8,000 took about 2 s: too short, its rate moved 3x
    "position-4096": (4000, 400),
    "tracking-4096": (4000, 400),
    "two-link-position": (400, 40),
    "two-link-4096": (400, 40),
}
RUNS = ("paper-position", "position-4096", "two-link-position", "two-link-4096")
CLI = "import sys; from flexjoint.cli import main; sys.exit(main(sys.argv[1:]))"


def tree_env(src: str | None) -> dict[str, str] | None:
    """The environment that runs the package from ``src`` (its own compile cache), or
    ``None`` for this tree."""
    if src is None:
        return None
    cache = Path(tempfile.gettempdir()) / f"flexjoint-bench-cache-{abs(hash(src))}"
    return {**os.environ, "PYTHONPATH": src, "NUMBA_CACHE_DIR": str(cache)}


def _study_seconds(preset: str, runs: int, env: dict[str, str] | None) -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", CLI, "montecarlo", preset, "--runs", str(runs),
                        "--seed", "1", "--out", out], check=True, capture_output=True,
                       env=env)  # fmt: skip
        return time.perf_counter() - start


def study_rates(repeats: int, trees: dict[str, str | None]) -> dict[str, dict[str, float]]:
    """Median runs/s of each study per tree, presets and trees interleaved in every
    repeat."""
    rates = {tree: {name: [] for name in STUDIES} for tree in trees}
    for _ in range(repeats):
        for name, (extra, base) in STUDIES.items():
            for tree, src in trees.items():
                env = tree_env(src)
                many = _study_seconds(name, extra + base, env)
                few = _study_seconds(name, base, env)
                rates[tree][name].append(extra / max(many - few, 1e-9))
    return {tree: {name: statistics.median(v) for name, v in each.items()}
            for tree, each in rates.items()}  # fmt: skip


def run_times(src: str | None, repeats: int) -> dict[str, float]:
    """Median seconds of one run of each preset, and of one with every series read
    (``"<preset>, every series read"``: a continuous single link derives its torque,
    controller states and δ̃ when first read), in a process of its own running the tree
    at ``src`` (``None``: this one). Both trees are timed by the same script
    (:data:`bench_versions.CHILD`), so that they are timed alike."""
    done = subprocess.run([sys.executable, "-c", CHILD, str(15 * repeats), *RUNS], check=True,
                          capture_output=True, text=True, env=tree_env(src))  # fmt: skip
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--against", help="the src directory of another checkout")
    parser.add_argument("--one-run-only", action="store_true", help="skip the studies")
    args = parser.parse_args()
    trees: dict[str, str | None] = {"this tree": None}
    if args.against:
        trees["--against"] = str(Path(args.against).resolve())
    for tree, src in trees.items():
        runs = run_times(src, args.repeats)
        base = runs["paper-position"]
        print(f"{tree}: one 20 s run, in-process (median):")
        for name, seconds in runs.items():
            print(f"  {name:36s} {seconds * 1e3:9.2f} ms {seconds / base:8.1f}x paper-position")
    if args.one_run_only:
        return
    rates = study_rates(args.repeats, trees)
    for tree, each in rates.items():
        base_rate = each["paper-position"]
        print(f"{tree}: studies, whole processes, (N + M) - M runs (median runs/s):")
        for name, rate in each.items():
            print(f"  {name:18s} {rate:9.1f} runs/s {rate / base_rate:8.4f}x paper-position")


if __name__ == "__main__":
    main()
