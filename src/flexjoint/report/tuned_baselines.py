"""What ``compare --tune-baselines`` reports of its searches: the budget, the cost and
each baseline's tuned settings, in ``comparison.json`` and ``comparison.md``."""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import TYPE_CHECKING, Any

from ..analysis.tuning import TuneOptions, cost_meaning

if TYPE_CHECKING:
    from ..analysis.baseline_tuning import TunedBaseline
    from ..scenario import Scenario

CONSTRAINTS = (
    "the scenario's loop (its sample time, encoders, delay and torque limit), a stable "
    "sampled loop on the nominal plant, no divergence on any scoring plant, and a peak "
    "|τ| on each scoring plant no larger than the scenario's own design's"
)


def plain(value: Any) -> Any:
    """``value`` (settings) as JSON-ready data: dataclasses as objects, enums by value."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _number(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def tuning_summary(
    scenario: Scenario, tuned: dict[str, TunedBaseline], options: TuneOptions
) -> dict[str, Any]:
    """The ``tuning`` object of ``comparison.json``."""
    meaning, unit = cost_meaning(scenario, options)
    controllers: dict[str, Any] = {}
    for name, entry in tuned.items():
        if entry.result is None:
            controllers[name] = {"tuned": False, "reason": entry.skipped}
            if entry.own is not None:
                controllers[name]["cost"] = _number(entry.own.cost)
                controllers[name]["refused"] = entry.own.refused
            continue
        best, start = entry.result.best, entry.result.paper
        found = best is not start
        controllers[name] = {
            "tuned": True,
            "evaluations": entry.result.evaluations,
            "default_cost": _number(start.cost),
            "default_refused": start.refused,
            "cost": _number(best.cost) if best.feasible else None,
            "feasible": best.feasible,
            "improved": found,
            "settings": plain(best.settings),
            "note": "" if best.feasible else (
                "no candidate met the constraints within the budget: the comparison runs "
                f"its defaults, which fail them ({start.refused})"
            ),
        }
    constraints = CONSTRAINTS
    if options.robust:
        constraints = constraints.replace("the scenario's own design's", "the torque limit")
    if math.isfinite(options.torque_noise):
        constraints += (f", and a standard deviation of τ over the last 10 s on the scenario's "
                        f"plant of at most {options.torque_noise:g} N·m")  # fmt: skip
    return {
        "budget": options.budget,
        "seed": options.seed,
        "robust": options.robust,
        "cost": meaning,
        "cost_unit": unit,
        "constraints": constraints,
        "eid": "the scenario's own design, not tuned here",
        "controllers": controllers,
    }


def tuning_lines(tuning: dict[str, Any] | None) -> list[str]:
    """Lines under the comparison's table: what was tuned and how well."""
    if tuning is None:
        return []
    unit = tuning["cost_unit"]
    lines = [
        f"baselines tuned: budget {tuning['budget']} evaluations each, seed {tuning['seed']}; "
        f"cost: {tuning['cost']}; constraints: {tuning['constraints']}; EID: {tuning['eid']}"
    ]
    for name, entry in tuning["controllers"].items():
        if not entry["tuned"]:
            cost = entry.get("cost")
            scored = "" if cost is None else f", cost {cost:.4g} {unit}"
            if entry.get("refused"):
                scored += f" (beyond a constraint: {entry['refused']})"
            lines.append(f"{name}: not tuned, {entry['reason']}{scored}")
        elif not entry["feasible"]:
            lines.append(f"{name}: {entry['note']}")
        else:
            default = entry["default_cost"]
            before = f"{default:.4g} {unit}" if default is not None else "n/a"
            if entry["default_refused"]:
                before += f" (refused: {entry['default_refused']})"
            lines.append(f"{name}: cost {before} with its defaults -> {entry['cost']:.4g} {unit} "
                         f"tuned, settings {entry['settings']}")  # fmt: skip
    return lines
