"""What ``flexjoint excite`` writes: ``experiment.toml`` (a scenario ``flexjoint
simulate`` runs), ``reference.csv``, the PD as C (``pd/``), ``excite.json`` and
``experiment.png``."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from .._io import parse_toml
from ..analysis.excitation import Experiment
from ..reference import SetPoint
from ..scenario_files import read_scenario_text
from ..scenario_toml import DIGITAL


def write_experiment(experiment: Experiment, source: str, out: Path) -> list[str]:
    """Write the experiment of ``source`` (a preset or file) into ``out`` (created);
    return the names written."""
    from ..export.c_export import export_digital_controller

    out.mkdir(parents=True, exist_ok=True)
    text, label = read_scenario_text(source)
    data: dict[str, Any] = parse_toml(text, label)
    s, ref, pd = experiment.scenario, experiment.reference, experiment.pd
    data["name"], data["duration"] = s.name, s.duration
    data["description"] = f"Identification experiment on {data.get('name', source)}"
    data["reference"] = {"type": "multisine", "amplitude": ref.amplitude, "lowest": ref.lowest,
                         "highest": ref.highest, "tones": ref.tones, "offset": ref.offset,
                         "fade_in": ref.fade_in}
    own = data.get("controller", {})
    data["controller"] = {"type": "pd", "kp": pd.kp, "kd": pd.kd,
                          "derivative_time_constant": pd.derivative_time_constant,
                          **{k: v for k, v in own.items() if k in DIGITAL}}
    for key in ("metrics", "specification"):
        data.pop(key, None)
    header = ("# An identification experiment written by flexjoint excite: Tomei's motor PD\n"
              f"# (bandwidth {experiment.bandwidth:.3g} rad/s, phase margin "
              f"{experiment.margins.phase_margin:.1f} deg at the plant input) following a\n"
              "# multisine. `flexjoint simulate` runs it on this scenario's plant; on the rig,\n"
              "# feed reference.csv's rows to the exported PD's fj_step_reference.\n")
    (out / "experiment.toml").write_text(header + tomli_w.dumps(data), encoding="utf-8")
    times = np.arange(round(s.duration / _sample_time(experiment)) + 1) * _sample_time(experiment)
    signals = ref.evaluate(times)
    np.savetxt(out / "reference.csv", np.column_stack([times, signals.T]), delimiter=",",
               header="t,q_d,q_d_dot,q_d_ddot,q_d_d3,q_d_d4", comments="", fmt="%.10g")
    held = dataclasses.replace(s, reference=SetPoint(ref.offset))
    export_digital_controller(held, out / "pd", _sample_time(experiment))
    run = experiment.nominal_run
    summary = {
        "pd": {"kp": pd.kp, "kd": pd.kd, "derivative_time_constant": pd.derivative_time_constant,
               "bandwidth": experiment.bandwidth},
        "margins": {"phase_margin_deg": experiment.margins.phase_margin,
                    "gain_margin": experiment.margins.gain_margin,
                    "delay_margin_s": experiment.margins.delay_margin},
        "reference": data["reference"],
        "nominal_run": {"peak_torque": float(np.max(np.abs(run.tau))),
                        "q_range": [float(run.q.min()), float(run.q.max())]},
        "condition_number": experiment.condition_number,
    }
    (out / "excite.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    _figure(experiment, out / "experiment.png")
    return ["experiment.toml", "reference.csv", "pd/", "excite.json", "experiment.png"]


def _sample_time(experiment: Experiment) -> float:
    digital = experiment.scenario.digital
    return 1e-3 if digital is None else digital.sample_time


def _figure(experiment: Experiment, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = experiment.nominal_run
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 6), sharex=True,
                                      constrained_layout=True)
    top.plot(run.t, run.reference[0], lw=1.0, label="q_d (multisine)")
    top.plot(run.t, run.q, lw=0.8, label="q, nominal model")
    top.plot(run.t, run.theta, lw=0.8, label="θ, nominal model")
    top.set_ylabel("rad")
    top.set_title("identification experiment: the PD following the multisine")
    top.legend(loc="upper right", fontsize=8)
    bottom.plot(run.t, run.tau, lw=0.8, color="tab:red")
    bottom.set_ylabel("τ (N·m)")
    bottom.set_xlabel("time (s)")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
