"""What ``flexjoint design`` prints for an arm: each chain's certificate and gains, the
Kalman filters' poles, and the coupled-loop check."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..design.arm_eid import chain_plant
from ..design.certificate import StabilityCertificate, pole_pairs
from ..design.eid import EIDDesign
from ..design.kalman import ObserverModel
from ..design.observer_eid import ObserverCertificate, ObserverEIDDesign
from ..scenario import Scenario


def arm_design_summary(scenario: Scenario) -> dict[str, object]:
    """The JSON object of ``flexjoint design`` on an arm scenario.

    ``estimator`` and ``derivatives`` name the structure; ``joints[i]`` holds joint i's
    chain model (``J = M_ii(0)``, ``K``, ``I``, ``mgL``), its certificate (the
    single-link keys: (45)-(47) for the tracker chains, the loop check for the Kalman
    estimator), its gains, and with ``derivatives = "kalman"`` its Kalman filter's
    ``kalman_poles`` (1/s). ``coupled_check`` is the whole loop's verdict along the
    references (:mod:`flexjoint.control.arm_loop_check`); ``certified`` holds when every
    chain is certified and the coupled loop is not refused; ``refusal`` says why not.
    """
    design = scenario.arm_design
    joints: list[dict[str, object]] = []
    chains: tuple[EIDDesign | ObserverEIDDesign, ...] = design.chains
    certificates: tuple[StabilityCertificate | ObserverCertificate, ...] = design.certificates
    for i, (chain, certificate) in enumerate(zip(chains, certificates, strict=True)):
        p = chain_plant(scenario.arm, i)
        entry: dict[str, Any] = {
            "chain": {"J": p.J, "K": p.K, "I": p.I, "mgL": p.mgL},
            **certificate.as_dict(),
            "Kf": chain.Kf[0].tolist(),
        }
        if isinstance(chain, EIDDesign):
            entry["Kl"] = chain.Kl.tolist()
        if isinstance(chain, ObserverEIDDesign):
            entry["L"] = chain.L.tolist()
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


def arm_design_lines(summary: dict[str, Any]) -> list[str]:
    """The text form of :func:`arm_design_summary`."""
    lines = [
        f"scenario            {summary['scenario']}",
        f"estimator           {summary['estimator']}, derivatives {summary['derivatives']}",
    ]
    for i, joint in enumerate(summary["joints"]):
        c = joint["chain"]
        lines.append(f"joint {i + 1}             J = M_ii(0) {c['J']:.4g} kg·m², "
                     f"K {c['K']:.4g} N·m/rad, I {c['I']:.4g} kg·m², mgL {c['mgL']:.4g} N·m")
        slowest = max(p[0] for p in joint["feedback_poles"])
        if "gf_hinf" in joint:
            fastest = min(p[0] for p in joint["observer_poles"])
            lines.append(f"  ||GF||inf         {joint['gf_hinf']:.5f}; slowest feedback pole "
                         f"{slowest:.4g} 1/s; fastest observer pole {fastest:.4g} 1/s")
        else:
            lines.append(f"  loop margin       {joint['loop_margin']:.6g}; slowest feedback pole "
                         f"{slowest:.4g} 1/s")
        if "kalman_poles" in joint:
            real = [p[0] for p in joint["kalman_poles"]]
            lines.append(f"  Kalman poles      real parts from {max(real):.4g} (slowest) "
                         f"to {min(real):.4g} 1/s")
        verdict = "certified" if joint["certified"] else "NOT certified"
        lines.append(f"  chain             {verdict}")
    check = summary["coupled_check"]
    lines.append(
        f"coupled loop        largest real part {check['largest_real_part']:+.4g} 1/s at "
        f"t = {check['time']:g} s, unstable at {check['unstable_fraction']:.0%} of the points"
    )
    verdict = "certified" if summary["certified"] else f"REFUSED: {summary['refusal']}"
    lines.append(f"verdict             {verdict}")
    return lines
