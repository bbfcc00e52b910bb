"""Tables, JSON and the figure of an arm comparison."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

from ..analysis.arm_compare import ArmComparisonRun
from ..sim.result import SimulationResult, Status
from .figures import plot_joint_errors


def _joints(result: SimulationResult, after: float, band: float) -> list[dict[str, float | None]]:
    if not result.ok:
        return []
    return [m.as_dict() for m in result.joint_metrics(after, band)]


def arm_comparison_summary(
    runs: Sequence[ArmComparisonRun], after: float = 5.0, band: float = 0.02
) -> dict[str, object]:
    """Per controller: ``status``, ``message``, ``joints`` (metrics per joint) and the same
    under ``"nominal"``."""
    def entry(result: SimulationResult) -> dict[str, object]:
        return {"status": result.status.value, "message": result.message,
                "joints": _joints(result, after, band)}

    return {run.name: {**entry(run.perturbed), "nominal": entry(run.nominal)} for run in runs}


def _cell(value: float | None) -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value:.4g}"


def arm_markdown_table(runs: Sequence[ArmComparisonRun], after: float = 5.0) -> str:
    """One row per controller and joint: max |e| after ``after`` and peak |τ|, perturbed
    and nominal."""
    lines = [
        f"| controller | joint | max \\|e\\| after {after:g} s (rad) | peak \\|τ\\| (N·m) | "
        f"nominal: max \\|e\\| after {after:g} s (rad) |",
        "|---|---|---|---|---|",
    ]
    for run in runs:
        perturbed = _joints(run.perturbed, after, 0.02)
        nominal = _joints(run.nominal, after, 0.02)
        for j in range(run.perturbed.joints):
            p = perturbed[j] if perturbed else {}
            q = nominal[j] if nominal else {}
            status = "" if run.perturbed.ok else f" ({run.perturbed.status.value})"
            lines.append(
                f"| {run.name}{status} | {j + 1} | {_cell(p.get('max_error_after'))} | "
                f"{_cell(p.get('peak_torque'))} | {_cell(q.get('max_error_after'))} |"
            )
    return "\n".join(lines) + "\n"


def arm_refusals(runs: Sequence[ArmComparisonRun]) -> list[str]:
    """One line per refused controller: its name and the reason."""
    return [f"{run.name} refused: {run.perturbed.message or 'no reason given'}"
            for run in runs if run.perturbed.status is Status.REFUSED]


def write_arm_comparison(
    runs: Sequence[ArmComparisonRun], out: Path, title: str, after: float = 5.0
) -> dict[str, object]:
    """Write ``comparison.md``, ``comparison.json`` and ``comparison.png`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    data = arm_comparison_summary(runs, after)
    (out / "comparison.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    table = arm_markdown_table(runs, after)
    refused = "".join(f"- {line}\n" for line in arm_refusals(runs))
    (out / "comparison.md").write_text(
        f"# {title}\n\n{table}\n{refused + chr(10) if refused else ''}"
        "![errors](comparison.png)\n", encoding="utf-8"
    )
    errors = {run.name: run.perturbed for run in runs}
    plot_joint_errors(errors, title, "perturbed arm").savefig(out / "comparison.png", dpi=120)
    return data
