"""Time per Monte Carlo chunk as the study directory fills up.

``flexjoint montecarlo paper-position --runs 200000 --chunk-size 20 --seed 1``
in-process: 10 000 chunks of 20 runs. The time to compute and store a chunk is
reported around the 10th, 1 000th and 10 000th chunk (medians of 9 chunks);
a scan or store that grew with the number of chunks stored would show here.

Run: ``.venv/bin/python benchmarks/bench_study_scaling.py [--runs 200000]``.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import tempfile
import time
from pathlib import Path

import flexjoint
from flexjoint.analysis.montecarlo import Study, execute
from flexjoint.report.montecarlo import write_report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200_000)
    parser.add_argument("--chunk-size", type=int, default=20)
    args = parser.parse_args()
    study = Study(
        flexjoint.load_scenario("paper-position"), args.runs, 1, chunk_size=args.chunk_size
    )
    stamps: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        directory = execute(
            study, Path(tmp) / "mc", progress=lambda n: stamps.append(time.perf_counter())
        )
        computed = time.perf_counter() - start
        report_start = time.perf_counter()
        data = write_report(directory)
        report = time.perf_counter() - report_start
    gaps = [b - a for a, b in itertools.pairwise(stamps[1:])]  # stamps[0] is the resume count
    print(
        f"{study.n_chunks} chunks of {args.chunk_size} runs: {computed:.0f} s, "
        f"{args.runs / computed:.0f} runs/s; report {report:.1f} s; "
        f"stable {data['fraction_stable']:.1%}"
    )
    for at in (10, 1_000, 10_000):
        at = min(at, len(gaps) - 5)  # the last chunks stand for "10 000 stored"
        if at >= 4:
            window = gaps[at - 4 : at + 5]
            print(f"  around chunk {at:6d}: {statistics.median(window) * 1e3:.1f} ms per chunk")


if __name__ == "__main__":
    main()
