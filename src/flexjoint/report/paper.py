"""The paper reproduction: design numbers beside the printed ones, metrics, figures."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..design.certificate import StabilityCertificate, sort_poles
from ..design.eid import EIDDesign
from ..scenario_files import load_link_scenario
from ..sim.dispatch import simulate
from ..sim.result import Status
from .html import write_html
from .run import scenario_metrics, write_run


@dataclass(frozen=True)
class PrintedDesign:
    """Design numbers as printed in the paper."""

    equation: str
    figure: str
    observer_poles: tuple[complex, ...]
    feedback_poles: tuple[complex, ...]
    gf_hinf: float
    claim: str
    metrics: dict[str, str]
    """Metrics the text states, by :class:`~flexjoint.analysis.metrics.Metrics` key."""


PAPER = {
    "paper-position": PrintedDesign(
        equation="(51)",
        figure="fig4",
        observer_poles=(-9.1324 + 0.4278j, -9.1324 - 0.4278j, -9.1849 + 2.8473j, -9.1849 - 2.8473j),
        feedback_poles=(-11.7790, -1.0688, -0.7171 + 0.6772j, -0.7171 - 0.6772j),
        gf_hinf=0.7708,
        claim="the link reaches the desired position in approximately 6 s",
        metrics={"settling_time": "≈ 6 (text, Fig. 4 (a))"},
    ),
    "paper-tracking": PrintedDesign(
        equation="(56)",
        figure="fig5",
        observer_poles=(-6.4602 + 0.4277j, -6.4602 - 0.4277j, -6.5322 + 2.8335j, -6.5322 - 2.8335j),
        feedback_poles=(-16.9964, -1.0321, -0.7126 + 0.6926j, -0.7126 - 0.6926j),
        gf_hinf=0.8729,
        claim="q follows the trajectory in approximately 5 s; the error converges "
        "to a small neighbourhood of zero",
        metrics={},
    ),
}
"""Numbers printed in Section IV, equations (51) and (56)."""


def pole_deviation(computed: np.ndarray, printed: tuple[complex, ...]) -> float:
    """Largest |computed − printed| after sorting both sets the same way."""
    a = sort_poles(np.asarray(computed))
    b = sort_poles(np.asarray(printed, dtype=complex))
    return float(np.max(np.abs(a - b)))


def compare_design(certificate: StabilityCertificate, printed: PrintedDesign) -> dict[str, float]:
    """Deviations of the computed design from the printed one."""
    return {
        "observer_poles_max_deviation": pole_deviation(
            certificate.observer_poles, printed.observer_poles
        ),
        "feedback_poles_max_deviation": pole_deviation(
            certificate.feedback_poles, printed.feedback_poles
        ),
        "gf_hinf_deviation": abs(certificate.gf_hinf - printed.gf_hinf),
    }


def reproduce(out_dir: str | Path) -> dict[str, dict]:
    """Run both paper presets; write figures, series and ``report.md``/``report.json``.

    Returns
    -------
    dict
        Per preset: certificate, deviations from the printed numbers, metrics.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report: dict[str, dict] = {}
    rows: dict[str, list[tuple[str, str, str, str]]] = {}
    for name, printed in PAPER.items():
        scenario = load_link_scenario(name, "the paper reproduction")
        design = scenario.design
        assert isinstance(design, EIDDesign), "the paper presets use the tracker"
        certificate = design.certificate
        result = simulate(scenario)
        metrics = scenario_metrics(scenario, result)
        run = write_run(scenario, result, out / name, printed.figure, metrics)
        rows[name] = [
            (label, unit, value, printed.metrics.get(key, "—"))
            for key, label, unit, value in metrics.table_rows()
        ] if result.status is Status.OK else []  # fmt: skip
        report[name] = {
            "certificate": certificate.as_dict(),
            "printed": {
                "equation": printed.equation,
                "observer_poles": [[p.real, p.imag] for p in printed.observer_poles],
                "feedback_poles": [[p.real, p.imag] for p in printed.feedback_poles],
                "gf_hinf": printed.gf_hinf,
                "claim": printed.claim,
            },
            "deviation": compare_design(certificate, printed),
            **run,
        }
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    (out / "report.md").write_text(_markdown(report, rows), encoding="utf-8")
    write_html(out / "report.md")
    return report


def _fmt_poles(poles: list[list[float]]) -> str:
    """Poles in the order of :func:`sort_poles`, so computed and printed rows line up."""
    ordered = sort_poles(np.array([complex(re, im) for re, im in poles]))
    return ", ".join(f"{p.real:.4f}{p.imag:+.4f}i" if p.imag else f"{p.real:.4f}" for p in ordered)


def _markdown(report: dict[str, dict], rows: dict[str, list[tuple[str, str, str, str]]]) -> str:
    lines = [
        "# flexjoint: reproduction of the paper's simulations",
        "",
        "Computed by flexjoint beside the numbers printed in Section IV of the paper "
        "(poles of (51) and (56), ‖GF‖∞ of condition 2) after (46)).",
        "",
    ]
    for name, entry in report.items():
        cert, printed, dev = entry["certificate"], entry["printed"], entry["deviation"]
        worst = max(dev["observer_poles_max_deviation"], dev["feedback_poles_max_deviation"])
        lines += [
            f"## {name} (design {printed['equation']})",
            "",
            "| quantity | unit | computed | printed |",
            "|---|---|---|---|",
            f"| eig(A − K_l C), observer | rad/s | {_fmt_poles(cert['observer_poles'])} "
            f"| {_fmt_poles(printed['observer_poles'])} |",
            f"| eig(A + B K_f), feedback | rad/s | {_fmt_poles(cert['feedback_poles'])} "
            f"| {_fmt_poles(printed['feedback_poles'])} |",
            f"| ‖GF‖∞ | 1 | {cert['gf_hinf']:.5f} | {printed['gf_hinf']} |",
            f"| frequency of the ‖GF‖∞ peak | rad/s | {cert['gf_peak_frequency']:.3f} | — |",
            f"| certified (conditions 1) and 2)) | — | {_yes(cert['certified'])} | yes |",
            "",
            f"Largest pole deviation: {worst:.1e} rad/s; "
            f"‖GF‖∞ deviation: {dev['gf_hinf_deviation']:.1e}.",
            "",
            f"Paper: {printed['claim']}. Simulation on the perturbed plant "
            f"({entry['status']}{'' if entry['status'] == 'ok' else ': ' + entry['message']}):",
            "",
        ]
        if rows[name]:
            lines += ["| metric | unit | computed | paper |", "|---|---|---|---|"]
            lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows[name]]
        lines += ["", f"![{name}]({name}/{PAPER[name].figure}.png)", ""]
    return "\n".join(lines)


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"
