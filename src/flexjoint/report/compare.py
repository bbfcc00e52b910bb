"""What ``flexjoint compare`` writes: a JSON-ready summary, a table, a figure."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.compare import PLANTS, ComparisonRun
from ..analysis.metrics import METRIC_UNITS, NOISE_WINDOW, Metrics, torque_noise
from ..sim.result import SimulationResult, Status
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


def joint_results(run: ComparisonRun) -> list[SimulationResult]:
    """The run's result per joint (a single link's is the result itself)."""
    return [run.result.joint(i) for i in range(run.result.joints)]


def summary(runs: list[ComparisonRun]) -> dict[str, dict[str, object]]:
    """One object per controller: status and message, ``joints`` (per joint: the metrics
    and the torque noise), the same under ``"nominal"`` for the nominal plant, and each
    metric's unit under ``"units"``. A single link's metrics and torque noise are also
    at the top level (its one joint, squeezed as python-control squeezes a SISO
    response)."""
    out: dict[str, dict[str, object]] = {}
    for run in runs:
        joints = [
            {**metrics.as_dict(), "torque_noise": _finite(result_noise(result))}
            for metrics, result in zip(run.joint_metrics, joint_results(run), strict=True)
        ]
        entry: dict[str, object] = {"status": run.result.status.value,
                                    "message": run.result.message}  # fmt: skip
        if len(joints) == 1:
            entry.update(joints[0])
        entry["joints"] = joints
        if run.plant == "perturbed":
            entry["units"] = {**METRIC_UNITS, "torque_noise": "N·m"}
            out.setdefault(run.controller, {}).update(entry)
        else:
            out.setdefault(run.controller, {})["nominal"] = entry
    return out


def _finite(value: float) -> float | None:
    return None if math.isnan(value) else value


def result_noise(result: SimulationResult) -> float:
    """Torque noise of a one-joint result, N·m: the RMS of τ minus its 50 ms moving
    average over the whole run (:func:`~flexjoint.analysis.metrics.torque_noise`); NaN
    if it did not run."""
    t = result.t
    if t.size < 2 or t[-1] <= NOISE_WINDOW:
        return math.nan
    return torque_noise(t, result.tau, 0.0)


def _cell(value: float) -> str:
    if math.isnan(value):
        return "—"
    if math.isinf(value):
        return "never"
    return f"{value:.4g}"


def _rows(runs: list[ComparisonRun]) -> list[tuple[ComparisonRun, int, Metrics, float]]:
    """(run, joint, metrics, torque noise) per run and joint."""
    return [
        (run, i, metrics, result_noise(result))
        for run in runs
        for i, (metrics, result) in enumerate(zip(run.joint_metrics, joint_results(run),
                                                  strict=True))
    ]  # fmt: skip


def _arm(runs: list[ComparisonRun]) -> bool:
    return any(len(run.joint_metrics) > 1 for run in runs)


def markdown_table(runs: list[ComparisonRun], after: float) -> str:
    """The metrics as a markdown table, one row per controller, plant and joint (an
    arm's have a joint column); a metric that applies to no run (settling and overshoot
    of a moving reference) has no column."""
    rows = _rows(runs)
    shown = [
        (key, label)
        for key, label in TABLE_METRICS
        if any(not math.isnan(getattr(metrics, key)) for _, _, metrics, _ in rows)
    ]
    arm = _arm(runs)
    head = ["controller", *(["joint"] if arm else []), "plant", "status"] + [
        label.replace("after", f"after {after:g} s").replace("|", "\\|") for _, label in shown
    ] + ["τ noise (N·m)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for run, joint, metrics, noise in rows:
        values = [_cell(getattr(metrics, key)) for key, _ in shown] + [_cell(noise)]
        first = [run.controller, *([str(joint + 1)] if arm else []), run.plant]
        lines.append("| " + " | ".join([*first, run.result.status.value, *values]) + " |")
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
    """The table as CSV (empty cells for undefined metrics, ``inf`` for never); an arm's
    rows carry their joint (1-based) after the controller."""
    arm = _arm(runs)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        keys = [key for key, _ in TABLE_METRICS]
        joint_column = ["joint"] if arm else []
        writer.writerow(["controller", *joint_column, "plant", "status", *keys, "torque_noise"])
        for run, joint, metrics, noise in _rows(runs):
            values = [getattr(metrics, key) for key in keys] + [noise]
            writer.writerow(
                [run.controller, *([joint + 1] if arm else []), run.plant,
                 run.result.status.value]
                + ["" if math.isnan(v) else repr(v) for v in values]
            )  # fmt: skip


def _moving_average(t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` averaged over :data:`~flexjoint.analysis.metrics.NOISE_WINDOW` s: what
    the plant feels of a torque that chatters at the sample rate."""
    if t.size < 2:
        return values
    width = max(1, round(NOISE_WINDOW / (t[1] - t[0])))
    return np.convolve(values, np.ones(width) / width, mode="same")


