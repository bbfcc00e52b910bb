"""``flexjoint tune``'s outputs: ``tuned.toml`` (a complete scenario) and a report."""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import tomli_w

from ..design.observer_eid import ObserverEIDSettings
from ..model.uncertainty import SamplingDesign
from ..sim.continuous import design_certificate, simulate
from .montecarlo import Study, run_chunk
from .tuning import Evaluation, Settings, TuneOptions, TuneResult, bounds_for, tuned_scenario

if TYPE_CHECKING:
    from ..scenario import Scenario

CHECK_RUNS = 1000
"""Plants of the closing robustness check (Latin hypercube over the box)."""


def tuned_toml(source_text: str, scenario: Scenario, settings: Settings) -> str:
    """The scenario file ``source_text`` with the tuned design written into it."""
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


def robustness(scenario: Scenario, seed: int) -> dict[str, float]:
    """Fractions stable / meeting the spec over :data:`CHECK_RUNS` plants from the box."""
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
    return {
        **searched,
        "cost": evaluation.cost,
        "gf_hinf": evaluation.gf_hinf,
        "mean_error_after": evaluation.mean_error,
        "mean_settling_time": evaluation.mean_settling,
        "worst_overshoot": evaluation.worst_overshoot,
        "worst_peak_torque": evaluation.worst_peak_torque,
    }


def write_tuning(
    scenario: Scenario, source_text: str, result: TuneResult, options: TuneOptions, out: Path
) -> dict[str, object]:
    """Write ``tuned.toml``, ``tune.json`` and ``report.md``; return the JSON data."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "tuned.toml").write_text(
        tuned_toml(source_text, scenario, result.best.settings), encoding="utf-8"
    )
    designs = {"paper": result.paper, "tuned": result.best}
    checks: dict[str, dict[str, object]] = {}
    for name, evaluation in designs.items():
        variant = tuned_scenario(scenario, evaluation.settings)
        run = simulate(variant)
        m3 = run.metrics(after=options.after, band=scenario.settling_band)
        m = run.metrics(after=scenario.metrics_after, band=scenario.settling_band)
        checks[name] = {
            **_row(evaluation),
            "certified": design_certificate(variant).certified,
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
    data: dict[str, object] = {
        "scenario": scenario.name,
        "options": dataclasses.asdict(options),
        "bounds": bounds_for(result.paper.settings),
        "paper_peak_torques": list(result.paper_peaks),
        "evaluations": result.evaluations,
        "designs": checks,
    }
    (out / "tune.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    (out / "report.md").write_text(_markdown(data, options), encoding="utf-8")
    return data


def _markdown(data: dict[str, object], options: TuneOptions) -> str:
    designs = data["designs"]
    assert isinstance(designs, dict)
    observer = "link_disturbance" in designs["paper"]
    searched = (
        [
            ("link_disturbance", "Kalman intensity of d̈1"),
            ("motor_disturbance", "Kalman intensity of ḋ2"),
        ]
        if observer
        else [("rho", "ρ"), ("gamma", "γ, rad/s")]
    )
    keys = [
        *searched,
        ("time_constant", "T, s"),
        ("q2", "q2"),
        ("bandwidth", "ω, rad/s (Q2 = q2·diag(ω⁶, ω⁴, ω², 1))"),
        *([] if observer else [("gf_hinf", "‖GF‖∞")]),
        ("cost", "cost (tuning plants)"),
        ("worst_peak_torque", "largest peak \\|τ\\| (tuning plants), N·m"),
    ]
    lines = [
        f"# Tuning of {data['scenario']}",
        "",
        f"Differential evolution, budget {options.budget}, seed {options.seed}; cost on the "
        f"nominal plant, the scenario's plant and {options.plants} plants from the box "
        "(see `flexjoint.analysis.tuning`); peak torque no higher than the scenario's design "
        f"on any of them (tolerance {options.torque_tolerance:.2%}); certificate: "
        + ("the loop check of the Kalman estimator." if observer else f"‖GF‖∞ ≤ {options.margin}."),
        "",
        "| | paper | tuned |",
        "|---|---|---|",
    ]
    for key, label in keys:
        lines.append(f"| {label} | {designs['paper'][key]:.4g} | {designs['tuned'][key]:.4g} |")
    for key in designs["paper"]["scenario_plant"]:
        if key == "status":
            continue
        row = [designs[d]["scenario_plant"][key] for d in ("paper", "tuned")]
        lines.append(f"| scenario's plant: {key} | {row[0]:.4g} | {row[1]:.4g} |")
    for key in ("fraction_stable", "fraction_meeting_spec"):
        row = [designs[d]["box"][key] for d in ("paper", "tuned")]
        lines.append(f"| {CHECK_RUNS} plants from the box: {key} | {row[0]:.1%} | {row[1]:.1%} |")
    return "\n".join(lines) + "\n"
