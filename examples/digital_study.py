"""What survives the step to a digital loop: sample rate, encoder, start, anti-windup.

Writes the tables of ``docs/digital.md`` (markdown, to stdout) and its figures
(``--out``, default ``results/digital``). About a minute on this 2-core machine.

    python examples/digital_study.py --out results/digital

Specifications (perturbed plant of each preset):
  position  2 % settling of the move to π/2 by 6 s;
  tracking  max |e| after 5 s ≤ 0.07 rad (continuous loop: 0.0656 rad).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import flexjoint
from flexjoint import AntiWindup, DigitalSettings, Discretization, SensorModel
from flexjoint.design import TrackerStart
from flexjoint.design.filters import LowPassFilter
from flexjoint.design.gains import FeedbackWeights
from flexjoint.model.plant import InitialState

SAMPLE_TIMES = (2e-2, 1.5e-2, 1e-2, 8e-3, 6e-3, 5e-3, 4e-3, 3e-3, 2e-3, 1.5e-3, 1e-3, 5e-4, 2.5e-4)
COUNTS = tuple(2**b for b in range(10, 21))
TRACKING_BOUND = 0.07


def meets_spec(scenario: flexjoint.Scenario, run: flexjoint.SimulationResult) -> bool:
    """The preset's specification (module docstring) on ``run``."""
    if not run.ok:
        return False
    metrics = run.metrics(after=scenario.metrics_after, band=scenario.settling_band)
    if scenario.name.startswith("paper-tracking"):
        return bool(metrics.max_error_after <= TRACKING_BOUND)
    return bool(metrics.settling_time <= 6.0)


def digital(scenario: flexjoint.Scenario, Ts: float, **options: object) -> flexjoint.Scenario:
    return dataclasses.replace(scenario, digital=DigitalSettings(Ts, **options))  # type: ignore[arg-type]


def sample_rate_table() -> str:
    lines = [
        "| preset | discretisation | largest Ts meeting spec | distance to continuous at 1 ms |",
        "|---|---|---|---|",
    ]
    for preset in ("paper-position", "paper-tracking"):
        scenario = flexjoint.load_scenario(preset)
        continuous = flexjoint.simulate(scenario)
        for method in Discretization:
            ok = []  # from the fastest rate down, up to the first failure
            for Ts in sorted(SAMPLE_TIMES):
                run = flexjoint.simulate(digital(scenario, Ts, discretization=method))
                if not meets_spec(scenario, run):
                    break
                ok.append(Ts)
            at_1ms = flexjoint.simulate(digital(scenario, 1e-3, discretization=method))
            every = round(1e-3 / scenario.output_step)
            gap = np.max(np.abs(at_1ms.q - continuous.q[::every])) if at_1ms.ok else None
            distance = f"{gap:.2e} rad" if gap is not None else "diverges"
            fastest = min(SAMPLE_TIMES) * 1e3
            best = (
                f"{max(ok) * 1e3:g} ms ({1 / max(ok):.0f} Hz)"
                if ok
                else f"none down to {fastest:g} ms"
            )
            if ok and max(ok) == max(SAMPLE_TIMES):
                best += ", the largest tried"
            lines.append(f"| {preset} | {method.value} | {best} | {distance} |")
    return "\n".join(lines)


def start_table() -> str:
    lines = [
        "| preset | tracker start | peak \\|τ\\| continuous | peak \\|τ\\| at 1 ms (tustin) |",
        "|---|---|---|---|",
    ]
    for preset in ("paper-position", "paper-tracking"):
        scenario = flexjoint.load_scenario(preset)
        for start in TrackerStart:
            variant = dataclasses.replace(
                scenario, controller=dataclasses.replace(scenario.controller, tracker_start=start)
            )
            peaks = [
                np.max(np.abs(run.tau)) if run.ok else float("nan")
                for run in (
                    flexjoint.simulate(variant),
                    flexjoint.simulate(
                        digital(variant, 1e-3, discretization=Discretization.TUSTIN)
                    ),
                )
            ]
            lines.append(f"| {preset} | {start.value} | {peaks[0]:.1f} N·m | {peaks[1]:.1f} N·m |")
    return "\n".join(lines)


