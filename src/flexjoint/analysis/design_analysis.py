"""Why a design works: the small-gain loop GF, the poles, disturbance rejection, sensitivity.

All on the linear EID loop of the paper: the error system (18) with the EID δ
at the input, the observer (19), the estimator (32)-(33) and the feedback
(41), with y = e (an ideal tracker). Frequency responses through
python-control.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import control
import numpy as np
from numpy.typing import NDArray

from ..design.certificate import gf_system, hinf_norm
from ..design.eid import EIDDesign, EIDSettings
from ..model.params import PlantParameters

Array = NDArray[np.float64]
FREQUENCIES = np.logspace(-2, 4, 600)
"""Angular frequencies of the responses, rad/s."""


def gf_response(design: EIDDesign, omega: Array = FREQUENCIES) -> Array:
    """``|G(jω)F(jω)|`` of (45)-(46) at ``omega`` (rad/s)."""
    A, B, C, D = gf_system(design.system, design.Kl, design.settings.lowpass)
    response = control.frequency_response(control.ss(A, B, C, D), omega)
    return np.asarray(np.abs(response.complex).reshape(-1))


def eid_loop(design: EIDDesign, *, with_estimate: bool = True) -> control.StateSpace:
    """The linear EID loop from δ (rad/s⁴, at the input of (18)) to e1 (rad).

    States ``[e, ê, x_f]``: ``ė = Ae + B(K_f ê − C_f x_f + δ)``, ``ê' = (A + BK_f − K_lC)ê
    + K_lCe``, ``x_f' = A_f x_f + B_f B⁺K_lC(e − ê)``; without the estimate the
    filter is removed (observer-based state feedback alone).
    """
    A, B, C = design.system.A, design.system.B, design.system.C
    Kl, Kf = design.Kl, design.Kf
    Af, Bf, Cf = design.settings.lowpass.estimator_realization()
    if not with_estimate:
        Af, Bf, Cf = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0))
    nf = Af.shape[0]
    v = design.system.B_pinv @ Kl @ C  # v = B⁺K_l C (e − ê)
    top = np.hstack([A, B @ Kf, -B @ Cf])
    mid = np.hstack([Kl @ C, A + B @ Kf - Kl @ C, np.zeros((4, nf))])
    low = np.hstack([Bf @ v, -Bf @ v, Af])
    Acl = np.vstack([top, mid, low])
    Bcl = np.vstack([B, np.zeros((4 + nf, 1))])
    Ccl = np.zeros((1, 8 + nf))
    Ccl[0, 0] = 1.0
    return control.ss(Acl, Bcl, Ccl, np.zeros((1, 1)))


def disturbance_response(design: EIDDesign, omega: Array = FREQUENCIES) -> tuple[Array, Array]:
    """``|e1/δ|(jω)`` with and without the EID estimate, rad per rad/s⁴."""
    out = []
    for flag in (True, False):
        response = control.frequency_response(eid_loop(design, with_estimate=flag), omega)
        out.append(np.abs(response.complex).reshape(-1))
    return out[0], out[1]


@dataclass(frozen=True)
class Sensitivity:
    """‖GF‖∞ and the slowest closed-loop pole (its real part, rad/s) along a sweep."""

    values: Array
    gf_hinf: Array
    slowest_pole: Array


def sensitivity(
    nominal: PlantParameters, settings: EIDSettings, parameter: str, values: Array
) -> Sensitivity:
    """Sweep ``parameter`` (``"rho"`` or ``"time_constant"``) of ``settings`` over ``values``."""
    norms, slowest = [], []
    for value in values:
        if parameter == "rho":
            varied = replace(settings, observer=replace(settings.observer, rho=float(value)))
        elif parameter == "time_constant":
            varied = replace(
                settings, lowpass=replace(settings.lowpass, time_constant=float(value))
            )
        else:
            raise ValueError(f"parameter must be 'rho' or 'time_constant', got {parameter!r}")
        design = EIDDesign.from_settings(nominal, varied)
        norms.append(hinf_norm(*gf_system(design.system, design.Kl, varied.lowpass))[0])
        slowest.append(float(np.max(np.linalg.eigvals(eid_loop(design).A).real)))
    return Sensitivity(np.asarray(values, float), np.array(norms), np.array(slowest))


def closed_loop_poles(design: EIDDesign) -> NDArray[np.complex128]:
    """Poles of the linear EID loop (observer, feedback and filter together)."""
    return np.asarray(np.linalg.eigvals(eid_loop(design).A), dtype=complex)
