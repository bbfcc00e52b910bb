"""``flexjoint tune``'s outputs: ``tuned.toml`` (a complete scenario) and a report."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import tomli_w
from matplotlib.figure import Figure

from ..analysis.metrics import METRIC_LABELS, METRIC_UNITS
from ..analysis.montecarlo import Study, default_chunk, run_chunk, run_study
from ..analysis.tuning import (
    Evaluation,
    Settings,
    TuneOptions,
    TuneResult,
    bounds_for,
    tuned_scenario,
)
from ..design.observer_eid import ObserverEIDSettings
from ..model.params import PlantParameters
from ..model.uncertainty import SamplingDesign
from ..sim.dispatch import simulate, simulate_plant
from ..sim.result import SimulationResult
from .html import write_html

if TYPE_CHECKING:
    from ..scenario import Scenario

CHECK_RUNS = 1000
"""Plants of the closing robustness check (Latin hypercube over the box)."""
CHECK_ARMS = 200
"""Arms of an arm's closing robustness check (Latin hypercube over the box)."""


def tuned_toml(source_text: str, scenario: Scenario, settings: Settings) -> str:
    """The scenario file ``source_text`` with the tuned design written into it (an arm's:
    each joint's weights in ``[[controller.joints]]``)."""
    if scenario.is_arm:
        return _tuned_arm_toml(source_text, scenario, settings)
    data = tomllib.loads(source_text)
    tuned = tuned_scenario(scenario, settings)
    data["name"] = f"{scenario.name}-tuned"
    data["description"] = f"{data.get('description', scenario.name)} (tuned by flexjoint tune)"
    controller = data.setdefault("controller", {})
    if isinstance(settings, ObserverEIDSettings):
        kalman = controller.setdefault("kalman", {})
        kalman["link_disturbance"] = settings.kalman.link_disturbance
        kalman["motor_disturbance"] = settings.kalman.motor_disturbance
    else:
        controller["gamma"] = settings.gamma
        controller.setdefault("observer", {})["rho"] = settings.observer.rho
        data.setdefault("solver", {})["step"] = tuned.solver.step
    controller.setdefault("feedback", {})["q2"] = settings.feedback.q2
    if settings.feedback.bandwidth is not None:
        controller["feedback"]["bandwidth"] = settings.feedback.bandwidth
    controller.setdefault("filter", {})["time_constant"] = settings.lowpass.time_constant
    header = "# Written by `flexjoint tune`: the source scenario with the tuned EID design.\n"
    return header + tomli_w.dumps(data)


def _joint_table(settings: Settings) -> dict[str, object]:
    """The ``[[controller.joints]]`` table of one joint's searched weights."""
    table: dict[str, object] = {
        "feedback": {"q2": settings.feedback.q2, "bandwidth": settings.feedback.bandwidth or 1.0},
        "filter": {"time_constant": settings.lowpass.time_constant},
    }
    if not isinstance(settings, ObserverEIDSettings):
        table["observer"] = {"rho": settings.observer.rho}
        table["gamma"] = settings.gamma
    return table


def _tuned_arm_toml(source_text: str, scenario: Scenario, settings: tuple[Settings, ...]) -> str:
    data = tomllib.loads(source_text)
    data["name"] = f"{scenario.name}-tuned"
    data["description"] = f"{data.get('description', scenario.name)} (tuned by flexjoint tune)"
    data["controller"]["joints"] = [_joint_table(s) for s in settings]
    header = "# Written by `flexjoint tune`: the source scenario with each joint's tuned weights.\n"
    return header + tomli_w.dumps(data)


def check_runs(scenario: Scenario) -> int:
    """Draws of the closing robustness check: :data:`CHECK_RUNS` plants, or
    :data:`CHECK_ARMS` arms (a digital two-link run takes about 0.3 s)."""
    return CHECK_ARMS if scenario.is_arm else CHECK_RUNS


