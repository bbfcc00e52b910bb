"""What ``flexjoint identify`` writes: ``identification.json``, ``plant.toml`` (a
scenario with the identified nominal model) and ``report.html``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from .._io import parse_toml
from ..analysis.identify import FRICTION_WIDTH, PARAMETER_UNITS, PARAMETERS, Identification
from ..scenario_files import read_scenario_text
from .html import write_html

BOX_FLOOR = 0.02
"""Smallest half-width of the written uncertainty box, relative."""
BOX_SIGMAS = 5.0
FRICTION_FLOOR = 0.2
"""Smallest ± fraction of the box's friction factors: friction is identified to about
20 % (docs/identification.md), far less well than the inertias and the spring."""
"""The box's half-width in standard deviations where that is wider than the floor: the
deviations come from white-residual statistics, and quantisation and the smoothed
segment starts make the residuals coloured, so they are optimistic (measured 0.04 to
0.2 % errors against 0.001 to 0.01 % deviations on the test rig)."""


def write_identification(result: Identification, out: Path, like: str, gravity: float | None,
                         source: str) -> list[str]:
    """Write the three files into ``out`` (created); return their names."""
    out.mkdir(parents=True, exist_ok=True)
    data = result.as_dict()
    data["log"] = source
    (out / "identification.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    (out / "plant.toml").write_text(plant_toml(result, like, gravity), encoding="utf-8")
    _figure(result, out / "identification.png")
    (out / "report.md").write_text(_markdown(result, source, like), encoding="utf-8")
    write_html(out / "report.md", "Identification")
    return ["identification.json", "plant.toml", "identification.png", "report.md",
            "report.html"]


def plant_toml(result: Identification, like: str, gravity: float | None) -> str:
    """The ``like`` preset with its plant replaced by the identified model.

    m and L are not separately identifiable: the file keeps the preset's L and
    gives ``m = mgL / (g L)``, so that the model's m g L and J are the identified
    ones. The friction is the file's ``[friction]`` (viscous on both sides, Coulomb on
    the motor's) and the torque offset a constant motor-side disturbance: the engines
    simulate both, the designs do not know them. The preset's perturbation and
    disturbances are dropped (the identified model is the rig); its uncertainty box is
    the fit's (:data:`BOX_FLOOR`, :data:`BOX_SIGMAS`; the friction's factors at least
    :data:`FRICTION_FLOOR`).
    """
    text, label = read_scenario_text(like)
    data: dict[str, Any] = parse_toml(text, label)
    v, s = result.values, result.std
    g = float(gravity if gravity is not None else data.get("plant", {}).get("g", 9.81))
    L = float(data.get("plant", {}).get("L", 1.0))
    data["name"] = f"{data.get('name', like)}-identified"
    data["description"] = f"The model identified from a log, on the task of {like}"
    data["plant"] = {"m": v["mgL"] / (g * L), "L": L, "I": v["I"], "J": v["J"], "K": v["K"],
                     "g": g}
    data.pop("perturbation", None)
    data["friction"] = {"b_link": max(v["b_link"], 0.0), "b_motor": max(v["b_motor"], 0.0),
                        "coulomb_motor": max(v["coulomb_motor"], 0.0), "width": FRICTION_WIDTH}
    data["disturbance"] = {"motor": [{"type": "constant", "value": v["tau_offset"]}]}

    def half_width(name: str, floor: float = BOX_FLOOR) -> float:
        relative = s[name] / abs(v[name]) if v[name] else math.inf
        return float(f"{min(max(floor, BOX_SIGMAS * relative), 0.99):.3g}")

    data["uncertainty"] = {
        "mode": "relative", "m": half_width("mgL"), "I": half_width("I"), "J": half_width("J"),
        "K": half_width("K"),
        "viscous_scale": max(half_width("b_link", FRICTION_FLOOR),
                             half_width("b_motor", FRICTION_FLOOR)),
        "coulomb_scale": half_width("coulomb_motor", FRICTION_FLOOR),
    }  # fmt: skip
    header = (
        f"# Identified by flexjoint identify from a log ({result.samples} samples), on the\n"
        f"# task of the preset {like}. m and L are not separately identifiable: L is the\n"
        f"# preset's, m = mgL / (g L), so m g L = {v['mgL']:.6g} N m and J are the\n"
        "# identified values. [friction] and the torque offset (a constant motor-side\n"
        "# disturbance) are simulated; the design does not know them.\n"
        f"# The uncertainty box: +-max({BOX_SIGMAS:g} std, {BOX_FLOOR:.0%}) of each estimate,\n"
        f"# the friction's factors +-max({BOX_SIGMAS:g} std, {FRICTION_FLOOR:.0%}).\n"
    )
    return header + tomli_w.dumps(data)


def _figure(result: Identification, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 6), sharex=True, constrained_layout=True)
    for col, (name, rec, rep) in enumerate((("q", result.q, result.q_replay),
                                            ("θ", result.theta, result.theta_replay))):
        axes[0, col].plot(result.t, rec, lw=1.0, label="recorded")
        axes[0, col].plot(result.t, rep, lw=0.8, ls="--", label="model, replayed")
        axes[0, col].set_title(f"{name}: recorded and replayed (restarted every 2 s)")
        axes[0, col].set_ylabel("rad")
        axes[0, col].legend(loc="upper right", fontsize=8)
        axes[1, col].plot(result.t, (rep - rec) * 1e3, lw=0.6, color="tab:red")
        axes[1, col].set_title(f"{name}: residual")
        axes[1, col].set_ylabel("mrad")
        axes[1, col].set_xlabel("time (s)")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(result: Identification, source: str, like: str) -> str:
    rows = "\n".join(
        f"| `{k}` | {result.values[k]:.6g} | {result.std[k]:.2g} | "
        f"{result.least_squares[k]:.6g} | {PARAMETER_UNITS[k]} |" for k in PARAMETERS
    )
    corr = np.asarray(result.correlation)
    head = "| | " + " | ".join(f"`{k}`" for k in PARAMETERS) + " |"
    rule = "|---" * (len(PARAMETERS) + 1) + "|"
    body = "\n".join(f"| `{k}` | " + " | ".join(f"{c:+.2f}" for c in corr[i]) + " |"
                     for i, k in enumerate(PARAMETERS))
    return f"""# Identification

Log `{source}`: {result.samples} samples used; regressor condition number
{result.condition_number:.3g}; RMS residual {result.rms['q'] * 1e3:.3g} mrad (q),
{result.rms['theta'] * 1e3:.3g} mrad (θ). `plant.toml` puts this model on the task
of `{like}`.

| parameter | value | std | linear fit | unit |
|---|---|---|---|---|
{rows}

![recorded and replayed angles](identification.png)

## Correlation of the estimates

{head}
{rule}
{body}
"""
