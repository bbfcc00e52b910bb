"""One 20 s run of each preset, this tree against another, in interleaved processes.

The before/after figure of a change: each pair runs this tree's ``flexjoint`` and
then the other tree's (``--against``, the ``src`` directory of a checkout, e.g.
``git worktree add /tmp/before HEAD~3`` then ``--against /tmp/before/src``) in
fresh processes, one after the other, so that the machine's drift falls on both
alike. Each process prints the median of ``--repeats`` in-process
``flexjoint.simulate`` calls per preset, after one call that compiles or loads
the kernels, and the same with every series read (a continuous single link
derives its torque, controller states and δ̃ when first read,
:mod:`flexjoint.sim.deferred`; elsewhere both figures time the same work).

Run: ``.venv/bin/python benchmarks/bench_versions.py --against /tmp/before/src
[--pairs 3] [--presets paper-position two-link-4096]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

PRESETS = ("paper-position", "position-4096", "tracking-4096", "tracking-observer",
           "two-link-position", "two-link-4096")  # fmt: skip
CHILD = """
import json, statistics, sys, time
import flexjoint
times = {}
def read_all(result):  # the series a continuous run derives when first read
    return result.tau, result.controller_states, result.delta_tilde
for name in sys.argv[2:]:
    scenario = flexjoint.load_scenario(name)
    flexjoint.simulate(scenario)
    runs, read = [], []
    for _ in range(int(sys.argv[1])):
        start = time.perf_counter()
        result = flexjoint.simulate(scenario)
        runs.append(time.perf_counter() - start)
        read_all(result)
        start = time.perf_counter()
        read_all(flexjoint.simulate(scenario))
        read.append(time.perf_counter() - start)
    times[name] = statistics.median(runs)
    times[name + ", every series read"] = statistics.median(read)
print(json.dumps(times))
"""
"""Child process: each preset's median run, and its median run with every series read
(``tau``, ``controller_states``, ``delta_tilde``), keyed ``"<preset>, every series read"``."""


def _times(src: Path | None, presets: list[str], repeats: int) -> dict[str, float]:
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src)
    done = subprocess.run([sys.executable, "-c", CHILD, str(repeats), *presets], env=env,
                          capture_output=True, text=True, check=True)  # fmt: skip
    times: dict[str, float] = json.loads(done.stdout.splitlines()[-1])
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", type=Path, required=True,
                        help="the src directory of the other tree")  # fmt: skip
    parser.add_argument("--pairs", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--presets", nargs="+", default=list(PRESETS))
    args = parser.parse_args()
    if not (args.against / "flexjoint" / "__init__.py").is_file():
        parser.error(f"--against must be a src directory holding flexjoint/, got {args.against}")
    if args.pairs < 1 or args.repeats < 1:
        parser.error("--pairs and --repeats must be at least 1")
    this: dict[str, list[float]] = {}
    other: dict[str, list[float]] = {}
    for _ in range(args.pairs):
        for name, value in _times(None, args.presets, args.repeats).items():
            this.setdefault(name, []).append(value)
        for name, value in _times(args.against, args.presets, args.repeats).items():
            other.setdefault(name, []).append(value)
    print(f"one 20 s run, in-process (median of {args.repeats}), {args.pairs} interleaved pairs:")
    print(f"  {'preset':<36} {'this tree, ms':<24} {'other tree, ms':<24} ratio")
    for name in this:
        mine = " / ".join(f"{t * 1e3:.2f}" for t in this[name])
        theirs = " / ".join(f"{t * 1e3:.2f}" for t in other[name])
        ratios = sorted(a / b for a, b in zip(this[name], other[name], strict=True))
        print(f"  {name:<36} {mine:<24} {theirs:<24} {ratios[len(ratios) // 2]:.2f}")


if __name__ == "__main__":
    main()
