"""What ``flexjoint compare`` writes: a JSON-ready summary, a table, a figure."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.compare import PLANTS, ComparisonRun
from ..analysis.metrics import METRIC_UNITS, NOISE_WINDOW, torque_noise
from ..sim.result import Status
from .html import write_html
from .tuned_baselines import tuning_lines

TABLE_METRICS = (
    ("settling_time", "settling (s)"),
    ("overshoot", "overshoot (%)"),
    ("steady_state_error", "steady-state |e| (rad)"),
    ("iae", "IAE (rad·s)"),
    ("max_error_after", "max |e| after (rad)"),
    ("rms_error", "RMS e after (rad)"),
    ("peak_torque", "peak |τ| (N·m)"),
    ("rms_torque", "RMS τ (N·m)"),
    ("peak_deflection", "peak |q−θ| (rad)"),
)
"""Metric keys of the table, with their column headings."""


def summary(runs: list[ComparisonRun]) -> dict[str, dict[str, object]]:
    """One object per controller: status and metrics on the perturbed plant at the top
    level, the same under ``"nominal"`` for the nominal plant, and each metric's unit
    under ``"units"``."""
    out: dict[str, dict[str, object]] = {}
    for run in runs:
        noise = run_noise(run)
        entry: dict[str, object] = {
            "status": run.result.status.value,
            "message": run.result.message,
            **run.metrics.as_dict(),
            "torque_noise": None if math.isnan(noise) else noise,
        }
        if run.plant == "perturbed":
            entry["units"] = {**METRIC_UNITS, "torque_noise": "N·m"}
            out.setdefault(run.controller, {}).update(entry)
        else:
            out.setdefault(run.controller, {})["nominal"] = entry
    return out


def run_noise(run: ComparisonRun) -> float:
    """Torque noise of a run, N·m: the RMS of τ minus its 50 ms moving average over the
    whole run (:func:`~flexjoint.analysis.metrics.torque_noise`); NaN if it did not run."""
    t = run.result.t
    if t.size < 2 or t[-1] <= NOISE_WINDOW:
        return math.nan
    return torque_noise(t, run.result.tau, 0.0)


def _cell(value: float) -> str:
    if math.isnan(value):
        return "—"
    if math.isinf(value):
        return "never"
    return f"{value:.4g}"


def markdown_table(runs: list[ComparisonRun], after: float) -> str:
    """The metrics as a markdown table, one row per controller and plant; a metric that
    applies to no run (settling and overshoot of a moving reference) has no column."""
    shown = [
        (key, label)
        for key, label in TABLE_METRICS
        if any(not math.isnan(getattr(run.metrics, key)) for run in runs)
    ]
    head = ["controller", "plant", "status"] + [
        label.replace("after", f"after {after:g} s").replace("|", "\\|") for _, label in shown
    ] + ["τ noise (N·m)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for run in runs:
        values = [_cell(getattr(run.metrics, key)) for key, _ in shown] + [_cell(run_noise(run))]
        lines.append(
            "| " + " | ".join([run.controller, run.plant, run.result.status.value, *values]) + " |"
        )
    return "\n".join(lines) + "\n"


def refusals(runs: list[ComparisonRun]) -> list[str]:
    """One line per refused controller: its name and the reason (of its perturbed run,
    or of the nominal one where only that was refused)."""
    reasons: dict[str, str] = {}
    for run in runs:
        if run.result.status is Status.REFUSED:
            reasons.setdefault(run.controller, run.result.message or "no reason given")
    return [f"{name} refused: {reason}" for name, reason in reasons.items()]


def write_csv(runs: list[ComparisonRun], path: Path) -> None:
    """The table as CSV (empty cells for undefined metrics, ``inf`` for never)."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        keys = [key for key, _ in TABLE_METRICS]
        writer.writerow(["controller", "plant", "status", *keys, "torque_noise"])
        for run in runs:
            values = [getattr(run.metrics, key) for key in keys] + [run_noise(run)]
            writer.writerow(
                [run.controller, run.plant, run.result.status.value]
                + ["" if math.isnan(v) else repr(v) for v in values]
            )


