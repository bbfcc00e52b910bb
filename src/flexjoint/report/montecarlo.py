"""The report of a Monte Carlo study: results table, JSON summary and figures; an arm's
figures hold a column (envelope) or a row (histograms) a joint."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..analysis.metrics import METRIC_LABELS, METRIC_UNITS
from ..analysis.montecarlo import (
    METRIC_COLUMNS,
    STABLE_BAND,
    Study,
    StudyDirectory,
    joint_column,
    summary,
)
from ..model.uncertainty import DIMENSION_UNITS
from .html import write_html

WORST_FRACTION = 0.05
WORST_COLUMNS = 6
"""Panels a row of the drawn-quantity figure."""


def write_report(directory: StudyDirectory) -> dict[str, object]:
    """Write ``results.parquet``, ``summary.json``, the figures, ``report.md`` and
    ``report.html``; return the summary."""
    table = directory.table()
    study = directory.study
    assert isinstance(study, Study)
    data = summary(study, table)
    out = directory.path
    tmp = out / "results.parquet.tmp"
    table.to_parquet(tmp, index=False)
    os.replace(tmp, out / "results.parquet")
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, out / "summary.json")
    _envelope_figure(directory.envelope(), study, out / "envelope.png")
    _histograms(table, study, out / "histograms.png")
    _worst(table, study, out / "worst.png")
    (out / "report.md").write_text(_markdown(study, data), encoding="utf-8")
    write_html(out / "report.md")
    return data


def _markdown(study: Study, data: dict[str, object]) -> str:
    """The study's report: what was drawn, the fractions, the metric quantiles, figures."""
    scenario = study.scenario
    spec = scenario.specification
    after = f"{scenario.metrics_after:g} s"
    limits = [
        f"{METRIC_LABELS[k].replace('the window start', after)} ≤ {v:g} {METRIC_UNITS[k]}"
        for k in ("settling_time", "max_error_after", "peak_torque")
        if (v := getattr(spec, k)) is not None
    ]
    drawn = "arms" if scenario.is_arm else "plants"
    lines = [
        f"# {scenario.name}: Monte Carlo study",
        "",
        f"{study.runs} {drawn} drawn from the scenario's uncertainty box "
        f"({', '.join(study.box.dimensions)}) by {study.design.value}, seed {study.seed}. "
        f"Stable: completed and |e| ≤ {STABLE_BAND:g} rad over the last second. "
        f"Specification: {'; '.join(limits) if limits else 'none'}.".replace("|", "\\|"),
        "",
        "| quantity | unit | value |",
        "|---|---|---|",
    ]
    for key, label in (
        ("fraction_completed", "completed runs"),
        ("fraction_stable", "stable runs"),
        ("fraction_meeting_spec", "runs meeting the specification"),
    ):
        lines.append(f"| {label} | % | {100.0 * float(data[key]):.2f} |")  # type: ignore[arg-type]
    lines += [
        "",
        "| metric | unit | 5 % | median | 95 % | max | never / undefined (runs) |",
        "|---|---|---|---|---|---|---|",
    ]
    metrics = data["metrics"]
    assert isinstance(metrics, dict)
    for j in range(scenario.n):
        for name in METRIC_COLUMNS:
            q = metrics[joint_column(name, j, scenario)]
            if q is None:  # applies to no run of this task
                continue
            label = METRIC_LABELS[name].replace("the window start", after).replace("|", "\\|")
            if scenario.is_arm:
                label = f"joint {j + 1}: {label}"
            cells = ["—" if q[k] is None else f"{q[k]:.4g}" for k in ("p05", "p50", "p95", "max")]
            lines.append(
                f"| {label} | {METRIC_UNITS[name]} | {' | '.join(cells)} | {q['n_infinite']} |"
            )
    lines += [
        "",
        "![envelope of q and e over all runs](envelope.png)",
        "",
        "![histograms of the specified metrics](histograms.png)",
        "",
        "![each drawn quantity against the specified metric](worst.png)",
        "",
    ]
    return "\n".join(lines)