def comparison_figure(runs: list[ComparisonRun], title: str) -> Figure:
    """Angle, error and torque of every controller that ran (a row each per joint),
    perturbed plant left, nominal right. The torque is drawn as its 50 ms moving
    average, so one controller's chatter hides no other trace; the legend gives each
    one's torque noise (RMS of what the average removes) and names the refused
    controllers."""
    joints = max((len(run.joint_metrics) for run in runs), default=1)
    signals = (
        ("q", r"angle $q$ (rad)"),
        ("error", r"error $q - q_d$ (rad)"),
        ("tau", rf"torque $\tau$, {NOISE_WINDOW * 1e3:g} ms average (N·m)"),
    )
    rows = [(j, signal, label if joints == 1 else f"joint {j + 1}: {label}")
            for j in range(joints) for signal, label in signals]  # fmt: skip
    fig = Figure(figsize=(12.0, 8.5 * (0.25 + 0.75 * joints)), layout="constrained")
    axes = fig.subplots(len(rows), 2, sharex=True, sharey="row")
    ran = [r for r in runs if r.result.t.size >= 2]
    for col, plant in enumerate(PLANTS):
        chosen = [r for r in ran if r.plant == plant]
        for row, (joint, signal, label) in enumerate(rows):
            ax = axes[row, col]
            results = [r.result.joint(joint) for r in chosen]
            if signal == "q" and results:
                ax.plot(results[0].t, results[0].q_ref, "k--", lw=1.0, label="$q_d$")
            for i, (run, result) in enumerate(zip(chosen, results, strict=True)):
                t, values = result.t, getattr(result, signal)
                if signal == "tau":
                    values = _moving_average(t, values)
                noise = result_noise(result)
                shown_noise = "—" if math.isnan(noise) else f"{noise:.2g}"
                # the first controller (EID) drawn on top
                ax.plot(t, values, lw=1.2, color=f"C{i}", zorder=2 + len(chosen) - i,
                        label=f"{run.controller} (τ noise {shown_noise} N·m)")  # fmt: skip
            ax.grid(True, alpha=0.3)
            if col == 0:
                ax.set_ylabel(label, fontsize=9 if joints > 1 else None)
            if signal == "tau" and col == 0:
                _limit_torque_axis(ax, [r.result.joint(joint) for r in ran],
                                   [r.joint_metrics[joint] for r in ran])  # fmt: skip
            if row == 0:
                ax.set_title(f"{plant} plant", fontsize=11)
        axes[-1, col].set_xlabel("time (s)")
    legend = axes[0, 1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    refused = sorted({r.controller for r in runs if r.result.status is Status.REFUSED})
    if refused:
        legend.set_title(f"refused: {', '.join(refused)}\n(reasons in comparison.md)",
                         prop={"size": 8})  # fmt: skip
    fig.suptitle(title)
    return fig


def _limit_torque_axis(
    ax: object, results: list[SimulationResult], metrics: list[Metrics]
) -> None:
    """The torque axis spans the drawn (averaged) torques, clipped at 3× the median
    peak so that one start transient hides nothing, with a 5 % margin."""
    peaks = sorted(m.peak_torque for m in metrics if math.isfinite(m.peak_torque))
    if not peaks:
        return
    bound = 3.0 * peaks[len(peaks) // 2]
    shown = [_moving_average(r.t, r.tau) for r in results if r.tau.size]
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