def noise_table() -> str:
    scenario = flexjoint.load_scenario("paper-tracking")
    gammas = (500.0, 1000.0, 2000.0)
    header = " | ".join(f"γ = {g:g}: max\\|e\\| after 5 s, RMS τ" for g in gammas)
    lines = [f"| counts/rev | {header} |", "|---|" + "---|" * len(gammas)]
    for counts in (2**12, 2**14, 2**16, 2**18, 2**20):
        cells = []
        for gamma in gammas:
            variant = dataclasses.replace(
                scenario, controller=dataclasses.replace(scenario.controller, gamma=gamma)
            )
            run = flexjoint.simulate(
                dataclasses.replace(
                    digital(variant, 1e-3, discretization=Discretization.TUSTIN),
                    sensor=SensorModel(counts_per_revolution=counts),
                )
            )
            if run.ok:
                m = run.metrics()
                cells.append(f"{m.max_error_after:.3g} rad, {m.rms_torque:.1f} N·m")
            else:
                cells.append("diverges")
        lines.append(f"| 2^{int(np.log2(counts))} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def retuned(scenario: flexjoint.Scenario) -> flexjoint.Scenario:
    """The position design retuned for a 4096-count encoder (docs/digital.md).

    Its linearised sampled loop at 1 ms with the one-sample delay has spectral
    radius 1.0003 (a slow mode), so the build-time loop check refuses it; it is
    built anyway (``allow_uncertified``) to show what the nonlinear quantised
    loop does: docs/digital.md reports both.
    """
    c = scenario.controller
    assert isinstance(c, flexjoint.EIDSettings)
    return dataclasses.replace(
        scenario,
        allow_uncertified=True,
        controller=dataclasses.replace(
            c,
            gamma=90.0,
            observer=dataclasses.replace(c.observer, rho=3e5),
            feedback=FeedbackWeights(q2=600.0),
            lowpass=LowPassFilter(time_constant=0.05),
        ),
    )


def encoder_table() -> tuple[str, dict[str, list[float]]]:
    """Settling time against encoder resolution: Ts = 1 ms, one-sample delay, |τ| ≤ 50 N·m."""
    position = flexjoint.load_scenario("paper-position")
    designs = {
        "paper gains (50)": position,
        "retuned (γ 90, ρ 3e5, T 0.05, Q2 600)": retuned(position),
    }
    lines = ["| counts/rev | " + " | ".join(designs) + " |", "|---|" + "---|" * len(designs)]
    settling: dict[str, list[float]] = {name: [] for name in designs}
    for counts in COUNTS:
        cells = []
        for name, scenario in designs.items():
            run = flexjoint.simulate(
                dataclasses.replace(
                    digital(scenario, 1e-3, computation_delay=True),
                    torque_limit=50.0,
                    sensor=SensorModel(counts_per_revolution=counts),
                )
            )
            m = run.metrics()
            settling[name].append(m.settling_time if run.ok else np.inf)
            cells.append(
                f"{m.settling_time:.2f} s, e_ss {m.steady_state_error:.1e}"
                if run.ok
                else "diverges"
            )
        lines.append(f"| 2^{int(np.log2(counts))} | " + " | ".join(cells) + " |")
    return "\n".join(lines), settling


def anti_windup_figure(out: Path) -> str:
    """Sustained saturation (22 N·m < m̂ĝL̂) and a start from q = −1 rad under 30 N·m."""
    position = flexjoint.load_scenario("paper-position")
    cases = {
        "22 N·m, from 0 (cannot hold π/2)": dataclasses.replace(position, torque_limit=22.0),
        "30 N·m, from −1 rad": dataclasses.replace(
            position, torque_limit=30.0, initial_state=InitialState(q=-1.0, theta=-1.0)
        ),
    }
    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    lines = [
        "| case | rule | 2 % settling | overshoot | IAE | peak \\|δ̃\\| |",
        "|---|---|---|---|---|---|",
    ]
    for col, (label, scenario) in enumerate(cases.items()):
        for rule in AntiWindup:
            run = flexjoint.simulate(digital(scenario, 1e-3, anti_windup=rule))
            m = run.metrics()
            axes[0, col].plot(run.t, run.q, label=rule.value)
            axes[1, col].plot(run.t, run.delta_tilde, label=rule.value)
            lines.append(
                f"| {label} | {rule.value} | {m.settling_time:.2f} s | {m.overshoot:.1f} % | "
                f"{m.iae:.2f} | {np.max(np.abs(run.delta_tilde)):.0f} |"
            )
        axes[0, col].set_title(label)
        axes[0, col].set_ylabel("q, rad")
        axes[1, col].set_ylabel("δ̃, rad/s⁴")
        axes[1, col].set_xlabel("t, s")
        axes[1, col].set_yscale("symlog", linthresh=50.0)
        # 0 and the decades outside the linear band (|δ̃| < 50): ±10 inside it crowded 0
        axes[1, col].yaxis.set_major_locator(
            matplotlib.ticker.FixedLocator([-1e4, -1e3, -1e2, 0.0, 1e2, 1e3, 1e4])
        )
        axes[1, col].yaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    axes[0, 0].legend()
    fig.tight_layout()
    fig.savefig(out / "anti_windup.png", dpi=120)
    plt.close(fig)
    return "\n".join(lines)


def encoder_figure(out: Path, settling: dict[str, list[float]]) -> None:
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, values in settling.items():
        ax.semilogx(COUNTS, np.minimum(values, 20.0), "o-", base=2, label=name)
    ax.axhline(6.0, color="k", ls="--", lw=0.8, label="spec: 6 s")
    ax.set_xlabel("encoder counts per revolution")
    ax.set_ylabel("2 % settling time, s (20 = never)")
    ax.set_title("Position preset, Ts = 1 ms, one-sample delay, |τ| ≤ 50 N·m")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "encoder.png", dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/digital"))
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    print("## Sample rate\n\n" + sample_rate_table())
    print("\n## Tracker start\n\n" + start_table())
    print("\n## Encoder resolution and γ (tracking preset, Ts = 1 ms, tustin)\n\n" + noise_table())
    table, settling = encoder_table()
    print("\n## Encoder resolution (position preset)\n\n" + table)
    encoder_figure(out, settling)
    print("\n## Anti-windup\n\n" + anti_windup_figure(out))
    print(f"\nfigures: {out / 'encoder.png'}, {out / 'anti_windup.png'}")


if __name__ == "__main__":
    main()
