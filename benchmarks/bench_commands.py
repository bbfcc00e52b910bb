"""Whole-process wall time of the README's commands, cold and warm.

Cold: the compiled-kernel cache is emptied first (``*.nbi``/``*.nbc`` under the
package), so the command compiles what it needs, as on a fresh clone. Warm: the
median of ``--repeats`` further runs with the cache filled. Each command runs
in a fresh process, as a user runs it.

    python benchmarks/bench_commands.py [--repeats 3] [--only simulate,compare]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import flexjoint

PACKAGE = Path(flexjoint.__file__).resolve().parent
COMMANDS = {
    "scenarios": ["scenarios"],
    "design": ["design", "paper-position"],
    "simulate": ["simulate", "paper-position"],
    "reproduce": ["reproduce", "--out", "{out}"],
    "compare": ["compare", "paper-position", "--out", "{out}"],
    "montecarlo": ["montecarlo", "paper-position", "--runs", "1000", "--seed", "1",
                   "--out", "{out}"],
    "analyze": ["analyze", "paper-position", "--out", "{out}"],
    "tune": ["tune", "paper-tracking", "--budget", "100", "--seed", "0", "--out", "{out}"],
}  # fmt: skip


def empty_compile_cache() -> int:
    """Delete the compiled-kernel cache files; return how many there were."""
    files = [*PACKAGE.rglob("*.nbi"), *PACKAGE.rglob("*.nbc")]
    for path in files:
        path.unlink()
    return len(files)


def run(args: list[str]) -> float:
    """Wall time of one ``flexjoint ARGS`` process, s (each run writes a fresh folder)."""
    out = tempfile.mkdtemp(prefix="flexjoint-bench-")
    argv = [sys.executable, "-m", "flexjoint.cli", *(a.replace("{out}", out + "/r") for a in args)]
    start = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True)
    elapsed = time.perf_counter() - start
    shutil.rmtree(out, ignore_errors=True)
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--only", default=",".join(COMMANDS))
    options = parser.parse_args()
    print(f"{'command':12s} {'cold (s)':>9s} {'warm median (s)':>16s}")
    for name in options.only.split(","):
        args = COMMANDS[name]
        empty_compile_cache()
        cold = run(args)
        warm = statistics.median(run(args) for _ in range(options.repeats))
        print(f"{name:12s} {cold:9.2f} {warm:16.2f}", flush=True)


if __name__ == "__main__":
    main()
