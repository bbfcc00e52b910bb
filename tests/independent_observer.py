"""An independent closed loop of EID with the Kalman estimator, for reference.

Written from the equations of ``docs/estimation.md`` and sharing no code with
flexjoint: the plant (4)-(5) with the disturbances of a scenario, the
Kalman filter on [q, θ, q̇, θ̇, d1, ḋ1, d2] with gain from python-control's
``lqe`` (SLICOT), the first-order filters (40) on d̂1, d̂2, ḋ̂1, and the law
τ = τ_d − d̃1 − d̃2 + (IJ/K) K_f T (x̂ − x_eq) with K_f from python-control's
``lqr`` on the flat chain. Integrated by scipy's DOP853.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import control
import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

Reference = Callable[[float], np.ndarray]


def gains(
    nominal: dict[str, float],
    noise: tuple[float, float, float, float],
    feedback: tuple[float, float],
    angle: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman gain (7, 2) and the torque gain on [q, θ, q̇, θ̇] (4,)."""
    I, J, K = nominal["I"], nominal["J"], nominal["K"]  # noqa: E741
    mgl = nominal["m"] * nominal["g"] * nominal["L"]
    sigma, w1, w2, Ts = noise
    A = np.zeros((7, 7))
    A[0, 2] = A[1, 3] = A[4, 5] = 1.0
    A[2, :] = [-K / J, K / J, 0, 0, 1 / J, 0, 0]
    A[3, :] = [K / I, -K / I, 0, 0, 0, 0, 1 / I]
    G = np.zeros((7, 2))
    G[5, 0] = G[6, 1] = 1.0
    C = np.zeros((2, 7))
    C[0, 0] = C[1, 1] = 1.0
    r = sigma**2 * Ts
    W = np.diag([w1, w2])
    L, _, _ = control.lqe(A, G, C, W, r * np.eye(2))
    L = np.asarray(L)
    # lqe is accurate to ~1e-8 relative here (R ~ 1e-10 beside W ~ 1e4): refine by
    # Newton-Kleinman steps to the stabilising solution
    for _ in range(8):
        P = scipy.linalg.solve_continuous_lyapunov(A - L @ C, -(G @ W @ G.T + r * L @ L.T))
        L = P @ C.T / r
    q2, omega = feedback
    gs = mgl * math.cos(angle)
    # flat chain [q, q', q'', q'''] with input u = K tau / (I J)
    Ac = np.array(
        [
            [0, 1, 0, 0],
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [-gs * K / (I * J), 0, -((K + gs) / J + K / I), 0],
        ]
    )
    Bc = np.array([[0.0], [0.0], [0.0], [1.0]])
    Kc, _, _ = control.lqr(Ac, Bc, q2 * np.diag([omega**6, omega**4, omega**2, 1.0]), 1.0)
    T = np.array(
        [[1, 0, 0, 0], [0, 0, 1, 0], [-(K + gs) / J, K / J, 0, 0], [0, 0, -(K + gs) / J, K / J]]
    )
    return L, -I * J / K * (np.asarray(Kc) @ T)[0]


def solve(
    nominal: dict[str, float],
    true: dict[str, float],
    noise: tuple[float, float, float, float],
    feedback: tuple[float, float],
    angle: float,
    filter_time: float,
    reference: Reference,
    disturbance: Callable[[float, np.ndarray], tuple[float, float]],
    x0: np.ndarray,
    t_end: float,
    dt: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray]:
    """Return (t, y), y rows: q, θ, q̇, θ̇, the 7 estimates, 3 filter states."""
    L, k = gains(nominal, noise, feedback, angle)
    I, J, K = nominal["I"], nominal["J"], nominal["K"]  # noqa: E741
    mgl = nominal["m"] * nominal["g"] * nominal["L"]
    Ih, Jh, Kh = true["I"], true["J"], true["K"]
    mgl_h = true["m"] * true["g"] * true["L"]

    def f(t: float, x: np.ndarray) -> np.ndarray:
        q, th, qd, thd = x[:4]
        xh = x[4:11]
        d1t, d2t, d1rt = x[11:14]
        r = reference(t)
        # nominal inverse dynamics along q_d
        s, c = math.sin(r[0]), math.cos(r[0])
        th_d = r[0] + (J * r[2] + mgl * s) / K
        th_d1 = r[1] + (J * r[3] + mgl * c * r[1]) / K
        th_d2 = r[2] + (J * r[4] + mgl * (c * r[2] - s * r[1] ** 2)) / K
        tau_d = I * th_d2 - K * (r[0] - th_d)
        x_eq = np.array([r[0], th_d - d1t / K, r[1], th_d1 - d1rt / K])
        tau = tau_d - d1t - d2t + k @ (xh[:4] - x_eq)
        e1, e2 = disturbance(t, x[:4])
        innov = L @ (np.array([q, th]) - xh[:2])
        dxh = (
            np.array(
                [
                    xh[2],
                    xh[3],
                    (-K * (xh[0] - xh[1]) - mgl * math.sin(q) + xh[4]) / J,
                    (K * (xh[0] - xh[1]) + tau + xh[6]) / I,
                    xh[5],
                    0.0,
                    0.0,
                ]
            )
            + innov
        )
        return np.concatenate(
            (
                [
                    qd,
                    thd,
                    (e1 - Kh * (q - th) - mgl_h * math.sin(q)) / Jh,
                    (Kh * (q - th) + tau + e2) / Ih,
                ],
                dxh,
                [
                    (xh[4] - d1t) / filter_time,
                    (xh[6] - d2t) / filter_time,
                    (xh[5] - d1rt) / filter_time,
                ],
            )
        )

    start = np.concatenate((x0, [x0[0], x0[1], 0, 0, 0, 0, 0], [0, 0, 0]))
    t = np.arange(round(t_end / dt) + 1) * dt
    sol = solve_ivp(f, (0.0, t[-1]), start, method="DOP853", rtol=1e-10, atol=1e-10, t_eval=t)
    assert sol.success, sol.message
    return t, sol.y
