"""``flexjoint analyze`` of an n-joint arm: each chain's design, the coupled loop's check
and, per joint, the margins at the plant input with the other joints' loops closed."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..analysis.margins import arm_loops, margins_of
from ..scenario import Scenario
from .design_summary import design_summary
from .loop_analysis import MARGIN_UNITS, bode_figure, margin_rows, write_analysis_files


def write_arm_analysis(scenario: Scenario, out: Path) -> dict[str, object]:
    """Write ``analysis.json``, ``analysis.md``, ``report.html``, ``poles.png`` and
    ``margins.png`` of ``scenario``'s EID design; return the JSON data.

    ``joints[i]`` is :func:`~flexjoint.report.design_summary.design_summary`'s entry of
    joint i with its ``input_margins``: the continuous loop broken at τ_i on the
    nominal arm at rest at the references' final values, every other joint's loop
    closed (:func:`~flexjoint.analysis.margins.joint_loop`). A digital loop is
    approximated by its continuous controller here, as for one link.
    """
    out.mkdir(parents=True, exist_ok=True)
    summary = design_summary(scenario)
    loops, angles = arm_loops(scenario)
    margins = [margins_of(loop, float(a)) for loop, a in zip(loops, angles, strict=True)]
    joints: list[dict[str, Any]] = summary["joints"]  # type: ignore[assignment]
    for joint, m in zip(joints, margins, strict=True):
        joint["input_margins"] = m.as_dict()
    figure = bode_figure(scenario.name, [
        (f"joint {i + 1} broken at τ{i + 1}", loop, m)
        for i, (loop, m) in enumerate(zip(loops, margins, strict=True))
    ])  # fmt: skip
    figure.savefig(out / "margins.png", dpi=120)
    _poles_figure(scenario.name, joints).savefig(out / "poles.png", dpi=120)
    data: dict[str, object] = {
        **summary,
        "units": {"feedback_poles": "rad/s", "observer_poles": "rad/s",
                  "estimator_poles": "rad/s", "kalman_poles": "rad/s",
                  **{f"input_margins.{k}": v for k, v in MARGIN_UNITS.items()}},
    }  # fmt: skip
    check = summary["coupled_check"]
    assert isinstance(check, dict)
    rows = [
        ("coupled loop along the references: largest real part", "1/s",
         f"{check['largest_real_part']:+.4g}"),
        ("its share of unstable frozen points", "1", f"{check['unstable_fraction']:.0%}"),
    ]  # fmt: skip
    for i, m in enumerate(margins):
        rows += [(f"joint {i + 1}: {a}", b, c) for a, b, c in margin_rows(m)]
    rows.append(("certified", "—", "yes" if summary["certified"] else "no"))
    write_analysis_files(
        out, data, f"{scenario.name}: analysis of the {scenario.n}-joint EID design",
        "Each joint's chain (its poles), the coupled loop linearised along the references, "
        "and per joint the continuous loop broken at that joint's torque with the others "
        f"closed, linearised at rest at q = {np.round(angles, 4).tolist()} rad on the "
        "nominal arm.",
        rows, "poles of each chain", "Bode figures of the loops broken at each joint's torque",
    )  # fmt: skip
    return data


def _poles_figure(name: str, joints: list[dict[str, Any]]) -> Figure:
    """Per joint: its chain's feedback poles and its estimator's (observer, Kalman)."""
    fig = Figure(figsize=(5 * len(joints) + 1, 4), layout="constrained")
    axes = fig.subplots(1, len(joints), squeeze=False)[0]
    for i, (ax, joint) in enumerate(zip(axes, joints, strict=True)):
        leftmost = -1.0
        for key, marker in (("feedback_poles", "x"), ("observer_poles", "+"),
                            ("estimator_poles", "+"), ("kalman_poles", "1")):  # fmt: skip
            if key in joint:
                poles = np.array(joint[key], dtype=float).reshape(-1, 2)
                ax.plot(poles[:, 0], poles[:, 1], marker, ms=9, mew=2,
                        label=key.replace("_", " "))  # fmt: skip
                leftmost = min(leftmost, float(poles[:, 0].min()))
        ax.axvline(0.0, color="k", lw=0.5)
        ax.set_xscale("symlog", linthresh=1.0)
        ax.set_xlim(3.0 * leftmost, 1.0)
        ax.set_xlabel("Re, rad/s (symmetric log)")
        ax.set_ylabel("Im, rad/s")
        ax.set_title(f"{name}: joint {i + 1}", fontsize=10)
        ax.legend(fontsize=8)
    return fig
