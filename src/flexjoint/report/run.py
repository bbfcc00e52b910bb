"""What ``flexjoint simulate`` reports of one run, for a single link and for an arm:
the summary (``metrics.json``), the series and the figure."""

from __future__ import annotations

import json
import math
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..analysis.metrics import METRIC_UNITS, NOISE_WINDOW, Metrics, torque_noise
from ..scenario import Scenario
from ..sim.dispatch import sampled_run, simulate
from ..sim.result import SimulationResult, Status

Progress = Callable[[int, int], None]
"""``progress(done, total)``: a digital arm run's samples."""


def scenario_metrics(scenario: Scenario, result: SimulationResult) -> Metrics:
    """The metrics of a single link's ``result`` with ``scenario``'s window and settling
    band."""
    return result.metrics(after=scenario.metrics_after, band=scenario.settling_band)


def run_summary(
    scenario: Scenario,
    result: SimulationResult,
    computed: Metrics | None = None,
    *,
    baseline: SimulationResult | None = None,
    digital: Any = None,
) -> dict:
    """The JSON object of ``flexjoint simulate``.

    A single link: ``status``, ``message``, ``metrics`` (``computed``, the
    :func:`scenario_metrics` of the run, if the caller has them) and their ``units``.
    An arm: ``scenario``, ``estimator`` and ``derivatives`` (the design's structure),
    ``status``, ``message``, ``joints`` (per joint its ``metrics``, whether it
    ``meets_specification`` and, with ``baseline``, the run without the EID estimate:
    ``max_error_after_without_estimate`` and ``estimate_reduction``), the whole
    arm's ``meets_specification``, the chains' ``certificates`` and the ``units``.

    A digital run adds ``sample_time`` (s) and ``events`` (the controller's counts);
    with its controller ``digital`` also ``discretization``, ``computation_delay``,
    ``counts_per_revolution``, ``replaced_readings`` and the torque noise after
    ``metrics.after`` (N·m, :func:`~flexjoint.analysis.metrics.torque_noise`): the
    link's ``torque_noise_after``, an arm's per joint.
    """
    if scenario.is_arm:
        summary = _arm_summary(scenario, result, baseline)
    else:
        metrics = (computed or scenario_metrics(scenario, result)).as_dict()
        if result.status is not Status.OK:  # a diverged or degraded run has no performance
            metrics = {key: None for key in metrics}
        summary = {"status": result.status.value, "message": result.message,
                   "metrics": metrics, "units": dict(METRIC_UNITS)}  # fmt: skip
    if result.sample_times is not None and result.sample_times.size > 1:
        summary["sample_time"] = float(result.sample_times[1] - result.sample_times[0])
        summary["events"] = dict(result.events)
    if digital is not None:
        _add_digital(summary, scenario, result, digital)
    return summary


def _arm_summary(
    scenario: Scenario, result: SimulationResult, baseline: SimulationResult | None
) -> dict[str, Any]:
    after, band = scenario.metrics_after, scenario.settling_band
    metrics = result.joint_metrics(after, band) if result.ok else ()
    other = baseline.joint_metrics(after, band) if baseline is not None and baseline.ok else ()
    joints = []
    for i, m in enumerate(metrics):
        entry: dict[str, object] = {
            "metrics": m.as_dict(),
            "meets_specification": scenario.specification.met(
                m.settling_time, m.max_error_after, m.peak_torque
            ),
        }
        if other:
            without = other[i].max_error_after
            entry["max_error_after_without_estimate"] = without if math.isfinite(without) else None
            ratio = without / m.max_error_after if m.max_error_after > 0 else math.inf
            entry["estimate_reduction"] = ratio if math.isfinite(ratio) else None
        joints.append(entry)
    design = scenario.arm_design
    return {
        "scenario": scenario.name,
        "estimator": design.estimator,
        "derivatives": design.derivatives,
        "status": result.status.value,
        "message": result.message,
        "joints": joints,
        "meets_specification": bool(joints) and all(j["meets_specification"] for j in joints),
        "certificates": [c.as_dict() for c in design.certificates],
        "units": dict(METRIC_UNITS),
    }


def _add_digital(
    summary: dict, scenario: Scenario, result: SimulationResult, digital: Any
) -> None:
    """Add what a digital run's controller tells: its discretisation, delay, encoders and
    replaced readings, and the torque noise after the metrics window."""
    events = result.events
    summary.update({
        "sample_time": digital.sample_time,
        "discretization": digital.method.value,
        "computation_delay": bool(digital.computation_delay),
        "counts_per_revolution": scenario.sensor.counts_per_revolution,
        "replaced_readings": int(events.get("held_q", 0) + events.get("held_theta", 0)),
    })
    after = scenario.metrics_after
    if not (result.ok and result.t[-1] > after + NOISE_WINDOW):
        return
    noises = [torque_noise(result.t, result.joint(i).tau, after) for i in range(result.joints)]
    if scenario.is_arm:
        for entry, noise in zip(summary["joints"], noises, strict=True):
            entry["torque_noise_after"] = noise
    else:
        summary["torque_noise_after"] = noises[0]


def simulation_run(
    scenario: Scenario,
    sample_time: float | None = None,
    allow_uncertified: bool | None = None,
    progress: Progress | None = None,
) -> tuple[SimulationResult, SimulationResult | None, dict]:
    """``(result, baseline, summary)`` of ``flexjoint simulate``: the scenario's run,
    digital with ``sample_time`` (s) or the scenario's own, and on an arm's continuous
    loop with the tracker estimator the same run without the EID estimate (else
    ``None``); ``progress(done, total)`` follows a digital arm run's samples."""
    Ts = scenario.sample_time if sample_time is None else sample_time
    if Ts is not None:
        result, digital = sampled_run(scenario, Ts, allow_uncertified=allow_uncertified,
                                      progress=progress)  # fmt: skip
        return result, None, run_summary(scenario, result, digital=digital)
    result = simulate(scenario, allow_uncertified=allow_uncertified)
    baseline = None
    if scenario.is_arm and scenario.arm_design.estimator == "tracker" and result.ok:
        from ..sim.arm_dispatch import simulate_arm_scenario

        override = scenario.allow_uncertified if allow_uncertified is None else allow_uncertified
        baseline = simulate_arm_scenario(scenario, use_estimate=False, allow_uncertified=override)
    return result, baseline, run_summary(scenario, result, baseline=baseline)


def write_run(
    scenario: Scenario,
    result: SimulationResult,
    out: Path,
    figure: str,
    computed: Metrics | None = None,
    *,
    baseline: SimulationResult | None = None,
    summary: dict | None = None,
) -> dict:
    """Write ``timeseries.csv``, ``metrics.json`` (``summary``, default
    :func:`run_summary`'s) and the figure ``figure.png`` of one run into ``out``; an
    arm's figure draws ``baseline`` dashed."""
    out.mkdir(parents=True, exist_ok=True)
    result.to_csv(out / "timeseries.csv")
    if summary is None:
        summary = run_summary(scenario, result, computed, baseline=baseline)
    (out / "metrics.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    if not result.t.size:
        return summary
    if scenario.is_arm:
        from .figures import plot_joints

        title = "\n".join(textwrap.wrap(f"{scenario.name}: {scenario.description}", 90))
        plot_joints(result, baseline, title=title).savefig(out / f"{figure}.png", dpi=120)
    else:
        title = "\n".join(textwrap.wrap(f"{scenario.name}: {scenario.description}", 80))
        result.plot(title=title).savefig(out / f"{figure}.png", dpi=130)
    return summary
