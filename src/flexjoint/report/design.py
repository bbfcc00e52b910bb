"""``flexjoint analyze``: the figures and numbers of :mod:`design_analysis`, written to a folder."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from ..analysis.design_analysis import (
    FREQUENCIES,
    closed_loop_poles,
    disturbance_response,
    gf_response,
    sensitivity,
)
from ..design.certificate import sort_poles
from ..design.eid import EIDDesign
from ..design.observer_eid import ObserverEIDDesign
from ..errors import ScenarioError
from .html import write_html
from .loop_analysis import MARGIN_UNITS, margin_rows, write_margins, write_observer_analysis

if TYPE_CHECKING:
    from ..scenario import Scenario

RHO_SWEEP = np.logspace(3, 8, 26)
T_SWEEP = np.logspace(-3, -0.7, 24)


def _real(p: complex) -> float:
    return p.real


def write_analysis(scenario: Scenario, out: Path) -> dict[str, object]:
    """Write ``gf.png``, ``poles.png``, ``disturbance.png``, ``sensitivity.png``,
    ``margins.png`` and ``analysis.json`` for the EID design of ``scenario``; return the
    JSON data. A Kalman-estimator design gets :func:`write_observer_analysis`, an arm
    each joint's (:func:`~flexjoint.report.joint_analysis.write_arm_analysis`)."""
    if scenario.is_arm:
        from .joint_analysis import write_arm_analysis

        return write_arm_analysis(scenario, out)
    design = scenario.design
    if isinstance(design, ObserverEIDDesign):
        return write_observer_analysis(scenario, out)
    if not isinstance(design, EIDDesign):
        raise ScenarioError(
            f"scenario {scenario.name!r}: flexjoint analyze shows an EID design; its controller "
            f"is {scenario.controller.type!r}"
        )
    out.mkdir(parents=True, exist_ok=True)
    margins = write_margins(scenario, out)
    cert = design.certificate
    settings = design.settings

    gf = gf_response(design)
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    ax.loglog(FREQUENCIES, gf, label="|G(jω)F(jω)|")
    ax.axhline(1.0, color="k", ls="--", lw=0.8, label="1 (small-gain bound)")
    ax.plot([cert.gf_peak_frequency], [cert.gf_hinf], "ro")
    ax.annotate(
        f"‖GF‖∞ = {cert.gf_hinf:.4f}\nat {cert.gf_peak_frequency:.3g} rad/s",
        (cert.gf_peak_frequency, cert.gf_hinf), textcoords="offset points", xytext=(10, -30),
    )  # fmt: skip
    ax.set_xlabel("ω, rad/s")
    ax.set_ylabel("gain")
    ax.set_title(f"{scenario.name}: condition 2 after (46)")
    ax.legend(loc="lower left")
    fig.tight_layout()
    fig.savefig(out / "gf.png", dpi=120)

    loop = closed_loop_poles(design)
    fig = Figure(figsize=(11, 4))
    axes = fig.subplots(1, 2)
    for ax, poles, title in (
        (axes[0], cert.observer_poles, "A − K_l C (observer)"),
        (axes[1], cert.feedback_poles, "A + B K_f (feedback)"),
    ):
        ax.plot(poles.real, poles.imag, "x", ms=9, mew=2, label=title)
        ax.axvline(0.0, color="k", lw=0.5)
        ax.set_xlabel("Re, rad/s")
        ax.set_ylabel("Im, rad/s")
        ax.set_title(title)
        ax.set_xlim(min(poles.real.min(), -1.0) * 1.3, 0.5)
    axes[1].plot(loop.real, loop.imag, ".", color="C2", label="whole linear EID loop")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "poles.png", dpi=120)

    with_eid, without = disturbance_response(design)
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    ax.loglog(FREQUENCIES, with_eid, label="with the EID estimate")
    ax.loglog(FREQUENCIES, without, "--", label="observer + feedback only")
    ax.axvline(settings.disturbance_bandwidth, color="k", lw=0.5, ls=":", label="ω_r")
    ax.set_xlabel("ω, rad/s")
    ax.set_ylabel("|e1 / δ|, rad per rad/s⁴")
    ax.set_title("Disturbance at the input of (18) to the tracking error")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "disturbance.png", dpi=120)

    by_rho = sensitivity(design.nominal, settings, "rho", RHO_SWEEP)
    by_T = sensitivity(design.nominal, settings, "time_constant", T_SWEEP)
    fig = Figure(figsize=(11, 4))
    axes = fig.subplots(1, 2)
    for ax, sweep, label, current in (
        (axes[0], by_rho, "ρ", settings.observer.rho),
        (axes[1], by_T, "T, s", settings.lowpass.time_constant),
    ):
        ax.semilogx(sweep.values, sweep.gf_hinf, "o-", ms=3, label="‖GF‖∞")
        ax.axhline(1.0, color="k", ls="--", lw=0.8)
        ax.axvline(current, color="C3", lw=0.8, label="this design")
        ax.set_xlabel(label)
        ax.set_ylabel("‖GF‖∞")
        twin = ax.twinx()
        twin.semilogx(sweep.values, sweep.slowest_pole, "s-", ms=3, color="C2")
        twin.set_ylabel("slowest closed-loop pole, rad/s", color="C2")
        twin.ticklabel_format(axis="y", useOffset=False)
        finite = sweep.slowest_pole[np.isfinite(sweep.slowest_pole)]
        if finite.size and np.ptp(finite) <= 1e-6 * max(1.0, float(np.max(np.abs(finite)))):
            # constant to rounding: a flat line, not a jagged one with 16-digit ticks
            centre = float(np.mean(finite))
            half = 0.05 * max(abs(centre), 1e-3)
            twin.set_ylim(centre - half, centre + half)
            twin.yaxis.set_major_formatter("{x:.4g}")
        ax.legend(loc="upper center", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "sensitivity.png", dpi=120)

    data: dict[str, object] = {
        "scenario": scenario.name,
        "units": {
            "observer_poles": "rad/s", "feedback_poles": "rad/s", "closed_loop_poles": "rad/s",
            "gf_hinf": "1", "gf_peak_frequency": "rad/s",
            "disturbance_gain_at_1_rad_s": "rad per rad/s^4",
            "sensitivity.rho.values": "1", "sensitivity.time_constant.values": "s",
            "sensitivity.*.slowest_pole": "rad/s",
            **{f"input_margins.{k}": v for k, v in MARGIN_UNITS.items()},
        },
        **cert.as_dict(),
        "input_margins": margins.as_dict(),
        "closed_loop_poles": [[float(p.real), float(p.imag)] for p in sorted(loop, key=_real)],
        "disturbance_gain_at_1_rad_s": {
            "with_eid": float(np.interp(1.0, FREQUENCIES, with_eid)),
            "without": float(np.interp(1.0, FREQUENCIES, without)),
        },
        "sensitivity": {
            "rho": {"values": by_rho.values.tolist(), "gf_hinf": by_rho.gf_hinf.tolist(),
                    "slowest_pole": by_rho.slowest_pole.tolist()},
            "time_constant": {"values": by_T.values.tolist(), "gf_hinf": by_T.gf_hinf.tolist(),
                              "slowest_pole": by_T.slowest_pole.tolist()},
        },
    }  # fmt: skip
    (out / "analysis.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    text = _markdown(scenario.name, design, loop, data, margin_rows(margins))
    (out / "analysis.md").write_text(text, encoding="utf-8")
    write_html(out / "analysis.md")
    return data


def _poles(poles: np.ndarray) -> str:
    return ", ".join(
        f"{p.real:.4g}{p.imag:+.4g}i" if p.imag else f"{p.real:.4g}" for p in sort_poles(poles)
    )


def _markdown(
    name: str,
    design: EIDDesign,
    loop: np.ndarray,
    data: dict[str, object],
    margins: list[tuple[str, str, str]],
) -> str:
    """``analysis.md``: the design's numbers with units, and the five figures."""
    cert, settings = design.certificate, design.settings
    gains = data["disturbance_gain_at_1_rad_s"]
    assert isinstance(gains, dict)
    rows = [
        ("eig(A − K_l C), observer", "rad/s", _poles(cert.observer_poles)),
        ("eig(A + B K_f), feedback", "rad/s", _poles(cert.feedback_poles)),
        ("slowest pole of the whole linear EID loop", "rad/s", f"{max(loop.real):.4g}"),
        ("‖GF‖∞ (condition 2 after (46) asks < 1)", "1", f"{cert.gf_hinf:.5f}"),
        ("frequency of the ‖GF‖∞ peak", "rad/s", f"{cert.gf_peak_frequency:.4g}"),
        ("filter time constant T of (40)", "s", f"{settings.lowpass.time_constant:g}"),
        ("disturbance bandwidth ω_r", "rad/s", f"{settings.disturbance_bandwidth:g}"),
        ("observer weight ρ of (23)", "1", f"{settings.observer.rho:g}"),
        ("|e1/δ| at 1 rad/s with the EID estimate", "rad per rad/s⁴", f"{gains['with_eid']:.3g}"),
        ("|e1/δ| at 1 rad/s, observer + feedback only", "rad per rad/s⁴",
         f"{gains['without']:.3g}"),
        *margins,
        ("certified", "—", "yes" if cert.certified else "no"),
    ]  # fmt: skip
    lines = [
        f"# {name}: analysis of the EID design",
        "",
        "The linear EID loop of (18)-(40) on the nominal model; the sweeps change one "
        "setting at a time and keep the others.",
        "",
        "| quantity | unit | value |",
        "|---|---|---|",
        *(f"| {a.replace('|', chr(92) + '|')} | {b} | {c} |" for a, b, c in rows),
        "",
        "![|G(jω)F(jω)| and the small-gain bound](gf.png)",
        "",
        "![poles of the observer, the feedback and the whole loop](poles.png)",
        "",
        "![disturbance to tracking error, with and without the EID estimate](disturbance.png)",
        "",
        "![sensitivity of ‖GF‖∞ and of the slowest loop pole to ρ and T](sensitivity.png)",
        "",
        "![Bode figure of the loop broken at the plant input](margins.png)",
        "",
    ]
    return "\n".join(lines)
