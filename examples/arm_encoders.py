"""A two-link arm on real encoders: the tracker (13) against Kalman derivatives.

Writes the table of ``docs/multilink.md`` (markdown, to stdout) and its figure
(``--out``, default ``results/arm-encoders``). About a minute on this 2-core
machine.

    python examples/arm_encoders.py --out results/arm-encoders

Every run is the ``two-link-4096`` preset (1 kHz, one-sample computation delay,
+10 % perturbed arm, the disturbances of (48)) with every link and motor angle
read by encoders of the given resolution, under its Kalman-derivative EID or
under ``two-link-tracking``'s tracker EID, both designed once and run unchanged
at every resolution.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import flexjoint
from flexjoint._io import parse_toml
from flexjoint.analysis.metrics import NOISE_WINDOW, torque_noise
from flexjoint.arm_scenario_toml import arm_scenario_from_mapping
from flexjoint.report.run import simulation_run
from flexjoint.scenario_files import read_scenario_text

COUNTS = tuple(2**b for b in range(10, 19))
AFTER = 5.0
"""s: the window of the metrics."""


def structures() -> dict[str, flexjoint.Scenario]:
    """The preset, and the same rig under two-link-tracking's tracker EID."""
    text, source = read_scenario_text("two-link-4096")
    data = parse_toml(text, source)
    kalman = arm_scenario_from_mapping(data, source)
    for key in ("derivatives", "kalman"):
        data["controller"].pop(key)
    data["controller"]["filter"]["time_constant"] = 0.02  # two-link-tracking's
    return {"Kalman derivatives": kalman, "tracker (13)": arm_scenario_from_mapping(data, source)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/arm-encoders"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows: dict[str, list[tuple[int, list[float], list[float]]]] = {}
    traces = {}
    for label, scenario in structures().items():
        rows[label] = []
        for counts in COUNTS:
            rig = dataclasses.replace(
                scenario, sensor=flexjoint.SensorModel(counts_per_revolution=counts)
            )
            run, _, summary = simulation_run(rig, 1e-3)
            joints = summary["joints"]
            assert isinstance(joints, list)
            errors = [j["metrics"]["max_error_after"] for j in joints]
            noise = [torque_noise(run.t, run.tau[:, i], AFTER) for i in range(run.tau.shape[1])]
            rows[label].append((counts, errors, noise))
            if counts == 4096:
                traces[label] = run
    print("| structure | counts | max \\|e\\| after 5 s, joint 1 / 2 (rad) | "
          "torque noise, joint 1 / 2 (N·m) |")
    print("|---|---|---|---|")
    for label, entries in rows.items():
        for counts, errors, noise in entries:
            print(f"| {label} | {counts} | {errors[0]:.4f} / {errors[1]:.4f} | "
                  f"{noise[0]:.3g} / {noise[1]:.3g} |")

    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.2))
    for (label, entries), color in zip(rows.items(), ("tab:blue", "tab:red"), strict=True):
        counts = [c for c, _, _ in entries]
        for joint, style in ((0, "o-"), (1, "s--")):
            left.plot(counts, [n[joint] for _, _, n in entries], style, color=color,
                      label=f"{label}, joint {joint + 1}")
    left.set_xscale("log", base=2)
    left.set_yscale("log")
    left.set_xlabel("encoder counts per revolution")
    left.set_ylabel(f"torque noise (RMS about a {NOISE_WINDOW * 1e3:g} ms mean), N·m")
    left.set_title("torque noise after 5 s, 1 kHz with delay")
    left.grid(True, which="both", alpha=0.3)
    left.legend(fontsize=8)
    for label, color, width, layer in (("tracker (13)", "tab:red", 0.6, 1),
                                       ("Kalman derivatives", "tab:blue", 1.6, 2)):
        run = traces[label]
        window = (run.t >= 5.0) & (run.t <= 6.0)
        right.plot(run.t[window], run.tau[window, 0], color=color, lw=width, zorder=layer,
                   label=label)
    right.set_yscale("symlog", linthresh=30.0)
    ticks = [-3000, -300, -30, 0, 30, 300, 3000]
    right.set_yticks(ticks, [str(t) for t in ticks])
    right.set_xlabel("time (s)")
    right.set_ylabel("joint 1 torque, N·m (linear within ±30)")
    right.set_title("4096 counts: joint 1 torque")
    right.grid(True, alpha=0.3)
    right.legend(fontsize=8)
    fig.suptitle("two-link-4096: the tracker differentiates quantised angles; the Kalman "
                 "filters do not")
    fig.tight_layout()
    fig.savefig(args.out / "encoders.png", dpi=120)
    print(f"\nwrote {args.out / 'encoders.png'}")


if __name__ == "__main__":
    main()
