"""Seeded generators of hostile scenario documents and command lines, and their check.

Run as a script for the long fuzz run (the test suite runs a short one):

    .venv/bin/python tests/hostile_inputs.py --documents 10000 --invocations 2000 --seed 1

``--numbers`` well-formed documents with numbers rescaled over 16 decades reach
the design and the engines (the hostile documents mostly stop at validation).

Every case must end with exit code 0, 1 or 2; a failure must print exactly
one line of printable text on stderr; nothing may raise out of the command
(a traceback), and nothing may be written outside the command's ``--out``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import resource
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "src" / "flexjoint" / "scenarios"
HOSTILE_VALUES: list[Any] = [
    "",
    "a\nb",
    "\x1b[31mred\x1b[0m",
    "π",
    [1, 2],
    [[[[1]]]],
    {"a": 1},
    {"type": {"x": 1}},
    10**400,
    -(10**30),
    -1,
    0,
    1,
    1e308,
    -1e308,
    1e-320,
    math.nan,
    math.inf,
    -math.inf,
    True,
    "zoh",
    "observer",
    "tracker",
]
SIZES = {
    "duration": [1e9, 1e-9, 0.0, 2.0, 1e5],
    "output_step": [1e-12, 1.0, 100.0],
    "step": [1e-7, 50.0, 1e-3],
    "sample_time": [1e-9, 1.0, 0.05, 1e-3],
}


@dataclass
class Outcome:
    """Counts of a fuzz run and the first few problems found."""

    cases: int = 0
    codes: dict[int, int] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    slowest: float = 0.0
    slowest_case: str = ""

    def add(self, code: int, problem: str | None, seconds: float) -> None:
        self.cases += 1
        self.codes[code] = self.codes.get(code, 0) + 1
        self.slowest = max(self.slowest, seconds)
        if problem is not None and len(self.problems) < 20:
            self.problems.append(problem)


def base_documents() -> list[dict[str, Any]]:
    """The presets as mappings, shortened to 2 s so that valid mutants run quickly."""
    out = []
    for path in sorted(PRESETS.glob("*.toml")):
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        data["duration"] = 2.0
        out.append(data)
    return out


def _paths(data: Any) -> list[tuple]:
    """Every key path of a nested mapping (list items by index), at most 8 deep."""
    out = []
    stack: list[tuple[Any, tuple]] = [(data, ())]
    while stack:
        item, prefix = stack.pop()
        if len(prefix) >= 8:
            continue
        children = (
            item.items()
            if isinstance(item, dict)
            else enumerate(item)
            if isinstance(item, list)
            else ()
        )
        for key, value in children:
            out.append((*prefix, key))
            stack.append((value, (*prefix, key)))
    return out


def _parent(data: Any, path: tuple) -> Any:
    for key in path[:-1]:
        data = data[key]
    return data


def mutate(rng: np.random.Generator, data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with one to four hostile edits."""
    import copy

    doc = copy.deepcopy(data)
    for _ in range(int(rng.integers(1, 5))):
        paths = _paths(doc)
        if not paths:
            break
        path = paths[int(rng.integers(len(paths)))]
        parent = _parent(doc, path)
        choice = int(rng.integers(6))
        if choice == 0 and isinstance(parent, dict):
            parent.pop(path[-1], None)
        elif choice == 1:
            parent[path[-1]] = HOSTILE_VALUES[int(rng.integers(len(HOSTILE_VALUES)))]
        elif choice == 2 and isinstance(parent, dict):
            name = ["a\nb", "\x1b[2J", "unknown", "type", " "][int(rng.integers(5))]
            parent[name] = HOSTILE_VALUES[int(rng.integers(len(HOSTILE_VALUES)))]
        elif choice == 3:
            key = list(SIZES)[int(rng.integers(len(SIZES)))]
            value = SIZES[key][int(rng.integers(len(SIZES[key])))]
            if key == "step":
                solver = doc.setdefault("solver", {})
                if isinstance(solver, dict):
                    solver["step"] = value
            elif key == "sample_time":
                controller = doc.get("controller")
                if isinstance(controller, dict):
                    controller["sample_time"] = value
            else:
                doc[key] = value
        elif choice == 4:
            depth = int(rng.integers(20, 60))
            nested: Any = 1
            for _ in range(depth):
                nested = [nested]
            parent[path[-1]] = nested
        else:
            parent[path[-1]] = {"type": HOSTILE_VALUES[int(rng.integers(len(HOSTILE_VALUES)))]}
    return doc