def robustness(scenario: Scenario, seed: int) -> dict[str, float]:
    """Fractions stable / meeting the spec over :func:`check_runs` draws from the box."""
    if scenario.is_arm:
        runs = check_runs(scenario)
        table, _ = run_study(Study(scenario, runs, seed, chunk_size=default_chunk(scenario)))
        return {"runs": runs, "fraction_stable": float(table["stable"].mean()),
                "fraction_meeting_spec": float(table["meets_spec"].mean())}  # fmt: skip
    study = Study(scenario, CHECK_RUNS, seed=seed, design=SamplingDesign.LHS, chunk_size=250)
    tables = [run_chunk(study, i)[0] for i in range(study.n_chunks)]
    stable = np.concatenate([t["stable"].to_numpy() for t in tables])
    spec = np.concatenate([t["meets_spec"].to_numpy() for t in tables])
    return {"fraction_stable": float(stable.mean()), "fraction_meeting_spec": float(spec.mean())}


def _row(evaluation: Evaluation) -> dict[str, object]:
    s = evaluation.settings
    searched: dict[str, float] = {
        "time_constant": s.lowpass.time_constant,
        "q2": s.feedback.q2,
        "bandwidth": s.feedback.bandwidth or 1.0,
    }
    if isinstance(s, ObserverEIDSettings):
        searched["link_disturbance"] = s.kalman.link_disturbance
        searched["motor_disturbance"] = s.kalman.motor_disturbance
    else:
        searched["rho"] = s.observer.rho
        searched["gamma"] = s.gamma
    return {**searched, **_scores(evaluation),
            "worst_torque_noise": evaluation.worst_torque_noise}  # fmt: skip


def write_tuning(
    scenario: Scenario, source_text: str, result: TuneResult, options: TuneOptions, out: Path
) -> dict[str, object]:
    """Write ``tuned.toml``, ``tune.json``, ``tuning.png``, ``report.md`` and
    ``report.html``; return the JSON data."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "tuned.toml").write_text(
        tuned_toml(source_text, scenario, result.best.settings), encoding="utf-8"
    )
    if scenario.is_arm:
        return _write_arm_tuning(scenario, result, options, out)
    designs = {"paper": result.paper, "tuned": result.best}
    checks: dict[str, dict[str, object]] = {}
    runs: dict[str, SimulationResult] = {}
    for name, evaluation in designs.items():
        variant = tuned_scenario(scenario, evaluation.settings)
        run = runs[name] = simulate(variant)
        m3 = run.metrics(after=options.after, band=scenario.settling_band)
        m = run.metrics(after=scenario.metrics_after, band=scenario.settling_band)
        checks[name] = {
            **_row(evaluation),
            "certified": variant.certificate.certified,
            "scenario_plant": {
                "status": run.status.value,
                f"max_error_after_{options.after:g}s": m3.max_error_after,
                f"max_error_after_{scenario.metrics_after:g}s": m.max_error_after,
                "settling_time": m.settling_time,
                "overshoot": m.overshoot,
                "peak_torque": m.peak_torque,
            },
            "box": robustness(variant, options.seed),
        }
        if options.robust and result.plants and evaluation.worst_plant >= 0:
            plant = result.plants[evaluation.worst_plant]
            assert isinstance(plant, PlantParameters), "--robust scores a single link's plants"
            checks[name]["worst_plant"] = _worst_plant(variant, plant, options)
    data: dict[str, object] = {
        "scenario": scenario.name,
        "units": {
            **METRIC_UNITS,
            "time_constant": "s",
            "gamma": "rad/s",
            "bandwidth": "rad/s",
            "rho": "1",
            "q2": "1",
            "gf_hinf": "1",
            "cost": "s (set-point) or rad (moving)",
            "worst_peak_torque": "N·m",
            "worst_torque_noise": "N·m",
            "paper_peak_torques": "N·m",
            "max_error_after_*": "rad",
            "fraction_*": "1",
        },
        "options": dataclasses.asdict(options),
        "bounds": bounds_for(result.paper.settings),
        "paper_peak_torques": list(result.paper_peaks),
        "evaluations": result.evaluations,
        "designs": checks,
    }
    (out / "tune.json").write_text(
        json.dumps(_json_ready(data), indent=2, allow_nan=False) + "\n", encoding="utf-8"
    )
    _figure(scenario.name, result, runs).savefig(out / "tuning.png", dpi=120)
    if options.robust and result.plants and result.best.worst_plant >= 0:
        worst = result.plants[result.best.worst_plant]
        assert isinstance(worst, PlantParameters), "--robust scores a single link's plants"
        worst_runs = {name: simulate_plant(tuned_scenario(scenario, e.settings), worst)
                      for name, e in designs.items()}  # fmt: skip
        _worst_figure(scenario.name, worst, worst_runs).savefig(out / "worst.png", dpi=120)
    (out / "report.md").write_text(_markdown(data, options), encoding="utf-8")
    write_html(out / "report.md")
    return data


def _worst_plant(variant: Scenario, plant: PlantParameters, options: TuneOptions) -> dict:
    """The plant a design scored worst on, and that design's metrics there."""
    run = simulate_plant(variant, plant)
    m = run.metrics(after=options.after, band=variant.settling_band)
    return {"m": plant.m, "L": plant.L, "I": plant.I, "J": plant.J, "K": plant.K,
            "status": run.status.value, "settling_time": m.settling_time,
            "overshoot": m.overshoot, f"max_error_after_{options.after:g}s": m.max_error_after,
            "peak_torque": m.peak_torque}  # fmt: skip


