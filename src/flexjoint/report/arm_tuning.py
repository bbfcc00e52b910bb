"""``flexjoint tune`` of an arm: ``tuned.toml`` with each joint's weights, ``tune.json``,
``tuning.png`` and the report."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path

import tomli_w

from ..analysis.arm_tuning import ArmTuneResult, ChainSettings, searched
from ..analysis.montecarlo import ARM_CHUNK, Study, run_study
from ..analysis.tuning import TuneOptions
from ..design.observer_eid import ObserverEIDSettings
from ..scenario import Scenario
from ..sim.arm_dispatch import simulate_arm_scenario
from ..sim.result import SimulationResult
from .figures import plot_joint_errors
from .html import write_html

CHECK_ARMS = 200
"""Arms of the closing robustness check (Latin hypercube over the box)."""


def _joint_table(settings: ChainSettings) -> dict[str, object]:
    """The ``[[controller.joints]]`` table of one joint's searched weights."""
    table: dict[str, object] = {
        "feedback": {"q2": settings.feedback.q2, "bandwidth": settings.feedback.bandwidth or 1.0},
        "filter": {"time_constant": settings.lowpass.time_constant},
    }
    if not isinstance(settings, ObserverEIDSettings):
        table["observer"] = {"rho": settings.observer.rho}
        table["gamma"] = settings.gamma
    return table


def tuned_arm_toml(source_text: str, scenario: Scenario, settings: tuple[ChainSettings, ...]
                   ) -> str:
    """The scenario file ``source_text`` with each joint's tuned weights in
    ``[[controller.joints]]``."""
    data = tomllib.loads(source_text)
    data["name"] = f"{scenario.name}-tuned"
    data["description"] = f"{data.get('description', scenario.name)} (tuned by flexjoint tune)"
    data["controller"]["joints"] = [_joint_table(s) for s in settings]
    header = "# Written by `flexjoint tune`: the source scenario with each joint's tuned weights.\n"
    return header + tomli_w.dumps(data)


def write_arm_tuning(
    scenario: Scenario, source_text: str, tuned: ArmTuneResult, options: TuneOptions,
    out: Path,
) -> dict[str, object]:
    """Write ``tuned.toml``, ``tune.json``, ``tuning.png``, ``report.md`` and
    ``report.html``; return the JSON data."""
    out.mkdir(parents=True, exist_ok=True)
    result = tuned.result
    (out / "tuned.toml").write_text(tuned_arm_toml(source_text, scenario, tuned.best_settings),
                                    encoding="utf-8")  # fmt: skip
    designs = {"scenario": (result.paper, tuned.paper_settings),
               "tuned": (result.best, tuned.best_settings)}  # fmt: skip
    checks: dict[str, dict[str, object]] = {}
    runs: dict[str, SimulationResult] = {}
    for name, (evaluation, settings) in designs.items():
        variant = dataclasses.replace(scenario, controller=settings)
        run = runs[name] = simulate_arm_scenario(variant)
        table, _ = run_study(Study(variant, CHECK_ARMS, options.seed, chunk_size=ARM_CHUNK))
        checks[name] = {
            "joints": [_joint_table(s) for s in settings],
            "cost": evaluation.cost,
            "worst_gf_hinf": evaluation.gf_hinf if math.isfinite(evaluation.gf_hinf) else None,
            "certified": variant.refusal is None,
            "scenario_arm": {
                "status": run.status.value,
                "joints": [m.as_dict() for m in run.joint_metrics(scenario.metrics_after,
                                                             scenario.settling_band)],
            },
            "box": {"runs": CHECK_ARMS, "fraction_stable": float(table["stable"].mean()),
                    "fraction_meeting_spec": float(table["meets_spec"].mean())},
        }  # fmt: skip
    data: dict[str, object] = {
        "scenario": scenario.name,
        "units": {"cost": "s (set-points) or rad (moving references)", "time_constant": "s",
                  "bandwidth": "rad/s", "gamma": "rad/s", "fraction_*": "1"},
        "options": dataclasses.asdict(options),
        "searched_log10_bounds": searched(scenario),
        "paper_peak_torques": list(result.paper_peaks),
        "evaluations": result.evaluations,
        "designs": checks,
    }  # fmt: skip
    (out / "tune.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    title = f"{scenario.name}: the scenario's design and the tuned one"
    plot_joint_errors(runs, title, "the scenario's arm").savefig(out / "tuning.png", dpi=120)
    rows = []
    for name, check in checks.items():
        joints = check["scenario_arm"]["joints"]  # type: ignore[index]
        errors = " / ".join(f"{j['max_error_after']:.4g}" for j in joints)
        box = check["box"]
        assert isinstance(box, dict)
        rows.append(f"| {name} | {check['cost']:.4g} | {errors} | {box['fraction_stable']:.1%} | "
                    f"{box['fraction_meeting_spec']:.1%} |")  # fmt: skip
    lines = [
        f"# {scenario.name}: every joint's EID weights tuned", "",
        f"{result.evaluations} candidates (differential evolution, seed {options.seed}) scored "
        f"on the nominal arm, the scenario's true arm and {options.plants} arms from its box; "
        "each under its chains' certificates, the coupled-loop check and, for a digital "
        "loop, the sampled-loop check.", "",
        f"| design | cost | max \\|e\\| after {scenario.metrics_after:g} s per joint, true arm "
        f"(rad) | stable over {CHECK_ARMS} arms | meeting the specification |",
        "|---|---|---|---|---|", *rows, "",
        "![the two designs on the scenario's arm](tuning.png)", "",
    ]  # fmt: skip
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")
    write_html(out / "report.md")
    return data