def document_bytes(rng: np.random.Generator, bases: list[dict[str, Any]]) -> bytes:
    """A hostile scenario file: a mutated preset, sometimes damaged at the byte level."""
    doc = mutate(rng, bases[int(rng.integers(len(bases)))])
    try:
        data = tomli_w.dumps(doc).encode("utf-8")
    except (TypeError, ValueError, RecursionError):
        data = b"name = 'x'\n"
    kind = int(rng.integers(10))
    if kind == 0:  # flipped bytes
        raw = bytearray(data)
        for _ in range(int(rng.integers(1, 8))):
            raw[int(rng.integers(len(raw)))] = int(rng.integers(256))
        data = bytes(raw)
    elif kind == 1:  # truncated
        data = data[: int(rng.integers(len(data) + 1))]
    elif kind == 2:
        data = data.decode("utf-8").encode("utf-16")
    elif kind == 3:
        data = b"# caf\xe9\n" + data  # a Latin-1 comment
    elif kind == 4:
        data = b"a = " + b"[" * 5000 + b"]" * 5000 + b"\n" + data
    return data


def rescale(
    rng: np.random.Generator, data: dict[str, Any]
) -> tuple[dict[str, Any], list[str]]:
    """``data`` with one to three of its numbers scaled by ``±10^u``, ``u`` uniform on
    [−8, 8]: well-formed documents whose values reach the design and the engines
    (extreme gains, stiffnesses, noise, limits) rather than the parser; and the
    edits, ``path = value``, to name a failing case."""
    import copy

    doc = copy.deepcopy(data)
    numbers = [
        path
        for path in _paths(doc)
        if isinstance(value := _parent(doc, path)[path[-1]], (int, float))
        and not isinstance(value, bool)
    ]
    edits = []
    for _ in range(int(rng.integers(1, 4))):
        path = numbers[int(rng.integers(len(numbers)))]
        parent = _parent(doc, path)
        sign = -1.0 if rng.random() < 0.15 else 1.0
        scaled = float(parent[path[-1]] or 1.0) * sign * 10 ** rng.uniform(-8.0, 8.0)
        parent[path[-1]] = int(scaled) if isinstance(parent[path[-1]], int) else scaled
        edits.append(f"{'.'.join(map(str, path))} = {parent[path[-1]]!r}")
    return doc, edits


def run_cli(argv: list[str], workdir: Path) -> tuple[int, str, str | None]:
    """``flexjoint argv`` in-process, in ``workdir``; (exit code, stderr, problem or None)."""
    from flexjoint.cli import main

    stdout, stderr = io.StringIO(), io.StringIO()
    before = set(workdir.iterdir())
    cwd = os.getcwd()
    os.chdir(workdir)
    try:
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            code = main(argv)
    except SystemExit as exc:  # --help / --version
        code = int(exc.code or 0)
    except BaseException as exc:
        os.chdir(cwd)
        return -1, "", f"{argv!r}: raised {type(exc).__name__}: {exc}"
    finally:
        os.chdir(cwd)
    err = stderr.getvalue()
    problem = None
    if code not in (0, 1, 2):
        problem = f"{argv!r}: exit code {code}"
    elif code != 0:
        lines = [line for line in err.splitlines() if not line.startswith("flexjoint: warning")]
        # progress bars write carriage returns; the message is the last line
        message = lines[-1].split("\r")[-1] if lines else ""
        if not message or not message.isprintable() or "Traceback" in err:
            problem = f"{argv!r}: stderr is not one printable line: {err[-300:]!r}"
    out = _out_of(argv)
    for path in set(workdir.iterdir()) - before:
        if out is None or path.resolve() != (workdir / Path(out).parts[0]).resolve():
            problem = problem or f"{argv!r}: wrote {path.name!r} outside --out"
    return code, err, problem


def _out_of(argv: list[str]) -> str | None:
    for i, arg in enumerate(argv[:-1]):
        if arg == "--out":
            return argv[i + 1]
    writes = ("analyze", "tune", "montecarlo", "reproduce")
    return "results" if argv and argv[0] in writes else None


def fuzz_documents(count: int, seed: int) -> Outcome:
    """``count`` hostile scenario files through ``flexjoint simulate``."""
    return _simulate_files(count, seed, lambda rng, bases: (document_bytes(rng, bases), ""))


def fuzz_numbers(count: int, seed: int) -> Outcome:
    """``count`` well-formed scenario files with rescaled numbers (:func:`rescale`)
    through ``flexjoint simulate``."""

    def make(rng: np.random.Generator, bases: list[dict[str, Any]]) -> tuple[bytes, str]:
        base = bases[int(rng.integers(len(bases)))]
        doc, edits = rescale(rng, base)
        return tomli_w.dumps(doc).encode("utf-8"), f"{base['name']} with {'; '.join(edits)}"

    return _simulate_files(count, seed, make)


