"""Stability certificate of the EID design: conditions 1) and 2) after (46)."""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import slycot
from numpy.typing import NDArray

from .._html import html_table, poles_text, verdict
from ..errors import DesignError
from .error_system import ErrorSystem
from .filters import LowPassFilter


@dataclass(frozen=True, eq=False)
class StabilityCertificate:
    """The numbers that decide whether the EID loop is stable.

    Attributes
    ----------
    observer_poles : ndarray of complex
        eig(A − K_l C), 1/s (condition 1).
    feedback_poles : ndarray of complex
        eig(A + B K_f), 1/s (condition 1).
    gf_hinf : float
        ``‖G F‖∞`` of (45)-(46), computed by SLICOT AB13DD (condition 2: < 1).
    gf_peak_frequency : float
        Angular frequency where ``|G(jω)F(jω)|`` peaks, rad/s.
    filter_cutoff : float
        ``1/T``, rad/s.
    disturbance_bandwidth : float
        ω_r of (34), rad/s.
    """

    observer_poles: NDArray[np.complex128]
    feedback_poles: NDArray[np.complex128]
    gf_hinf: float
    gf_peak_frequency: float
    filter_cutoff: float
    disturbance_bandwidth: float

    @property
    def observer_stable(self) -> bool:
        """Condition 1, first half: A − K_l C is Hurwitz."""
        return bool(np.all(self.observer_poles.real < 0.0))

    @property
    def feedback_stable(self) -> bool:
        """Condition 1, second half: A + B K_f is Hurwitz."""
        return bool(np.all(self.feedback_poles.real < 0.0))

    @property
    def small_gain(self) -> bool:
        """Condition 2: ``‖G F‖∞ < 1``."""
        return self.gf_hinf < 1.0

    @property
    def certified(self) -> bool:
        """Conditions 1) and 2) both hold."""
        return self.observer_stable and self.feedback_stable and self.small_gain

    @property
    def filter_bandwidth_ratio(self) -> float:
        """Cut-off over ω_r; (34) asks for 5 to 10."""
        return self.filter_cutoff / self.disturbance_bandwidth

    def failures(self) -> list[str]:
        """Human-readable list of the conditions that fail (empty if certified)."""
        out = []
        if not self.observer_stable:
            out.append("condition 1: A - Kl C is not Hurwitz")
        if not self.feedback_stable:
            out.append("condition 1: A + B Kf is not Hurwitz")
        if not self.small_gain:
            out.append(f"condition 2: ||GF||inf = {self.gf_hinf:.4f} is not < 1")
        return out

    def _repr_html_(self) -> str:
        """The certificate as a table, for notebooks."""
        rows = [
            ("observer poles eig(A − K_l C)", poles_text(self.observer_poles)),
            ("feedback poles eig(A + B K_f)", poles_text(self.feedback_poles)),
            ("condition 1: both Hurwitz", "yes" if self.observer_stable and self.feedback_stable
             else "no"),
            ("‖GF‖∞ (condition 2: < 1)",
             f"{self.gf_hinf:.5f} at {self.gf_peak_frequency:.4g} rad/s"),
            ("filter ω_F/ω_r ((34) asks 5 to 10)", f"{self.filter_bandwidth_ratio:.3g}"),
            ("verdict", verdict(self.certified)),
        ]  # fmt: skip
        return html_table("EID stability certificate, (45)-(47)", rows)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready mapping; poles as ``[re, im]`` pairs sorted by real part."""
        return {
            "observer_poles": pole_pairs(self.observer_poles),
            "feedback_poles": pole_pairs(self.feedback_poles),
            "gf_hinf": self.gf_hinf,
            "gf_peak_frequency": self.gf_peak_frequency,
            "observer_stable": self.observer_stable,
            "feedback_stable": self.feedback_stable,
            "small_gain": self.small_gain,
            "certified": self.certified,
            "filter_cutoff": self.filter_cutoff,
            "disturbance_bandwidth": self.disturbance_bandwidth,
            "filter_bandwidth_ratio": self.filter_bandwidth_ratio,
        }


def pole_pairs(poles: NDArray[np.complex128]) -> list[list[float]]:
    """``[re, im]`` pairs sorted by real part, for JSON."""
    return [[float(p.real), float(p.imag)] for p in sort_poles(poles)]


def sort_poles(poles: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Poles sorted by real part (most negative first), then imaginary part."""
    poles = np.asarray(poles, dtype=complex)
    return poles[np.lexsort((poles.imag, poles.real))]


def gf_system(
    system: ErrorSystem, Kl: NDArray[np.float64], lowpass: LowPassFilter
) -> tuple[NDArray[np.float64], ...]:
    """State-space ``(A, B, C, D)`` of ``G(s)F(s)`` from (45)-(46).

    ``G(s) = B⁺(sI − A)[sI − (A − K_l C)]⁻¹ B``; with
    ``sI − A = [sI − (A − K_l C)] − K_l C`` this is
    ``G(s) = B⁺B − B⁺K_l C [sI − (A − K_l C)]⁻¹ B``, realised exactly.
    """
    Bp = system.B_pinv
    G = control.ss(system.A - Kl @ system.C, system.B, -Bp @ Kl @ system.C, Bp @ system.B)
    num, den = lowpass.transfer_function()
    GF = control.series(control.tf2ss(control.tf(num, den)), G)
    return (np.asarray(GF.A), np.asarray(GF.B), np.asarray(GF.C), np.asarray(GF.D))


def hinf_norm(
    A: NDArray[np.float64], B: NDArray[np.float64], C: NDArray[np.float64], D: NDArray[np.float64]
) -> tuple[float, float]:
    """H∞ norm and peak angular frequency (rad/s) of a stable continuous system.

    Uses SLICOT AB13DD (Bruinsma–Steinbuch, a certified Hamiltonian method)
    through slycot, with tolerance 1e-10.
    """

    if not np.all(np.linalg.eigvals(A).real < 0.0):
        return float("inf"), float("nan")
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    try:
        gpeak, fpeak = slycot.ab13dd("C", "I", "N", "D", n, m, p, A, np.eye(n), B, C, D, tol=1e-10)
    except Exception as exc:  # slycot raises its own error types
        raise DesignError(f"H-infinity norm of GF could not be computed: {exc}") from exc
    return float(gpeak), float(fpeak)


def certify(
    system: ErrorSystem,
    Kl: NDArray[np.float64],
    Kf: NDArray[np.float64],
    lowpass: LowPassFilter,
    disturbance_bandwidth: float,
) -> StabilityCertificate:
    """Evaluate conditions 1) and 2) of the design."""
    observer_poles = np.asarray(np.linalg.eigvals(system.A - Kl @ system.C), dtype=complex)
    feedback_poles = np.asarray(np.linalg.eigvals(system.A + system.B @ Kf), dtype=complex)
    norm, peak = hinf_norm(*gf_system(system, Kl, lowpass))
    return StabilityCertificate(
        observer_poles=sort_poles(observer_poles),
        feedback_poles=sort_poles(feedback_poles),
        gf_hinf=norm,
        gf_peak_frequency=peak,
        filter_cutoff=lowpass.cutoff,
        disturbance_bandwidth=disturbance_bandwidth,
    )
