"""Numbers and files of one arm run: per-joint metrics, the specification per joint,
and the same run without the EID estimate for comparison."""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

from ..analysis.metrics import NOISE_WINDOW, torque_noise
from ..scenario import Scenario
from ..sim.arm_dispatch import run_arm_digital, simulate_arm_scenario
from ..sim.arm_sampled import Progress
from ..sim.result import SimulationResult


def arm_summary(
    scenario: Scenario, result: SimulationResult, baseline: SimulationResult | None = None
) -> dict[str, object]:
    """The JSON object of ``flexjoint simulate`` on an arm scenario.

    ``estimator`` and ``derivatives`` name the design's structure (``"tracker"`` or
    ``"observer"``; ``"tracker"`` or ``"kalman"``). ``joints[i]`` holds joint i's metrics
    (units as :class:`Metrics`), whether it meets the scenario's specification, and with
    ``baseline`` the max |e| after ``metrics.after`` of the run without the EID estimate
    and the ratio.
    """
    joints = []
    metrics = (
        result.joint_metrics(scenario.metrics_after, scenario.settling_band)
        if result.ok
        else ()
    )
    other = (
        baseline.joint_metrics(scenario.metrics_after, scenario.settling_band)
        if baseline is not None and baseline.ok
        else ()
    )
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
    certificates = [c.as_dict() for c in scenario.arm_design.certificates]
    return {
        "scenario": scenario.name,
        "estimator": scenario.arm_design.estimator,
        "derivatives": scenario.arm_design.derivatives,
        "status": result.status.value,
        "message": result.message,
        "joints": joints,
        "meets_specification": bool(joints) and all(j["meets_specification"] for j in joints),
        "certificates": certificates,
    }


def sampled_arm_run(
    scenario: Scenario, sample_time: float, allow_uncertified: bool = False,
    progress: Progress | None = None,
) -> tuple[SimulationResult, dict[str, object]]:
    """``scenario`` under its digital controller at ``sample_time`` (s), reading its
    ``[sensor]``, and its summary (with ``sample_time``, ``discretization``,
    ``computation_delay``, ``counts_per_revolution``, ``replaced_readings`` and per joint
    ``torque_noise_after``, N·m: :func:`~flexjoint.analysis.metrics.torque_noise` after
    ``metrics.after``). ``progress(done, total)`` follows the samples."""
    result, digital = run_arm_digital(scenario, sample_time, allow_uncertified, progress)
    summary = arm_summary(scenario, result)
    summary.update(sample_time=digital.sample_time,
                   discretization=digital.discrete.method.value,
                   computation_delay=digital.computation_delay,
                   counts_per_revolution=scenario.sensor.counts_per_revolution,
                   replaced_readings=digital.replaced_readings)
    joints = summary["joints"]
    assert isinstance(joints, list)
    if result.ok and result.t[-1] > scenario.metrics_after + NOISE_WINDOW:
        for i, entry in enumerate(joints):
            entry["torque_noise_after"] = torque_noise(result.t, result.tau[:, i],
                                                       scenario.metrics_after)
    return result, summary


def arm_run(
    scenario: Scenario, sample_time: float | None = None, allow_uncertified: bool = False,
    progress: Progress | None = None,
) -> tuple[SimulationResult, SimulationResult | None, dict[str, object]]:
    """``(result, baseline, summary)``: continuous with and (tracker estimator) without
    the EID estimate, or with ``sample_time`` (or the scenario's) its digital controller
    (no baseline); ``progress(done, total)`` follows a digital run's samples.

    Raises
    ------
    ParameterError
        If the scenario models its encoders (``[sensor]``) but runs no digital loop
        (:func:`~flexjoint.sim.arm_dispatch.simulate_arm_scenario`).
    """
    if sample_time is None:
        sample_time = scenario.sample_time
    if sample_time is not None:
        result, summary = sampled_arm_run(scenario, sample_time, allow_uncertified, progress)
        return result, None, summary
    result = simulate_arm_scenario(scenario, allow_uncertified=allow_uncertified)
    baseline = (
        simulate_arm_scenario(scenario, use_estimate=False, allow_uncertified=allow_uncertified)
        if scenario.arm_design.estimator == "tracker"
        else None
    )
    return result, baseline, arm_summary(scenario, result, baseline)


def write_arm_run(
    scenario: Scenario, out: Path, sample_time: float | None = None,
    allow_uncertified: bool = False, progress: Progress | None = None,
) -> tuple[SimulationResult, dict[str, object]]:
    """:func:`arm_run`, writing ``timeseries.csv``, ``metrics.json`` and ``response.png``
    into ``out``."""
    result, baseline, summary = arm_run(scenario, sample_time, allow_uncertified, progress)
    out.mkdir(parents=True, exist_ok=True)
    result.to_csv(out / "timeseries.csv")
    (out / "metrics.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    title = "\n".join(textwrap.wrap(f"{scenario.name}: {scenario.description}", 90))
    from .figures import plot_joints

    if result.t.size:
        plot_joints(result, baseline, title=title).savefig(out / "response.png", dpi=120)
    return result, summary