def _moving_average(t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` averaged over :data:`~flexjoint.analysis.metrics.NOISE_WINDOW` s: what
    the plant feels of a torque that chatters at the sample rate."""
    if t.size < 2:
        return values
    width = max(1, round(NOISE_WINDOW / (t[1] - t[0])))
    return np.convolve(values, np.ones(width) / width, mode="same")


def comparison_figure(runs: list[ComparisonRun], title: str) -> Figure:
    """Angle, error and torque of every controller that ran, perturbed plant left,
    nominal right. The torque is drawn as its 50 ms moving average, so one
    controller's chatter hides no other trace; the legend gives each one's torque
    noise (RMS of what the average removes) and names the refused controllers."""
    fig = Figure(figsize=(12.0, 8.5), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True, sharey="row")
    rows = (
        ("q", r"angle $q$ (rad)"),
        ("error", r"error $q - q_d$ (rad)"),
        ("tau", rf"torque $\tau$, {NOISE_WINDOW * 1e3:g} ms average (N·m)"),
    )
    ran = [r for r in runs if r.result.t.size >= 2]
    for col, plant in enumerate(PLANTS):
        chosen = [r for r in ran if r.plant == plant]
        for row, (signal, label) in enumerate(rows):
            ax = axes[row, col]
            if signal == "q" and chosen:
                ax.plot(chosen[0].result.t, chosen[0].result.q_ref, "k--", lw=1.0, label="$q_d$")
            for i, run in enumerate(chosen):  # the first controller (EID) drawn on top
                t, values = run.result.t, getattr(run.result, signal)
                if signal == "tau":
                    values = _moving_average(t, values)
                noise = run_noise(run)
                shown_noise = "—" if math.isnan(noise) else f"{noise:.2g}"
                ax.plot(t, values, lw=1.2, color=f"C{i}", zorder=2 + len(chosen) - i,
                        label=f"{run.controller} (τ noise {shown_noise} N·m)")  # fmt: skip
            ax.grid(True, alpha=0.3)
            if col == 0:
                ax.set_ylabel(label)
            if row == 0:
                ax.set_title(f"{plant} plant", fontsize=11)
        axes[2, col].set_xlabel("time (s)")
    _limit_torque_axis(axes[2, 0], ran)
    legend = axes[0, 1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    refused = sorted({r.controller for r in runs if r.result.status is Status.REFUSED})
    if refused:
        legend.set_title(f"refused: {', '.join(refused)}\n(reasons in comparison.md)",
                         prop={"size": 8})  # fmt: skip
    fig.suptitle(title)
    return fig


def _limit_torque_axis(ax: object, runs: list[ComparisonRun]) -> None:
    """The torque axis spans the drawn (averaged) torques, clipped at 3× the median
    peak so that one start transient hides nothing, with a 5 % margin."""
    peaks = sorted(r.metrics.peak_torque for r in runs if math.isfinite(r.metrics.peak_torque))
    if not peaks:
        return
    bound = 3.0 * peaks[len(peaks) // 2]
    shown = [_moving_average(r.result.t, r.result.tau) for r in runs if r.result.tau.size]
    lows = [float(np.min(tau)) for tau in shown]
    highs = [float(np.max(tau)) for tau in shown]
    low, high = max(min(lows), -bound), min(max(highs), bound)
    pad = 0.05 * max(high - low, 1e-9)
    ax.set_ylim(low - pad, high + pad)  # type: ignore[attr-defined]


def write_comparison(
    runs: list[ComparisonRun], out: Path, name: str, after: float, tuning: dict | None = None
) -> dict:
    """Write ``comparison.md``, ``comparison.csv``, ``comparison.json``, ``comparison.png``;
    ``tuning`` (``compare --tune-baselines``) goes under ``"tuning"`` and below the table."""
    out.mkdir(parents=True, exist_ok=True)
    data: dict = summary(runs)
    if tuning is not None:
        data["tuning"] = tuning
    (out / "comparison.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    write_csv(runs, out / "comparison.csv")
    table = markdown_table(runs, after)
    refused = "".join(f"- {line}\n" for line in refusals(runs))
    text = (
        f"# {name}: controllers compared\n\n"
        "Perturbed: the scenario's true plant and disturbances. Nominal: the design model\n"
        "(no perturbation, no disturbance). Metrics as in `flexjoint simulate`.\n\n"
        f"{table}\n" + (f"{refused}\n" if refused else "") + _tuning_section(tuning)
        + "![comparison](comparison.png)\n"
    )
    comparison_figure(runs, f"{name}: controllers compared").savefig(
        out / "comparison.png", dpi=120
    )
    (out / "comparison.md").write_text(text, encoding="utf-8")
    write_html(out / "comparison.md")
    return data


def _tuning_section(tuning: dict | None) -> str:
    lines = tuning_lines(tuning)
    if not lines:
        return ""
    items = "".join(f"- {x}\n" for x in lines[1:])
    return f"## Tuned baselines\n\n{lines[0]}.\n\n{items}\n"
