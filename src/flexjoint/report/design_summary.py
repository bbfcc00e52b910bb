"""What ``flexjoint design`` prints for any scenario: each chain's certificate and gains
(a single link is one chain), and for an arm each joint's chain model, its Kalman
filter and the coupled-loop check.

One chain's entry (:func:`chain_entry`) is the same for a link and for an arm's joint:
the certificate's keys ((45)-(47) for the tracker, the loop check for the Kalman
estimator) and the gains.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..design.certificate import StabilityCertificate, pole_pairs
from ..design.eid import EIDDesign
from ..design.kalman import ObserverModel
from ..design.observer_eid import ObserverCertificate, ObserverEIDDesign
from ..model.sensors import SensorModel
from ..scenario import Scenario


def chain_entry(
    design: EIDDesign | ObserverEIDDesign,
    certificate: StabilityCertificate | ObserverCertificate,
    sensor: SensorModel,
) -> dict[str, Any]:
    """One chain's certificate and gains.

    ``estimator`` says which structure: ``"tracker"`` (the paper's (13) and (19)-(47):
    ``observer_poles``, ``gf_hinf``, ``Kl``, ``Kf``, ``gamma``) or ``"observer"`` (the
    Kalman estimator: ``estimator_poles``, ``loop_margin``, ``noise_gain`` in N·m per
    rad of encoder LSB, ``noise_rms_torque`` at ``sensor``'s encoder, ``L``, ``Kf``,
    ``k_state``).
    """
    out: dict[str, Any] = {**certificate.as_dict(), "Kf": design.Kf[0].tolist()}
    if isinstance(design, ObserverEIDDesign):
        out["estimator"] = "observer"
        out["L"] = design.L.tolist()
        out["k_state"] = design.k_state.tolist()
        out["linearization_angle"] = design.linearization_angle
        out["noise_sample_time"] = design.noise_sample_time
        counts = sensor.counts_per_revolution
        lsb = None if counts is None else 2.0 * math.pi / counts
        out["noise_rms_torque"] = None if lsb is None else out["noise_gain"] * lsb
        return out
    out["estimator"] = "tracker"
    out["Kl"] = design.Kl.tolist()
    out["gamma"] = design.settings.gamma
    return out


def design_summary(scenario: Scenario) -> dict[str, object]:
    """The JSON object of ``flexjoint design``.

    A single link: :func:`chain_entry` of its design with ``scenario``, ``certified``
    and ``robust_margin`` (the Kalman estimator's linearised loop over the box, or
    ``None`` with ``robust_margin_reason``). An arm: ``estimator`` and ``derivatives``,
    ``joints[i]`` joint i's chain model (``J = M_ii(0)``, ``K``, ``I``, ``mgL``), its
    :func:`chain_entry` and with ``derivatives = "kalman"`` its Kalman filter's
    ``kalman_poles`` (1/s) and gain ``L``; ``coupled_check`` the whole loop's verdict
    along the references (:mod:`flexjoint.control.arm_loop_check`); ``certified`` when
    every chain is certified and the coupled loop is not refused; ``refusal`` why not.
    """
    if scenario.is_arm:
        return _arm_summary(scenario)
    out: dict[str, object] = {
        "scenario": scenario.name,
        **chain_entry(scenario.design, scenario.certificate, scenario.sensor),
    }
    if out["estimator"] == "observer":
        out["robust_margin"] = _robust_margin(scenario)
        return out
    out["robust_margin"] = None
    out["robust_margin_reason"] = (
        "robust_margin is the linearised loop of a Kalman-estimator design ([controller] "
        "estimator = \"observer\") over the box; the tracker design's certificate is "
        "(45)-(47) on the error system, where a box plant's mismatch is part of delta "
        "(flexjoint montecarlo measures that box)"
    )
    return out


def _robust_margin(scenario: Scenario) -> dict[str, object] | None:
    """The design's :class:`~flexjoint.design.robust_margin.RobustMargin` over the
    scenario's box (``None`` without one, or a box of disturbances only)."""
    from ..design.robust_margin import robust_margin

    box = scenario.uncertainty_set
    design = scenario.design
    if box is None or not any(getattr(box, k) is not None for k in ("m", "L", "I", "J", "K")):
        return None
    assert isinstance(design, ObserverEIDDesign)
    return robust_margin(design, scenario.loop_check, box).as_dict()