def _error_and_torque(err_ax: Any, tau_ax: Any, runs: dict[str, SimulationResult]) -> None:
    """Both designs' error and torque, the scenario's in C0, the tuned in C3; an arm's
    joints solid, dashed, dotted, ..."""
    for (label, run), colour in zip(runs.items(), ("C0", "C3"), strict=True):
        shown = "scenario's design" if label == "paper" else label
        for j in range(run.joints):
            one, style = run.joint(j), ("-", "--", ":", "-.")[j % 4]
            named = shown if run.joints == 1 else f"{shown}, joint {j + 1}"
            err_ax.plot(one.t, one.error, style, color=colour, lw=1.0, label=named)
            tau_ax.plot(one.t, one.tau, style, color=colour, lw=1.0, label=named)
    err_ax.set_ylabel(r"error $q - q_d$ (rad)")
    tau_ax.set_ylabel(r"torque $\tau$ (N·m)")


def _worst_figure(name: str, plant: PlantParameters, runs: dict[str, SimulationResult]) -> Figure:
    """Both designs on the plant the tuned design scored worst on."""
    fig = Figure(figsize=(11, 3.8), layout="constrained")
    err_ax, tau_ax = fig.subplots(1, 2)
    _error_and_torque(err_ax, tau_ax, runs)
    for axis in (err_ax, tau_ax):
        axis.set_xlabel("time (s)")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    fig.suptitle(f"{name}: the tuned design's worst plant, m = {plant.m:.4g}, L = {plant.L:.4g}, "
                 f"I = {plant.I:.4g}, J = {plant.J:.4g}, K = {plant.K:.4g}")  # fmt: skip
    return fig


def _markdown(data: dict[str, object], options: TuneOptions) -> str:
    designs = data["designs"]
    assert isinstance(designs, dict)
    observer = "link_disturbance" in designs["paper"]
    how = "worst" if options.robust else "mean"
    searched = (
        [
            ("link_disturbance", "Kalman intensity of d̈1", "(rad/s⁴)²·s"),
            ("motor_disturbance", "Kalman intensity of ḋ2", "(rad/s³)²·s"),
        ]
        if observer
        else [("rho", "ρ", "1"), ("gamma", "γ", "rad/s")]
    )
    keys = [
        *searched,
        ("time_constant", "T", "s"),
        ("q2", "q2", "1"),
        ("bandwidth", "ω of Q2 = q2·diag(ω⁶, ω⁴, ω², 1)", "rad/s"),
        *([] if observer else [("gf_hinf", "‖GF‖∞", "1")]),
        ("cost", "cost (tuning plants)", "s or rad"),
        ("worst_peak_torque", "largest peak \\|τ\\| (tuning plants)", "N·m"),
        ("worst_torque_noise", "std of τ over the last 10 s (scenario's plant)", "N·m"),
    ]
    lines = [
        f"# Tuning of {data['scenario']}",
        "",
        f"Differential evolution, budget {options.budget}, seed {options.seed}; cost on the "
        f"nominal plant, the scenario's plant, "
        + ("the box's corners " if options.robust else "")
        + f"and {options.plants} plants from the box "
        f"(see `flexjoint.analysis.tuning`): the {how} settling time plus the overshoot beyond "
        f"its limit for a set-point (s), the {how} max |e| after the window for a moving "
        "reference (rad); peak torque no higher than the scenario's design "
        f"on any of them (tolerance {options.torque_tolerance:.2%}); certificate: "
        + ("the loop check of the Kalman estimator." if observer else f"‖GF‖∞ ≤ {options.margin}."),
        "",
        "| quantity | unit | paper | tuned |",
        "|---|---|---|---|",
    ]
    for key, label, unit in keys:
        row = [_number(designs[d][key]) for d in ("paper", "tuned")]
        lines.append(f"| {label} | {unit} | {row[0]} | {row[1]} |")
    for key in designs["paper"]["scenario_plant"]:
        if key == "status":
            continue
        row = [designs[d]["scenario_plant"][key] for d in ("paper", "tuned")]
        if all(_number(v) == "—" for v in row):  # does not apply (settling of a moving reference)
            continue
        label, unit = _scenario_metric(key)
        lines.append(
            f"| scenario's plant: {label} | {unit} | {_number(row[0])} | {_number(row[1])} |"
        )
    for key, label in (
        ("fraction_stable", "stable"),
        ("fraction_meeting_spec", "meeting the specification"),
    ):
        row = [designs[d]["box"][key] for d in ("paper", "tuned")]
        lines.append(
            f"| {CHECK_RUNS} plants from the box: {label} | % | {100 * row[0]:.1f} "
            f"| {100 * row[1]:.1f} |"
        )
    lines += ["", "![the search and both designs on the scenario's plant](tuning.png)"]
    worst = designs["tuned"].get("worst_plant")
    if isinstance(worst, dict):
        plant = ", ".join(f"{k} = {worst[k]:.4g}" for k in ("m", "L", "I", "J", "K"))
        lines += ["", f"The tuned design's worst plant: {plant}.", "",
                  "![both designs on it](worst.png)"]  # fmt: skip
    return "\n".join(lines) + "\n"


