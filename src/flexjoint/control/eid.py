"""The EID controller: tracker (13), observer (19), estimator (32), filter (33),
feedback (41) and control law (35) as one linear part, plus the converter (15).

The controller reads only the measured angles q, θ and the reference
(``n_meas = 1``: its linear part sees q, the converter q and θ).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from ..design.eid import EIDDesign, ObserverStart, TrackerStart
from ..model.params import PlantParameters
from .base import Controller, controller_inputs
from .laws import TorqueLaw
from .linear import LinearPart
from .tracker import tracker_error_maps, tracker_matrices

LINEAR_OUTPUTS = ("u_e", "z2", "z3", "delta_tilde")


def eid_controller(design: EIDDesign, use_estimate: bool = True) -> Controller:
    """The position-only EID controller of ``design`` in the :class:`Controller` form.

    The linear part holds the tracker (13), observer (19), EID estimate (32),
    filter (33) and the laws (35), (41); the torque law is the converter (15)
    with the nominal constants of ``design.nominal``. It measures q only.
    ``use_estimate=False`` leaves δ̃ out of ``u_e`` (35): the observer-based state
    feedback alone, named ``eid-no-estimate``, what the estimate is judged against
    (δ̃ is still computed and recorded).
    """
    p = design.nominal
    settings = design.settings

    def start(q0: float, theta0: float, reference0: NDArray[np.float64]) -> NDArray[np.float64]:
        # tracker per TrackerStart, observer per ObserverStart, filter at zero
        x = np.zeros(len(linear.states))
        z = x[:4]
        if settings.tracker_start is TrackerStart.MEASURED:
            z[0] = q0
        if settings.observer_start is ObserverStart.MEASURED:
            x[4:8] = measured_error(z, q0, reference0)
        return x

    linear = _build_linear_part(design)
    if not use_estimate:
        C = linear.C.copy()
        C[0, 8:] = 0.0  # u_e = K_f ê, without − δ̃
        linear = dataclasses.replace(linear, C=C)
    constants = converter_constants(p)
    _, Bf, _ = settings.lowpass.estimator_realization()
    windup = np.zeros(len(linear.states))
    # applied-input rule: the estimator (32) sees u_e,applied = u_e − (τ_dem − τ)·K/(IJ),
    # so δ̃ = F/(1 − F)·(v + deficit·K/(IJ)) (the converter (15) is affine in u_e)
    windup[8:] = Bf[:, 0] / constants[0]
    return Controller(
        name="eid" if use_estimate else "eid-no-estimate",
        linear=linear,
        law=TorqueLaw.CONVERTER,
        law_params=constants,
        start=start,
        estimate_output="delta_tilde",
        windup_column=windup,
        estimator_states=(8, len(linear.states)),
    )


def converter_constants(p: PlantParameters) -> NDArray[np.float64]:
    """``[IJ/K, K, I, mgL/J]`` of the nominal model ``p``, for the converter (15)."""
    return np.array([p.I * p.J / p.K, p.K, p.I, p.mgL / p.J])


def measured_error(
    z: NDArray[np.float64], q: float, reference: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Error ``y = [q − q_d, z2 − q̇_d, z3 − q̈_d, z4 − q_d⁽³⁾]`` seen by the observer.

    e1 is measured directly; e2..e4 are the tracker estimates e_js of (15).
    """
    return np.array(
        [q - reference[0], z[1] - reference[1], z[2] - reference[2], z[3] - reference[3]]
    )


def _build_linear_part(design: EIDDesign) -> LinearPart:
    """Assemble the controller's LTI part; see the module docstring."""
    A, B, C = design.system.A, design.system.B, design.system.C
    Kl, Kf = design.Kl, design.Kf
    Bp = design.system.B_pinv
    Az, bz = tracker_matrices(design.settings.gamma)
    Af, Bf, Cf = design.settings.lowpass.estimator_realization()
    nf = Af.shape[0]

    # y = Ey_z z + Ey_w w; the observer is driven by û_e as (19) writes it, so the
    # τ column of B stays zero
    Ey_z, Ey_w = tracker_error_maps()
    # v = B⁺K_l(y − Cê) drives F/(1 − F); δ̃ = Cf x_f.
    v_y = Bp @ Kl

    n = 8 + nf
    Ac = np.zeros((n, n))
    Bc = np.zeros((n, 7))
    Ac[:4, :4] = Az
    Bc[:4, 0] = bz
    Ac[4:8, :4] = Kl @ Ey_z
    Ac[4:8, 4:8] = A + B @ Kf - Kl @ C
    Bc[4:8] = Kl @ Ey_w
    Ac[8:, :4] = Bf @ v_y @ Ey_z
    Ac[8:, 4:8] = -Bf @ v_y @ C
    Ac[8:, 8:] = Af
    Bc[8:] = Bf @ v_y @ Ey_w

    Cc = np.zeros((4, n))
    Cc[0, 4:8] = Kf[0]
    Cc[0, 8:] = -Cf[0]
    Cc[1, 1] = 1.0
    Cc[2, 2] = 1.0
    Cc[3, 8:] = Cf[0]
    states = (
        "z1",
        "z2",
        "z3",
        "z4",
        "e_hat1",
        "e_hat2",
        "e_hat3",
        "e_hat4",
        *(f"filter{k + 1}" for k in range(nf)),
    )
    return LinearPart(Ac, Bc, Cc, states, controller_inputs(1), LINEAR_OUTPUTS)