def _arm_summary(scenario: Scenario) -> dict[str, object]:
    from ..design.arm_eid import chain_plant  # compiled dynamics: only for an arm

    design = scenario.arm_design
    joints: list[dict[str, object]] = []
    chains: tuple[EIDDesign | ObserverEIDDesign, ...] = design.chains
    certificates: tuple[StabilityCertificate | ObserverCertificate, ...] = design.certificates
    for i, (chain, certificate) in enumerate(zip(chains, certificates, strict=True)):
        p = chain_plant(scenario.arm, i)
        entry: dict[str, Any] = {
            "chain": {"J": p.J, "K": p.K, "I": p.I, "mgL": p.mgL},
            **chain_entry(chain, certificate, scenario.sensor),
        }
        if design.kalman_gains:
            model = ObserverModel.from_nominal(p)
            gain = design.kalman_gains[i]
            poles = np.asarray(np.linalg.eigvals(model.A - gain @ model.C), dtype=complex)
            entry["kalman_poles"] = pole_pairs(poles)
            entry["L"] = gain.tolist()
        joints.append(entry)
    verdict = scenario.coupled_check
    return {
        "scenario": scenario.name,
        "estimator": design.estimator,
        "derivatives": design.derivatives,
        "joints": joints,
        "coupled_check": {
            "largest_real_part": verdict.largest_real_part,
            "time": verdict.time,
            "unstable_fraction": verdict.unstable_fraction,
            "refused": verdict.unworkable,
        },
        "certified": scenario.refusal is None,
        "refusal": scenario.refusal,
    }


def design_lines(summary: dict[str, Any]) -> list[str]:
    """The text form of :func:`design_summary`: a link's chain, or each joint's chain
    (indented under its model) and the coupled loop's verdict."""
    lines = [f"scenario            {summary['scenario']}"]
    if "joints" not in summary:
        lines.append(f"estimator           {summary['estimator']}")
        return lines + chain_lines(summary, "") + _robust_lines(summary)
    lines.append(f"estimator           {summary['estimator']}, derivatives "
                 f"{summary['derivatives']}")
    for i, joint in enumerate(summary["joints"]):
        c = joint["chain"]
        lines.append(f"joint {i + 1}             J = M_ii(0) {c['J']:.4g} kg·m², "
                     f"K {c['K']:.4g} N·m/rad, I {c['I']:.4g} kg·m², mgL {c['mgL']:.4g} N·m")
        lines += chain_lines(joint, "  ")
        if "kalman_poles" in joint:
            real = [p[0] for p in joint["kalman_poles"]]
            lines.append(f"  Kalman poles      real parts from {max(real):.4g} (slowest) "
                         f"to {min(real):.4g} 1/s")
    check = summary["coupled_check"]
    lines.append(
        f"coupled loop        largest real part {check['largest_real_part']:+.4g} 1/s at "
        f"t = {check['time']:g} s, unstable at {check['unstable_fraction']:.0%} of the points"
    )
    verdict = "certified" if summary["certified"] else f"REFUSED: {summary['refusal']}"
    lines.append(f"verdict             {verdict}")
    return lines


def chain_lines(entry: dict[str, Any], indent: str) -> list[str]:
    """One chain's poles, certificate numbers and verdict (:func:`chain_entry`), each
    line prefixed by ``indent`` within the 20-column label field."""
    def row(label: str, text: str) -> str:
        return f"{indent}{label:{19 - len(indent)}s} {text}"

    def poles(key: str) -> str:
        return row(key, ", ".join(f"{re:.4f}{im:+.4f}j" for re, im in entry[key]) + " rad/s")

    verdict = "certified" if entry["certified"] else "NOT certified"
    if entry["estimator"] == "observer":
        what = "spectral radius" if entry["loop_sampled"] else "largest real part (1/s)"
        out = [poles("estimator_poles"), poles("feedback_poles"),
               row("linearised loop", f"{what} {entry['loop_margin']:.6f} "
                                      f"(worst at q = {entry['loop_worst_angle']:.4f} rad)"),
               row("noise gain", f"{entry['noise_gain']:.4g} N·m RMS per rad of encoder LSB")]
        if entry["noise_rms_torque"] is not None:
            out.append(row("noise torque", f"{entry['noise_rms_torque']:.4g} N·m RMS at this "
                                           "encoder"))
        out.append(row("verdict", f"{verdict} (estimator, feedback and sampled loop stable)"))
        return out
    return [
        poles("observer_poles"), poles("feedback_poles"),
        row("||GF||inf", f"{entry['gf_hinf']:.5f} at {entry['gf_peak_frequency']:.4f} rad/s"),
        row("filter ω_F/ω_r", f"{entry['filter_bandwidth_ratio']:.2f} (cut-off of F(s) over "
                              "the disturbance bandwidth; (34) asks 5 to 10)"),
        row("verdict", f"{verdict} (conditions 1 and 2 after (46))"),
    ]  # fmt: skip


def _robust_lines(summary: dict[str, Any]) -> list[str]:
    margin = summary.get("robust_margin")
    if not isinstance(margin, dict):
        return []

    def where(plant: dict[str, float], angle: float) -> str:
        return ", ".join(f"{k} = {v:.4g}" for k, v in plant.items()) + f"; q = {angle:.4g} rad"

    return [
        f"robust margin       {margin['measure']} {margin['corners']:.6f} over the box's "
        f"corners (worst {where(margin['corner'], margin['corner_angle'])})",
        f"                    {margin['worst']:.6f} the worst found in "
        f"{margin['evaluated']} plants ({where(margin['worst_plant'], margin['worst_angle'])})",
    ]