def _envelope_figure(envelope: dict[str, np.ndarray], study: Study, path: Path) -> None:
    """q and e over the completed runs against q_d: a column a joint."""
    scenario = study.scenario
    n = scenario.n
    fig = Figure(figsize=(8, 6) if n == 1 else (5.0 * n + 1.0, 6))
    axes = fig.subplots(2, n, sharex=True, squeeze=False)
    t = envelope["t"]
    for j, reference in enumerate(scenario.references):
        ax_q, ax_e = axes[0, j], axes[1, j]

        def column(key: str, j: int = j) -> np.ndarray:
            return envelope[key] if n == 1 else envelope[key][:, j]

        ax_q.fill_between(t, column("q_min"), column("q_max"), alpha=0.4, label="all runs")
        ax_q.plot(t, reference.evaluate(t)[0], "k--", lw=0.8, label="q_d")
        ax_q.set_ylabel("q, rad" if n == 1 else f"q{j + 1}, rad")
        ax_q.legend()
        ax_e.fill_between(t, column("e_min"), column("e_max"), alpha=0.4, color="C3")
        ax_e.axhline(0.0, color="k", lw=0.5)
        ax_e.set_ylabel("e = q − q_d, rad" if n == 1 else f"e{j + 1} = q{j + 1} − q_d, rad")
        ax_e.set_xlabel("t, s")
    title = (f"{scenario.name}: envelope of {int(envelope['count'][0])} completed runs "
             f"({study.design.value}, seed {study.seed})")  # fmt: skip
    if n == 1:
        axes[0, 0].set_title(title)
    else:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _labels(study: Study) -> dict[str, str]:
    after = f"{study.scenario.metrics_after:g} s"
    band = f"{study.scenario.settling_band:.0%}"
    return {
        "settling_time": f"{band} settling time, s",
        "max_error_after": f"max |e| after {after}, rad",
        "peak_torque": "peak |τ|, N·m",
    }


def _histograms(table: pd.DataFrame, study: Study, path: Path) -> None:
    histograms_figure(table, study).savefig(path, dpi=120)


def histograms_figure(table: pd.DataFrame, study: Study) -> Figure:
    """Histograms of the three specified metrics that apply to the task, with the
    specification's limit, a row a joint; where most runs' peak |τ| is the torque limit
    (one bar), the RMS τ instead, its title counting those runs."""
    scenario = study.scenario
    spec = scenario.specification

    def column(name: str, j: int) -> np.ndarray:
        return table[joint_column(name, j, scenario)].to_numpy(dtype=float)

    labels = {
        name: label
        for name, label in _labels(study).items()
        # settling of a moving reference: no panel
        if not all(np.isnan(column(name, j)).all() for j in range(scenario.n))
    }
    fig = Figure(figsize=(4 * len(labels), 3.5 * scenario.n))
    axes = fig.subplots(scenario.n, len(labels), squeeze=False)
    for j in range(scenario.n):
        for ax, name in zip(axes[j], labels, strict=True):
            values = column(name, j)
            finite = values[np.isfinite(values)]
            title = labels[name]
            at_limit = _runs_at_the_torque_limit(finite, study) if name == "peak_torque" else 0
            shown = name
            if at_limit * 2 > finite.size:  # one bar at the limit says nothing: show RMS τ
                title = f"RMS τ, N·m\n(peak |τ| at the {scenario.torque_limit:g} N·m " \
                    f"limit in {at_limit} of {finite.size} runs)"  # fmt: skip
                values = column("rms_torque", j)
                shown = "rms_torque"
            if scenario.is_arm:
                title = f"joint {j + 1}: {title}"
            histogram_panel(ax, values, title, getattr(spec, shown, None))
        axes[j, 0].set_ylabel("runs")
    fig.tight_layout()
    return fig


