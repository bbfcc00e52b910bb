"""An independent implementation of the closed loop of the paper, for reference.

Written straight from the equations, sharing no code with flexjoint: plant
(4)-(5), tracker (13), converter (15), observer (19), EID estimate (32) and
first-order filter (40) (δ̃' = B⁺K_l(y − ê)/T), law (35) and feedback (41).
It is integrated by scipy's DOP853 at tight tolerance. Gains come from
scipy.linalg.solve_continuous_are with the weights that reproduce the
printed eigenvalues (see DESIGN notes): S1 = care(Aᵀ, I, ρI, 3000I),
K_l = ½(S1/3000)ᵀ and K_f = −BᵀS2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

NOMINAL = dict(m=2.0, L=1.0, I=0.5, J=2.0, K=10.0, g=9.8)


@dataclass
class PaperCase:
    """One of the paper's simulations, written out by hand."""

    rho: float
    q2: float
    T: float
    gamma: float
    x0: tuple[float, float, float, float]
    viscous: tuple[float, float]
    trajectory: bool


POSITION = PaperCase(1e6, 150.0, 0.03, 300.0, (0.0, 0.0, 0.0, 0.0), (0.0, 0.0), False)
TRACKING = PaperCase(5e5, 300.0, 0.02, 1000.0, (0.2, 0.2, 0.0, 0.0), (0.4, 0.6), True)


def trajectory(t: float) -> np.ndarray:
    """(52)-(53) in closed form: q_d = c1 e^{-t} + c2 e^{-t/2} + a sin 1.5t + b cos 1.5t."""
    # particular solution: (-2.25 + 0.5)(a s + b c) + 2.25(a c - b s) = 2 s
    a, b = np.linalg.solve([[-1.75, -2.25], [2.25, -1.75]], [2.0, 0.0])
    # homogeneous: q_d(0) = 0.5, q_d'(0) = 0.2
    c1, c2 = np.linalg.solve([[1.0, 1.0], [-1.0, -0.5]], [0.5 - b, 0.2 - 1.5 * a])
    w = 1.5
    out = np.empty(5)
    for k in range(5):
        # d^k/dt^k of sin(wt) = w^k sin(wt + k pi/2)
        out[k] = (
            c1 * (-1.0) ** k * np.exp(-t)
            + c2 * (-0.5) ** k * np.exp(-0.5 * t)
            + a * w**k * np.sin(w * t + k * np.pi / 2)
            + b * w**k * np.cos(w * t + k * np.pi / 2)
        )
    return out


def gains(case: PaperCase) -> tuple[np.ndarray, np.ndarray]:
    K, J = NOMINAL["K"], NOMINAL["J"]
    A = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0, -K / J, 0.0]])
    B = np.array([[0.0], [0.0], [0.0], [1.0]])
    S2 = scipy.linalg.solve_continuous_are(A, B, case.q2 * np.eye(4), np.eye(1))
    S1 = scipy.linalg.solve_continuous_are(A.T, np.eye(4), case.rho * np.eye(4), 3000 * np.eye(4))
    return -(B.T @ S2)[0], 0.5 * (S1 / 3000.0).T


def solve(
    case: PaperCase,
    t_end: float,
    dt: float = 1e-3,
    rtol: float = 1e-10,
    method: str = "DOP853",
    scaled_atol: bool = True,
):
    """Return (t, y) with y rows q, θ, q̇, θ̇, z1..z4, ê1..ê4, δ̃."""
    m, L, I, J, K, g = (NOMINAL[k] for k in ("m", "L", "I", "J", "K", "g"))  # noqa: E741
    mh, Lh, Ih, Kh = 1.1 * m, 1.1 * L, 1.1 * I, 1.1 * K
    Jh = mh * Lh**2
    Kf, Kl = gains(case)
    gam = case.gamma
    K_over_J = K / J

    def ref(t: float) -> np.ndarray:
        return trajectory(t) if case.trajectory else np.array([np.pi / 2, 0, 0, 0, 0])

    def f(t: float, x: np.ndarray) -> np.ndarray:
        q, th, qd, thd = x[:4]
        z, eh, dtil = x[4:8], x[8:12], x[12]
        r = ref(t)
        y = np.array([q - r[0], z[1] - r[1], z[2] - r[2], z[3] - r[3]])
        uh = Kf @ eh
        ue = uh - dtil
        xi_s = m * g * L / J * (z[1] ** 2 * np.sin(q) - z[2] * np.cos(q))
        tau = I * J / K * (ue + r[4] - xi_s) - K * (q - th) + I * r[2]
        eps1 = 0.2 * np.sin(t) + case.viscous[0] * qd
        eps2 = 0.1 * np.sin(2 * t) + case.viscous[1] * thd
        dz4 = -(gam**4) * (z[0] - q) - 4 * gam**3 * z[1] - 6 * gam**2 * z[2] - 4 * gam * z[3]
        innovation = Kl @ (y - eh)
        de = np.array([eh[1], eh[2], eh[3], -K_over_J * eh[2] + uh]) + innovation
        return np.concatenate(
            (
                [
                    qd,
                    thd,
                    (eps1 - Kh * (q - th) - mh * g * Lh * np.sin(q)) / Jh,
                    (Kh * (q - th) + tau + eps2) / Ih,
                ],
                [z[1], z[2], z[3], dz4],
                de,
                [innovation[3] / case.T],
            )
        )

    r0 = ref(0.0)
    q0 = case.x0[0]
    z0 = np.array([q0, 0.0, 0.0, 0.0])
    e0 = np.array([q0 - r0[0], -r0[1], -r0[2], -r0[3]])
    x0 = np.concatenate((case.x0, z0, e0, [0.0]))
    t = np.arange(round(t_end / dt) + 1) * dt
    # The tracker's z_k carry rounding noise of order eps·γ^(k-1) (γ⁴ multiplies
    # z1 − q); absolute tolerances scaled alike keep the solver from chasing it.
    scale = np.ones(13)
    if scaled_atol:
        scale[4:8] = gam ** np.arange(4.0)
    sol = solve_ivp(f, (0.0, t[-1]), x0, method=method, rtol=rtol, atol=rtol * scale, t_eval=t)
    assert sol.success, sol.message
    return t, sol.y