def _simulate_files(
    count: int,
    seed: int,
    make: Callable[[np.random.Generator, list[dict[str, Any]]], tuple[bytes, str]],
) -> Outcome:
    """``count`` files from ``make(rng, presets)`` (their bytes and what names a case)
    through ``flexjoint simulate --json``."""
    rng = np.random.default_rng(seed)
    bases = base_documents()
    outcome = Outcome()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        path = work / "scenario.toml"
        for _ in range(count):
            data, label = make(rng, bases)
            path.write_bytes(data)
            start = time.perf_counter()
            code, _, problem = run_cli(["simulate", str(path), "--json"], work)
            seconds = time.perf_counter() - start
            if problem is not None and label:
                problem = f"{label}: {problem}"
            if seconds > outcome.slowest:
                outcome.slowest_case = label
            outcome.add(code, problem, seconds)
    return outcome


def _hostile_files(work: Path) -> list[str]:
    valid = (PRESETS / "paper-position.toml").read_text(encoding="utf-8")
    valid = valid.replace("duration = 20.0", "duration = 1.0")
    files = {
        "valid.toml": valid.encode("utf-8"),
        "binary.toml": bytes(range(256)) * 4,
        "utf16.toml": valid.encode("utf-16"),
        "latin1.toml": b"# caf\xe9\n" + valid.encode("utf-8"),
        "deep.toml": b"a = " + b"[" * 3000 + b"]" * 3000,
        "line\nbreak.toml": valid.encode("utf-8"),
    }
    for name, data in files.items():
        (work / name).write_bytes(data)
    (work / "folder.toml").mkdir()
    os.mkfifo(work / "pipe.toml")
    return [*files, "folder.toml", "pipe.toml", "/dev/zero", "missing.toml", "paper-position",
            "position-4096", "no-such-preset", "\x1b[2J"]  # fmt: skip


OPTIONS: dict[str, list[list[str]]] = {
    "scenarios": [[]],
    "design": [[], ["--json"]],
    "simulate": [[], ["--json"], ["--sample-time", "1e-3"], ["--sample-time", "1e-9"],
                 ["--sample-time", "nan"], ["--sample-time", "-1"], ["--allow-uncertified"]],
    "compare": [["--controllers", "eid,pd"], ["--controllers", "bogus"], ["--controllers", ","],
                ["--json", "--controllers", "pd"]],
    "montecarlo": [["--runs", "4", "--chunk-size", "2"], ["--runs", "0"], ["--runs", "1e10"],
                   ["--runs", "4", "--design", "corners"], ["--runs", "4", "--seed", "-1"],
                   ["--runs", "3", "--workers", "0"], ["--runs", "10000000000"]],
    "tune": [["--budget", "0"], ["--budget", "-3"], ["--torque-tolerance", "7"]],
    "export": [["--sample-time", "1e-3"], ["--name", "2x"], ["--name", "a\nb"],
               ["--sample-time", "inf"]],
    "analyze": [[]],
    "bogus": [[]],
}  # fmt: skip


def fuzz_invocations(count: int, seed: int) -> Outcome:
    """``count`` generated command lines, each in a fresh working folder."""
    rng = np.random.default_rng(seed)
    outcome = Outcome()
    commands = list(OPTIONS)
    for _ in range(count):
        with tempfile.TemporaryDirectory() as tmp:
            work = Path(tmp)
            targets = _hostile_files(work)
            command = commands[int(rng.integers(len(commands)))]
            argv = [command]
            if command not in ("scenarios", "bogus"):
                argv.append(targets[int(rng.integers(len(targets)))])
            options = OPTIONS[command]
            argv += options[int(rng.integers(len(options)))]
            writes = ("simulate", "compare", "montecarlo", "analyze", "tune", "export")
            if command in writes and rng.random() < 0.9:
                argv += ["--out", "out"]
            if rng.random() < 0.1:
                argv.append(["--bogus", "-x", "\x1b[0m", "--json"][int(rng.integers(4))])
            start = time.perf_counter()
            code, _, problem = run_cli(argv, work)
            outcome.add(code, problem, time.perf_counter() - start)
    return outcome


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--documents", type=int, default=10_000)
    parser.add_argument("--invocations", type=int, default=2_000)
    parser.add_argument("--numbers", type=int, default=2_000)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    sys.setrecursionlimit(1000)
    for name, run, count in (
        ("scenario documents", fuzz_documents, args.documents),
        ("command lines", fuzz_invocations, args.invocations),
        ("rescaled numbers", fuzz_numbers, args.numbers),
    ):
        start = time.perf_counter()
        outcome = run(count, args.seed)
        print(
            f"{name}: {outcome.cases} cases in {time.perf_counter() - start:.0f} s, exit codes "
            f"{dict(sorted(outcome.codes.items()))}, slowest {outcome.slowest:.2f} s, "
            f"problems {len(outcome.problems)}"
        )
        if outcome.slowest_case:
            print(f"   slowest: {outcome.slowest_case}")
        for problem in outcome.problems:
            print("  ", problem)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(f"peak resident memory of the fuzzing process: {peak:.2f} GiB")


if __name__ == "__main__":
    main()
