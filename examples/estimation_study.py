"""The paper's tracker against the Kalman estimator on real encoders.

Writes the tables of ``docs/estimation.md`` (markdown, to stdout) and its
figures (``--out``, default ``results/estimation``). About a minute on this
2-core machine.

    python examples/estimation_study.py --out results/estimation

Conditions of every run: Ts = 1 ms, one-sample computation delay,
|τ| ≤ 50 N·m, the preset's perturbed plant and disturbances, both angles read
by encoders of the given resolution. The paper's structure runs with foh (its
tracking loop diverges under zoh at γ·Ts = 1, ``docs/digital.md``); the
Kalman-estimator designs are the shipped presets, designed once for 4096
counts and run unchanged at every resolution.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import flexjoint
from flexjoint import DigitalSettings, Discretization, SensorModel
from flexjoint.analysis.metrics import NOISE_WINDOW, torque_noise

COUNTS = tuple(2**b for b in range(10, 21))


def paper_deployed(name: str) -> flexjoint.Scenario:
    """A paper preset as a 1 kHz loop with delay and the 50 N·m limit."""
    scenario = flexjoint.load_scenario(name)
    return dataclasses.replace(
        scenario,
        digital=DigitalSettings(1e-3, Discretization.FOH, computation_delay=True),
        torque_limit=50.0,
    )


def at_counts(scenario: flexjoint.Scenario, counts: int) -> flexjoint.Scenario:
    return dataclasses.replace(scenario, sensor=SensorModel(counts_per_revolution=counts))


def sweep(designs: dict[str, flexjoint.Scenario], task: str) -> dict[str, dict[str, list[float]]]:
    """Metrics of each design at each resolution of :data:`COUNTS`."""
    out: dict[str, dict[str, list[float]]] = {}
    for label, scenario in designs.items():
        rows: dict[str, list[float]] = {"main": [], "after": [], "std": [], "noise": []}
        for counts in COUNTS:
            run = flexjoint.simulate(at_counts(scenario, counts))
            if not run.ok:
                for key in rows:
                    rows[key].append(math.inf)
                continue
            e = np.abs(run.q - run.reference[0])
            if task == "position":
                rows["main"].append(run.metrics().settling_time)
                rows["after"].append(float(e[run.t >= 6.0].max()))
            else:
                rows["main"].append(float(e[run.t >= 3.0].max()))
                rows["after"].append(float(e[run.t >= 5.0].max()))
            rows["std"].append(float(run.tau[run.t >= 10.0].std()))
            rows["noise"].append(torque_noise(run.t, run.tau, 10.0))
        out[label] = rows
    return out


def table(results: dict[str, dict[str, list[float]]], task: str) -> str:
    main, after = (
        ("2 % settling, s", "max \\|e\\| after 6 s, rad")
        if task == "position"
        else ("max \\|e\\| after 3 s, rad", "max \\|e\\| after 5 s, rad")
    )
    lines = []
    for label, rows in results.items():
        lines += [
            f"**{label}**",
            "",
            f"| counts/rev | {main} | {after} | std τ after 10 s, N·m | torque noise, N·m |",
            "|---|---|---|---|---|",
        ]
        for i, counts in enumerate(COUNTS):
            cells = [rows[k][i] for k in ("main", "after", "std", "noise")]
            text = ["never" if not math.isfinite(c) else f"{c:.3g}" for c in cells]
            lines.append(f"| 2^{int(math.log2(counts))} | " + " | ".join(text) + " |")
        lines.append("")
    return "\n".join(lines)


def sweep_figure(
    results: dict[str, dict[str, list[float]]], task: str, spec: float, out: Path
) -> None:
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    cap = 20.0 if task == "position" else 2.0
    for label, rows in results.items():
        left.semilogx(COUNTS, np.minimum(rows["main"], cap), "o-", base=2, label=label)
        right.loglog(COUNTS, np.minimum(rows["noise"], 1e3), "o-", base=2, label=label)
    left.axhline(spec, color="k", ls="--", lw=0.8, label=f"target {spec:g}")
    left.axvline(4096, color="0.6", lw=0.8)
    right.axvline(4096, color="0.6", lw=0.8)
    if task == "position":
        left.set_ylabel(f"2 % settling time, s ({cap:g} = never)")
    else:
        left.set_yscale("log")
        left.set_ylabel("max |e| after 3 s, rad")
    right.set_ylabel(f"torque noise (RMS about a {NOISE_WINDOW * 1e3:g} ms mean), N·m")
    for ax in (left, right):
        ax.set_xlabel("encoder counts per revolution")
        ax.grid(True, which="both", alpha=0.3)
    left.legend(fontsize=8)
    fig.suptitle(f"{task.capitalize()} task, Ts = 1 ms, one-sample delay, |τ| ≤ 50 N·m")
    fig.tight_layout()
    fig.savefig(out / f"encoder_{task}.png", dpi=120)
    plt.close(fig)


def response_figure(out: Path) -> None:
    """Both structures at 4096 counts on the position task."""
    runs = {
        "paper's tracker (13), foh": flexjoint.simulate(
            at_counts(paper_deployed("paper-position"), 4096)
        ),
        "Kalman estimator (position-4096)": flexjoint.simulate(
            flexjoint.load_scenario("position-4096")
        ),
    }
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for (label, run), (alpha, z) in zip(runs.items(), ((0.35, 1), (1.0, 2)), strict=True):
        top.plot(run.t, run.q, label=label)
        bottom.plot(run.t, run.tau, lw=0.6, alpha=alpha, zorder=z, label=label)
    top.axhline(math.pi / 2, color="k", ls="--", lw=0.8, label="q_d = π/2")
    top.set_ylabel("link angle q, rad")
    bottom.set_ylabel("motor torque τ, N·m")
    bottom.set_xlabel("time, s")
    top.legend(fontsize=8)
    top.set_title("Position task at 4096 counts, Ts = 1 ms, one-sample delay, |τ| ≤ 50 N·m")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "response_4096.png", dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/estimation"))
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    tasks = {
        "position": (
            {
                "paper's tracker (13), gains (50), foh": paper_deployed("paper-position"),
                "Kalman estimator, position-4096": flexjoint.load_scenario("position-4096"),
            },
            2.5,
        ),
        "tracking": (
            {
                "paper's tracker (13), gains (55), foh": paper_deployed("paper-tracking"),
                "Kalman estimator, tracking-4096": flexjoint.load_scenario("tracking-4096"),
            },
            0.01,
        ),
    }
    for task, (designs, spec) in tasks.items():
        results = sweep(designs, task)
        print(f"## {task}\n")
        print(table(results, task))
        sweep_figure(results, task, spec, out)
    response_figure(out)
    print(f"figures in {out}")


if __name__ == "__main__":
    main()