def _figure(name: str, result: TuneResult, runs: dict[str, SimulationResult]) -> Figure:
    """(a) the cost of every candidate; (b) error and (c) torque of both designs on the
    scenario's plant."""
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    top, bottom = fig.subfigures(2, 1)  # type: ignore[misc]
    ax = top.subplots()
    history = np.asarray(result.history)
    ax.semilogy(np.arange(1, history.size + 1), history, ".", ms=3, color="0.5",
                label="candidate (penalised if refused)")  # fmt: skip
    for label, evaluation, colour in (("scenario's design", result.paper, "C0"),
                                      ("tuned", result.best, "C3")):  # fmt: skip
        ax.axhline(evaluation.cost, color=colour, lw=1.2, label=f"{label}: {evaluation.cost:.4g}")
    ax.set_xlabel("candidate")
    ax.set_ylabel("cost (s or rad)")
    ax.set_title(f"(a) {name}: differential evolution", loc="left")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    err_ax, tau_ax = bottom.subplots(1, 2)
    _error_and_torque(err_ax, tau_ax, runs)
    where = "arm" if next(iter(runs.values())).joints > 1 else "plant"
    for axis, title in ((err_ax, "(b) error"), (tau_ax, "(c) torque")):
        axis.set_xlabel("time (s)")
        axis.set_title(f"{title} on the scenario's {where}", loc="left")
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=8)
    return fig


def _number(value: object) -> str:
    """A table cell: ``—`` where the value does not apply, ``never`` for infinity."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    assert isinstance(value, (int, float))
    return "never" if math.isinf(value) else f"{value:.4g}"


def _scenario_metric(key: str) -> tuple[str, str]:
    """Reader's label and unit of a ``scenario_plant`` key (``max_error_after_5s``, ...)."""
    if key.startswith("max_error_after_"):
        after = key.removeprefix("max_error_after_").removesuffix("s")
        return f"max \\|e\\| after {after} s", "rad"
    return METRIC_LABELS[key].replace("|", "\\|"), METRIC_UNITS[key]