def histogram_panel(ax: Axes, values: np.ndarray, title: str, limit: float | None) -> None:
    """One metric's histogram over the runs (40 bins of the finite values), the
    specification's limit dashed, the title counting the runs without a value (never
    settled, undefined); the x label is the title's first line."""
    finite = values[np.isfinite(values)]
    if finite.size:
        ax.hist(finite, bins=40)
    if limit is not None:
        ax.axvline(limit, color="C3", ls="--", lw=1.2, label=f"specification {limit:g}")
        ax.legend(fontsize=8)
    never = values.size - finite.size
    ax.set_title(title + (f" ({never} never/undefined)" if never else ""), fontsize=10)
    ax.set_xlabel(title.split("\n")[0])
    ax.xaxis.set_major_locator(MaxNLocator(5))  # long tick labels must not overlap


def _runs_at_the_torque_limit(peaks: np.ndarray, study: Study) -> int:
    """Runs whose peak |τ| is the scenario's torque limit (the limiter's output: equal to
    it but for the last bit); none without a limit (``inf``)."""
    limit = study.scenario.torque_limit
    return int(np.count_nonzero(peaks >= limit * (1 - 4 * np.finfo(float).eps)))


def _worst(table: pd.DataFrame, study: Study, path: Path) -> None:
    """Each drawn quantity against the metric the specification limits, the worst 5 %
    by that metric highlighted (settling time for a set-point specification); on an arm
    each run's worst joint."""
    scenario = study.scenario
    name, metric = worst_metric(table, study)
    unit = {dim: "relative" for dim in study.box.dimensions} if scenario.is_arm else (
        DIMENSION_UNITS)  # fmt: skip
    label = _labels(study)[name]
    fig = worst_figure(
        {f"drawn {dim}, {unit[dim]}": table[f"drawn_{dim}"].to_numpy()
         for dim in study.box.dimensions},
        metric, f"worst joint: {label}" if scenario.is_arm else label,
        getattr(scenario.specification, name),
    )  # fmt: skip
    fig.savefig(path, dpi=120)


def worst_metric(table: pd.DataFrame, study: Study) -> tuple[str, np.ndarray]:
    """The metric the specification limits (settling time for a set-point one, else max
    |e| after the window) and its value per run; on an arm the worst joint's, a joint
    that never settled counting as the worst (inf)."""
    scenario = study.scenario
    spec = scenario.specification
    name = "settling_time" if spec.settling_time is not None else "max_error_after"
    columns = [joint_column(name, j, scenario) for j in range(scenario.n)]
    values = table[columns].to_numpy(dtype=float)
    if not scenario.is_arm:
        return name, values[:, 0]
    return name, np.where(np.isnan(values), np.inf, values).max(axis=1)


def worst_figure(
    drawn: dict[str, np.ndarray], metric: np.ndarray, label: str, limit: float | None
) -> Figure:
    """Each drawn quantity (x label → values) against ``metric`` (one value a run), the
    worst :data:`WORST_FRACTION` highlighted and "never" (inf) drawn at the top."""
    score = np.where(np.isfinite(metric), metric, np.inf)
    # "higher": an element of score, never inf − inf interpolated between unsettled runs
    worst = score >= np.quantile(score, 1 - WORST_FRACTION, method="higher")
    columns = min(len(drawn), WORST_COLUMNS)
    rows = -(-len(drawn) // columns)
    fig = Figure(figsize=(3 * columns, 3.2 * rows))
    axes = fig.subplots(rows, columns, sharey=True, squeeze=False)
    for ax in axes.flat[len(drawn):]:
        ax.set_visible(False)
    finite = metric[np.isfinite(metric)]
    ceiling = float(np.max(finite, initial=1.0))
    shown = np.where(np.isfinite(metric), metric, ceiling)
    for ax, (xlabel, x) in zip(axes.flat, drawn.items(), strict=False):
        ax.scatter(x[~worst], shown[~worst], s=4, alpha=0.4, label="others")
        ax.scatter(x[worst], shown[worst], s=10, color="C3", label=f"worst {WORST_FRACTION:.0%}")
        if limit is not None:
            ax.axhline(limit, color="k", ls="--", lw=0.8, label="specification")
        ax.set_xlabel(xlabel)
    for row in axes:
        row[0].set_ylabel(label)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig
