"""``flexjoint analyze`` of the loop at the plant input: its Bode figure and margins, and
the whole analysis of a Kalman-estimator design (poles, sampled loop, noise, margins)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import control
import numpy as np
from matplotlib.figure import Figure

from ..analysis.margins import InputMargins, margins_of, scenario_loop
from ..design.observer_eid import ObserverCertificate
from .html import write_html

if TYPE_CHECKING:
    from ..scenario import Scenario

BODE_FREQUENCIES = np.logspace(-2, 3, 600)
"""rad/s: the Bode figure's grid (the margins come from python-control, not from it)."""

MARGIN_UNITS = {
    "gain_margin": "1", "phase_margin": "deg", "delay_margin": "s",
    "gain_crossover": "rad/s", "phase_crossover": "rad/s", "angle": "rad",
}  # fmt: skip


def write_margins(scenario: Scenario, out: Path) -> InputMargins:
    """``margins.png``: the Bode figure of ``L(s)`` at the plant input with its margins."""
    loop, angle = scenario_loop(scenario)
    margins = margins_of(loop, angle)
    bode_figure(scenario.name, [("loop broken at τ", loop, margins)]).savefig(
        out / "margins.png", dpi=120
    )
    return margins


def bode_figure(name: str, loops: list[tuple[str, control.StateSpace, InputMargins]]) -> Figure:
    """Magnitude over phase of each loop (one column a loop), its margins in the title."""
    fig = Figure(figsize=(8 * len(loops) ** 0.5 + 1, 6), layout="constrained")
    axes = fig.subplots(2, len(loops), sharex=True, squeeze=False)
    for (title, loop, margins), top, bottom in zip(loops, axes[0], axes[1], strict=True):
        values = np.squeeze(control.frequency_response(loop, BODE_FREQUENCIES).complex)
        phase = np.degrees(np.unwrap(np.angle(values)))
        phase -= 360.0 * np.ceil(phase[0] / 360.0)  # start in (−360°, 0°]
        top.loglog(BODE_FREQUENCIES, np.abs(values))
        top.axhline(1.0, color="k", lw=0.6, ls="--")
        top.set_ylabel("|L(jω)|")
        gm = margins.gain_margin
        gain = f"{20 * math.log10(gm):.1f} dB" if 0 < gm < math.inf else "none"
        top.set_title(
            f"{name}: {title}, at q = {margins.angle:.4g} rad\n"
            f"phase margin {margins.phase_margin:.1f}° at {margins.gain_crossover:.3g} rad/s, "
            f"delay margin {margins.delay_margin * 1e3:.3g} ms, gain margin {gain}",
            fontsize=9,
        )
        bottom.semilogx(BODE_FREQUENCIES, phase)
        for level in range(-180 - 360 * 4, 180 + 360 * 4, 360):  # −180° (mod 360) in view
            if phase.min() - 10 <= level <= phase.max() + 10:
                bottom.axhline(level, color="k", lw=0.6, ls="--")
        for ax in (top, bottom):
            ax.axvline(margins.gain_crossover, color="C3", lw=0.8, ls=":")
            ax.grid(True, which="both", alpha=0.3)
        bottom.set_ylabel("phase, deg")
        bottom.set_xlabel("ω, rad/s")
    return fig


def margin_rows(margins: InputMargins) -> list[tuple[str, str, str]]:
    """``(quantity, unit, value)`` rows of the margins for a report."""
    gm = margins.gain_margin
    limit = "a lower limit: the plant is not open-loop stable" if gm < 1 else "an upper limit"
    return [
        ("phase margin at the plant input", "deg", f"{margins.phase_margin:.4g}"),
        ("gain crossover", "rad/s", f"{margins.gain_crossover:.4g}"),
        ("delay margin (phase margin / crossover)", "s", f"{margins.delay_margin:.4g}"),
        (f"gain margin ({limit})", "dB", f"{20 * math.log10(gm):.4g}" if gm > 0 else "—"),
    ]


def write_observer_analysis(scenario: Scenario, out: Path) -> dict[str, object]:
    """``analysis.json``, ``analysis.md``, ``report.html``, ``poles.png`` and
    ``margins.png`` of a Kalman-estimator design: its estimator and feedback poles,
    the linearised sampled loop's spectral radius along the reference, the torque
    noise per encoder LSB and the margins at the plant input."""
    out.mkdir(parents=True, exist_ok=True)
    cert = scenario.certificate
    assert isinstance(cert, ObserverCertificate)  # the caller's dispatch
    margins = write_margins(scenario, out)
    fig = Figure(figsize=(11, 4))
    axes = fig.subplots(1, 2)
    for ax, poles, title in (
        (axes[0], cert.estimator_poles, "Kalman estimator"),
        (axes[1], cert.feedback_poles, "A_ζ + B_ζ K_f (feedback)"),
    ):
        ax.plot(poles.real, poles.imag, "x", ms=9, mew=2)
        ax.axvline(0.0, color="k", lw=0.5)
        ax.set_xlabel("Re, rad/s")
        ax.set_ylabel("Im, rad/s")
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out / "poles.png", dpi=120)
    counts = scenario.sensor.counts_per_revolution
    noise = None if counts is None else cert.noise_gain * 2 * math.pi / counts
    data: dict[str, object] = {
        "scenario": scenario.name,
        "estimator": "observer",
        **cert.as_dict(),
        "noise_rms_torque": noise,
        "input_margins": margins.as_dict(),
        "units": {
            "estimator_poles": "rad/s", "feedback_poles": "rad/s", "loop_margin": "1",
            "noise_gain": "N·m per rad of encoder LSB", "noise_rms_torque": "N·m",
            **{f"input_margins.{k}": v for k, v in MARGIN_UNITS.items()},
        },
    }  # fmt: skip
    what = "spectral radius" if cert.sampled else "largest real part, 1/s"
    rows = [
        (f"linearised loop along the reference: {what}", "1", f"{cert.loop_margin:.6f}"),
        ("worst at q", "rad", f"{cert.worst_angle:.4f}"),
        ("torque noise per encoder LSB", "N·m RMS per rad of LSB", f"{cert.noise_gain:.4g}"),
        ("torque noise at this encoder", "N·m RMS", "—" if noise is None else f"{noise:.4g}"),
        *margin_rows(margins),
        ("certified", "—", "yes" if cert.certified else "no"),
    ]
    write_analysis_files(
        out, data, f"{scenario.name}: analysis of the Kalman-estimator EID design",
        "The estimator and feedback of the design, the sampled loop linearised along the "
        "reference, and the continuous loop broken at the plant input (linearised at rest "
        f"at q = {margins.angle:.4g} rad on the nominal plant).",
        rows, "poles of the estimator and the feedback",
        "Bode figure of the loop broken at the plant input",
    )  # fmt: skip
    return data


def write_analysis_files(
    out: Path, data: dict[str, object], title: str, intro: str,
    rows: list[tuple[str, str, str]], poles: str, margins: str,
) -> None:
    """``analysis.json`` of ``data``; ``analysis.md`` and ``report.html`` of the table
    ``rows`` (quantity, unit, value) with ``poles.png`` and ``margins.png`` (their alt
    texts ``poles`` and ``margins``)."""
    (out / "analysis.json").write_text(json.dumps(data, indent=2, default=_json) + "\n",
                                       encoding="utf-8")  # fmt: skip
    lines = [
        f"# {title}", "", intro, "",
        "| quantity | unit | value |",
        "|---|---|---|",
        *(f"| {a} | {b} | {c} |" for a, b, c in rows),
        "", f"![{poles}](poles.png)", "", f"![{margins}](margins.png)", "",
    ]  # fmt: skip
    (out / "analysis.md").write_text("\n".join(lines), encoding="utf-8")
    write_html(out / "analysis.md")


def _json(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON: {type(value).__name__}")