def _json_ready(value: object) -> object:
    """``value`` with every NaN or infinity replaced by ``None`` (JSON ``null``)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    return value


def _write_arm_tuning(
    scenario: Scenario, result: TuneResult, options: TuneOptions, out: Path
) -> dict[str, object]:
    """An arm's ``tune.json``, ``tuning.png``, ``report.md`` and ``report.html``."""
    designs = {"paper": result.paper, "tuned": result.best}
    checks: dict[str, dict[str, object]] = {}
    runs: dict[str, SimulationResult] = {}
    for name, evaluation in designs.items():
        variant = dataclasses.replace(scenario, controller=evaluation.settings)
        run = runs[name] = simulate(variant)
        checks[name] = {
            "joints": [_joint_table(s) for s in evaluation.settings],
            **_scores(evaluation),
            "certified": variant.refusal is None,
            "scenario_plant": {
                "status": run.status.value,
                "joints": [m.as_dict() for m in run.joint_metrics(scenario.metrics_after,
                                                             scenario.settling_band)],
            },
            "box": robustness(variant, options.seed),
        }  # fmt: skip
    data: dict[str, object] = {
        "scenario": scenario.name,
        "units": {**METRIC_UNITS, "cost": "s (set-points) or rad (moving references)",
                  "time_constant": "s", "bandwidth": "rad/s", "gamma": "rad/s", "rho": "1",
                  "q2": "1", "gf_hinf": "1", "worst_peak_torque": "N·m",
                  "paper_peak_torques": "N·m", "fraction_*": "1"},
        "options": dataclasses.asdict(options),
        "bounds": arm_bounds(scenario),
        "paper_peak_torques": list(result.paper_peaks),
        "evaluations": result.evaluations,
        "designs": checks,
    }  # fmt: skip
    (out / "tune.json").write_text(
        json.dumps(_json_ready(data), indent=2, allow_nan=False) + "\n", encoding="utf-8"
    )
    _figure(scenario.name, result, runs).savefig(out / "tuning.png", dpi=120)
    (out / "report.md").write_text(_arm_markdown(scenario, data, result, options),
                                   encoding="utf-8")  # fmt: skip
    write_html(out / "report.md")
    return data


def _scores(evaluation: Evaluation) -> dict[str, float]:
    """An evaluation's cost and its parts (the JSON keys of a link's design rows)."""
    return {
        "cost": evaluation.cost,
        "gf_hinf": evaluation.gf_hinf,
        "mean_error_after": evaluation.mean_error,
        "mean_settling_time": evaluation.mean_settling,
        "worst_overshoot": evaluation.worst_overshoot,
        "worst_peak_torque": evaluation.worst_peak_torque,
    }


def _arm_markdown(
    scenario: Scenario, data: dict[str, object], result: TuneResult, options: TuneOptions
) -> str:
    designs = data["designs"]
    assert isinstance(designs, dict)
    rows = []
    for name in ("paper", "tuned"):
        check = designs[name]
        errors = " / ".join(_number(j["max_error_after"])
                            for j in check["scenario_plant"]["joints"])  # fmt: skip
        box = check["box"]
        shown = "scenario's design" if name == "paper" else name
        rows.append(f"| {shown} | {_number(check['cost'])} | {_number(check['gf_hinf'])} | "
                    f"{errors} | {box['fraction_stable']:.1%} | "
                    f"{box['fraction_meeting_spec']:.1%} |")  # fmt: skip
    runs = check_runs(scenario)
    lines = [
        f"# {scenario.name}: every joint's EID weights tuned", "",
        f"{result.evaluations} candidates (differential evolution, seed {options.seed}) scored "
        f"on the nominal arm, the scenario's true arm and {options.plants} arms from its box; "
        "each under its chains' certificates, the coupled-loop check and, for a digital "
        "loop, the sampled-loop check (see `flexjoint.analysis.arm_tuning`).", "",
        f"| design | cost | worst ‖GF‖∞ | max \\|e\\| after {scenario.metrics_after:g} s per "
        f"joint, true arm (rad) | stable over {runs} arms | meeting the specification |",
        "|---|---|---|---|---|---|", *rows, "",
        "![the search and both designs on the scenario's arm](tuning.png)", "",
    ]  # fmt: skip
    return "\n".join(lines)


def arm_bounds(scenario: Scenario) -> list[dict[str, tuple[float, float]]]:
    """Per joint, the searched parameters' ranges (their values, not log10)."""
    from ..analysis.arm_tuning import searched, searched_names

    ranges = searched(scenario)
    out, first = [], 0
    for names in searched_names(scenario):
        chunk = ranges[first : first + len(names)]
        out.append({key: (10.0**lo, 10.0**hi) for key, (lo, hi) in zip(names, chunk, strict=True)})
        first += len(names)
    return out
