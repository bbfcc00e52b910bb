"""Files of an arm Monte Carlo study: the runs' table, a summary, the error envelope, the
per-joint histograms, the drawn quantities against the worst joint's metric, and
``report.md`` / ``report.html``, as a single link's study writes them
(:mod:`flexjoint.report.montecarlo`, whose panels these reuse)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.arm_montecarlo import ArmStudy
from .html import write_html
from .montecarlo import histogram_panel, worst_figure

METRICS = {
    "settling_time": "settling time, s",
    "max_error_after": "max |e| after {after}, rad",
    "peak_torque": "peak |τ|, N·m",
}
"""The per-joint metrics a histogram shows, with their axis labels."""


def arm_study_summary(study: ArmStudy) -> dict[str, object]:
    """The JSON object of ``summary.json`` (fractions in [0, 1], throughput in runs/s)."""
    scenario = study.scenario
    table = study.table
    joints = []
    stable = table[table["status"] == "ok"]
    for j in range(scenario.n):
        column = stable[f"max_error_after_{j + 1}"]
        finite = column[column.map(math.isfinite)]
        joints.append({
            "max_error_after_median": float(finite.median()) if len(finite) else None,
            "max_error_after_worst": float(finite.max()) if len(finite) else None,
            "peak_torque_worst": float(stable[f"peak_torque_{j + 1}"].max())
            if len(stable) else None,
        })
    return {
        "scenario": scenario.name,
        "runs": study.runs,
        "fraction_stable": study.fraction_stable,
        "fraction_meeting_spec": study.fraction_meeting_spec,
        "runs_per_second": study.runs_per_second,
        "seconds": study.seconds,
        "box": {name: scenario.arm_box[key]
                for name, (key, _) in zip(scenario.arm_box.dimensions, scenario.arm_box.pairs,
                                          strict=True)},
        "joints": joints,
        "statistics": "median and worst over the stable runs",
        "units": {"max_error_after": "rad", "peak_torque": "N·m", "runs_per_second": "1/s",
                  "seconds": "s", "box": "± relative fraction"},
    }


def envelope_figure(study: ArmStudy) -> Figure:
    """Per joint, the band between the smallest and largest error of the runs that meet
    the specification, and the stable runs that miss it as lines."""
    n = study.scenario.n
    fig = Figure(figsize=(5.0 * n + 1.0, 3.6), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    for j, ax in enumerate(axes):
        low, high = study.envelope[j]
        ax.fill_between(study.t, low, high, color="tab:blue", alpha=0.35,
                        label=f"runs meeting the spec ({study.fraction_meeting_spec:.1%})")
        for k, error in enumerate(study.outliers):
            ax.plot(study.t, error[:, j], color="tab:red", lw=0.6, alpha=0.7,
                    label="stable, missing the spec" if k == 0 else None)
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_title(f"joint {j + 1}: error q − q_d over {study.runs} arms", loc="left",
                     fontsize=10)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("rad")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, frameon=False)
    fig.suptitle(f"{study.scenario.name}: Monte Carlo envelope")
    return fig


def _labels(study: ArmStudy) -> dict[str, str]:
    scenario = study.scenario
    return {name: label.format(after=f"{scenario.metrics_after:g} s").replace(
        "settling", f"{scenario.settling_band:.0%} settling")
        for name, label in METRICS.items()}  # fmt: skip


def histograms_figure(study: ArmStudy) -> Figure:
    """One row per joint: histograms of its settling time (set-points), max |e| after the
    window and peak |τ| over the runs, with the specification's limits."""
    table, n = study.table, study.scenario.n
    labels = {
        name: label for name, label in _labels(study).items()
        if not table[[f"{name}_{j + 1}" for j in range(n)]].isna().all().all()
    }  # fmt: skip
    fig = Figure(figsize=(4 * len(labels), 3.2 * n))
    axes = fig.subplots(n, len(labels), squeeze=False)
    spec = study.scenario.specification
    for j in range(n):
        for ax, (name, label) in zip(axes[j], labels.items(), strict=True):
            values = table[f"{name}_{j + 1}"].to_numpy(dtype=float)
            histogram_panel(ax, values, f"joint {j + 1}: {label}", getattr(spec, name))
        axes[j, 0].set_ylabel("runs")
    fig.tight_layout()
    return fig


def worst_metric(study: ArmStudy) -> tuple[str, np.ndarray]:
    """The metric the specification limits (settling time for a set-point one, else max
    |e| after the window) and, per run, its worst value over the joints."""
    spec = study.scenario.specification
    name = "settling_time" if spec.settling_time is not None else "max_error_after"
    columns = [f"{name}_{j + 1}" for j in range(study.scenario.n)]
    values = study.table[columns].to_numpy(dtype=float)
    values = np.where(np.isnan(values), np.inf, values)  # never settled counts as worst
    return name, values.max(axis=1)


def worst_runs_figure(study: ArmStudy) -> Figure:
    """Each drawn quantity against the worst joint's specified metric, the worst 5 %
    highlighted (:func:`flexjoint.report.montecarlo.worst_figure`)."""
    name, metric = worst_metric(study)
    drawn = {f"drawn {key} {i + 1}, relative": study.table[f"{key}_{i + 1}"].to_numpy()
             for key, i in study.scenario.arm_box.pairs}  # fmt: skip
    label = f"worst joint: {_labels(study)[name]}"
    return worst_figure(drawn, metric, label, getattr(study.scenario.specification, name))


def write_arm_study(study: ArmStudy, out: Path) -> dict[str, object]:
    """Write ``results.parquet``, ``summary.json``, ``envelope.png``, ``histograms.png``,
    ``worst.png``, ``report.md`` and ``report.html``."""
    out.mkdir(parents=True, exist_ok=True)
    study.table.to_parquet(out / "results.parquet", index=False)
    summary = arm_study_summary(study)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    envelope_figure(study).savefig(out / "envelope.png", dpi=120)
    histograms_figure(study).savefig(out / "histograms.png", dpi=120)
    if study.scenario.arm_box.pairs:
        worst_runs_figure(study).savefig(out / "worst.png", dpi=120)
    lines = [
        f"# Monte Carlo: {study.scenario.name}",
        "",
        f"{study.runs} arms drawn from the [uncertainty] box (± relative fraction per "
        "link and joint parameter).",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| stable | {study.fraction_stable:.1%} |",
        f"| meeting the specification (every joint) | {study.fraction_meeting_spec:.1%} |",
        f"| batch engine throughput | {study.runs_per_second:.0f} runs/s |",
    ]
    joints: list[dict[str, float | None]] = summary["joints"]  # type: ignore[assignment]
    for j, joint in enumerate(joints):
        lines.append(f"| joint {j + 1}: median / worst max \\|e\\| after "
                     f"{study.scenario.metrics_after:g} s (rad) | "
                     f"{_number(joint['max_error_after_median'])} / "
                     f"{_number(joint['max_error_after_worst'])} |")
    lines += ["", "![envelope](envelope.png)", "",
              "![histograms of each joint's metrics](histograms.png)", ""]
    if study.scenario.arm_box.pairs:
        lines += ["![each drawn quantity against the worst joint's metric](worst.png)", ""]
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")
    write_html(out / "report.md")
    return summary


def _number(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.4g}"
