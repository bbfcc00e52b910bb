"""An independent n-link flexible-joint arm under per-joint EID, for reference.

Written from the equations alone, importing nothing of flexjoint, reading the
scenario's TOML with ``tomllib``:

- the planar arm in a vertical plane (angles from the downward vertical, joint k
  relative to link k − 1): kinetic and potential energy of the links' centres of
  mass, Euler–Lagrange by sympy, so ``h(q, q̇, q̈) = M q̈ + c + g``; Spong's reduced
  model ``h + K(q − θ) = ε1``, ``I θ̈ − K(q − θ) = τ + ε2``;
- the converter of docs/multilink.md, the n-link form of (15): ``K θ̈_d = M(q)(u_e +
  q_d⁽⁴⁾) + Ξ(q, z) + K q̈_d + (K − M(q) D)(z3 − q̈_d)``, ``τ = I θ̈_d − K(q − θ)``,
  with ``Ξ = d²h/dt² − M q⁽⁴⁾`` (sympy, twice in time) and ``D_i = K_i / M_ii(0)``;
- per joint, the paper's tracker (13), observer (19) driven by ``û_e = K_f ê``,
  EID estimate and first-order filter ((32), (40): ``δ̃' = (K_l(y − ê))_4 / T``)
  and state feedback (41), on the chain ``e⁽⁴⁾ = −D_i ë + u_e`` of (17) with
  ``J = M_ii(0)``; gains from scipy's CARE with the weights that reproduce the
  printed eigenvalues (DESIGN notes): ``S1 = care(Aᵀ, I, ρ r1 I, q1 I)``,
  ``K_l = ½ (S1/q1)ᵀ``, ``K_f = −Bᵀ S2 / r2`` with ``Q2 = q2 diag(ω⁶, ω⁴, ω², 1)``;
- the 9th-order rest-to-rest reference (zero derivatives up to the fourth at both
  ends) and sinusoidal disturbances ``a sin(ω t + φ)``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg
import sympy as sp

PRESETS = Path(__file__).resolve().parents[1] / "src" / "flexjoint" / "scenarios"

LINK_KEYS = ("mass", "length", "com", "inertia")


@dataclass(frozen=True)
class Arm:
    """Links (mass kg, length m, centre of mass m, inertia about it kg·m²) and joints."""

    links: tuple[tuple[float, float, float, float], ...]
    stiffness: np.ndarray
    rotor_inertia: np.ndarray
    g: float


def read_arm(name: str) -> tuple[dict, Arm, Arm]:
    """The preset's table, its nominal arm and its perturbed (true) arm."""
    data = tomllib.loads((PRESETS / f"{name}.toml").read_text(encoding="utf-8"))
    joint = data["joint"]
    nominal = Arm(
        tuple(tuple(float(link[k]) for k in LINK_KEYS) for link in data["links"]),
        np.array(joint["stiffness"], dtype=float),
        np.array(joint["rotor_inertia"], dtype=float),
        float(data["g"]),
    )
    p = data.get("perturbation", {})
    links = tuple(
        tuple(v * (1 + p.get(k, 0.0)) for k, v in zip(LINK_KEYS, link, strict=True))
        for link in nominal.links
    )
    true = Arm(
        links,
        nominal.stiffness * (1 + p.get("stiffness", 0.0)),
        nominal.rotor_inertia * (1 + p.get("rotor_inertia", 0.0)),
        nominal.g,
    )
    return data, nominal, true


def lagrangian_model(arm: Arm) -> tuple[Callable, Callable, Callable]:
    """``M(q)``, ``h(q, q̇, q̈)`` and ``Ξ(q, q̇, q̈, q⃛)`` of ``arm`` as numpy functions."""
    n = len(arm.links)
    t = sp.Symbol("t")
    q = [sp.Function(f"q{i}")(t) for i in range(n)]
    x = y = sp.Integer(0)
    kinetic = potential = sp.Integer(0)
    phi = sp.Integer(0)
    for i, (mass, length, com, inertia) in enumerate(arm.links):
        phi = phi + q[i]
        cx, cy = x + com * sp.sin(phi), y - com * sp.cos(phi)
        kinetic += sp.Rational(1, 2) * mass * (sp.diff(cx, t) ** 2 + sp.diff(cy, t) ** 2)
        kinetic += sp.Rational(1, 2) * inertia * sp.diff(phi, t) ** 2
        potential += mass * arm.g * cy
        x, y = x + length * sp.sin(phi), y - length * sp.cos(phi)
    lagrangian = kinetic - potential
    h = [sp.diff(sp.diff(lagrangian, sp.diff(qi, t)), t) - sp.diff(lagrangian, qi) for qi in q]
    # plain symbols for q and its derivatives up to the fourth
    s = [[sp.Symbol(f"d{k}q{i}") for i in range(n)] for k in range(5)]

    def plain(expr: sp.Expr) -> sp.Expr:
        for k in range(4, -1, -1):  # highest derivative first
            expr = expr.subs({sp.diff(q[i], t, k) if k else q[i]: s[k][i] for i in range(n)})
        return expr

    h2 = [sp.diff(hi, t, 2) for hi in h]
    M = sp.Matrix(n, n, lambda i, j: sp.diff(plain(h[i]), s[2][j]))
    xi = [plain(h2[i]).subs({s[4][j]: 0 for j in range(n)}) for i in range(n)]
    M_f = sp.lambdify([s[0]], M, "numpy")
    h_f = sp.lambdify([s[0], s[1], s[2]], [plain(hi) for hi in h], "numpy")
    xi_f = sp.lambdify([s[0], s[1], s[2], s[3]], xi, "numpy")
    return (
        lambda q_: np.array(M_f(q_), dtype=float),
        lambda q_, q1, q2: np.array(h_f(q_, q1, q2), dtype=float),
        lambda q_, q1, q2, q3: np.array(xi_f(q_, q1, q2, q3), dtype=float),
    )


def rest_to_rest(start: float, end: float, duration: float, t: float) -> np.ndarray:
    """q_d and four derivatives of ``start + (end − start) s(t/duration)``, with
    ``s(x) = x⁵ (126 − 420 x + 540 x² − 315 x³ + 70 x⁴)``: zero first to fourth
    derivatives at both ends (the unique polynomial of degree 9)."""
    poly = np.polynomial.Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
    x = min(max(t / duration, 0.0), 1.0)
    out = np.empty(5)
    for k in range(5):
        value = poly(x) / duration**k if (k == 0 or 0.0 < t < duration) else 0.0
        out[k] = value
        poly = poly.deriv()
    out[0] = start + (end - start) * out[0]
    out[1:] *= end - start
    return out


def chain_gains(J: float, K: float, controller: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(K_f, K_l)`` of one joint's chain (17) with ``J = M_ii(0)``."""
    A = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0, -K / J, 0.0]])
    B = np.array([[0.0], [0.0], [0.0], [1.0]])
    fb, ob = controller["feedback"], controller["observer"]
    w = fb.get("bandwidth", 1.0)
    Q2 = fb["q2"] * np.diag([w**6, w**4, w**2, 1.0])
    S2 = scipy.linalg.solve_continuous_are(A, B, Q2, fb.get("r2", 1.0) * np.eye(1))
    Kf = -(B.T @ S2)[0] / fb.get("r2", 1.0)
    q1, r1 = ob.get("q1", 3000.0), ob.get("r1", 1.0)
    S1 = scipy.linalg.solve_continuous_are(A.T, np.eye(4), ob["rho"] * r1 * np.eye(4),
                                           q1 * np.eye(4))  # fmt: skip
    return Kf, 0.5 * (S1 / q1).T


def closed_loop(name: str) -> tuple[Callable[[float, np.ndarray], np.ndarray], np.ndarray, int]:
    """``(f, x0, n)``: the closed loop ``x' = f(t, x)`` of preset ``name`` on its true arm,
    ``x = [q, θ, q̇, θ̇, z (4n), ê (4n), δ̃ (n)]``, and its start (arm at rest at 0)."""
    data, nominal, true = read_arm(name)
    n = len(nominal.links)
    controller = data["controller"]
    assert controller.get("type", "eid") == "eid" and "derivatives" not in controller
    assert controller["filter"].get("order", 1) == 1
    M_nom, _, xi_nom = lagrangian_model(nominal)
    M_true, h_true, _ = lagrangian_model(true)
    J = np.diag(M_nom(np.zeros(n)))
    K, I = nominal.stiffness, nominal.rotor_inertia  # noqa: E741 - the model's symbols
    D = K / J
    gains = [chain_gains(J[i], K[i], controller) for i in range(n)]
    gamma, T = controller["gamma"], controller["filter"]["time_constant"]
    refs = data["reference"]
    disturbances = data["disturbance"]

    def reference(t: float) -> np.ndarray:
        return np.array([rest_to_rest(r["start"], r["end"], r["duration"], t) for r in refs])

    def eps(t: float, side: str) -> np.ndarray:
        return np.array([sum(s["amplitude"] * math.sin(s["frequency"] * t + s.get("phase", 0.0))
                             for s in d.get(side, [])) for d in disturbances])  # fmt: skip

    def f(t: float, x: np.ndarray) -> np.ndarray:
        q, th, q1, th1 = (x[k * n : (k + 1) * n] for k in range(4))
        z = x[4 * n : 8 * n].reshape(n, 4)
        eh = x[8 * n : 12 * n].reshape(n, 4)
        dt = x[12 * n : 13 * n]
        r = reference(t)
        y = np.column_stack([q - r[:, 0], z[:, 1:] - r[:, 1:4]])
        u_hat = np.array([gains[i][0] @ eh[i] for i in range(n)])
        u_e = u_hat - dt
        Mq = M_nom(q)
        xi = xi_nom(q, z[:, 1], z[:, 2], z[:, 3])
        demand = Mq @ (u_e + r[:, 4]) + xi + K * r[:, 2]
        demand += (np.diag(K) - Mq @ np.diag(D)) @ (z[:, 2] - r[:, 2])
        theta_dd = demand / K
        tau = I * theta_dd - K * (q - th)
        spring = true.stiffness * (q - th)
        q2 = np.linalg.solve(M_true(q), eps(t, "link") - spring - (h_true(q, q1, np.zeros(n))))
        th2 = (spring + tau + eps(t, "motor")) / true.rotor_inertia
        dz = np.column_stack([z[:, 1], z[:, 2], z[:, 3],
                              -(gamma**4) * (z[:, 0] - q) - 4 * gamma**3 * z[:, 1]
                              - 6 * gamma**2 * z[:, 2] - 4 * gamma * z[:, 3]])  # fmt: skip
        de = np.empty((n, 4))
        ddt = np.empty(n)
        for i in range(n):
            innovation = gains[i][1] @ (y[i] - eh[i])
            de[i] = [eh[i, 1], eh[i, 2], eh[i, 3], -D[i] * eh[i, 2] + u_hat[i]]
            de[i] += innovation
            ddt[i] = innovation[3] / T
        return np.concatenate([q1, th1, q2, th2, dz.ravel(), de.ravel(), ddt])

    r0 = reference(0.0)
    z0 = np.zeros((n, 4))  # tracker_start "measured": z = [q(0), 0, 0, 0], q(0) = 0
    e0 = np.column_stack([-r0[:, 0], -r0[:, 1:4]])  # observer_start "measured": ê = y(0)
    x0 = np.concatenate([np.zeros(4 * n), z0.ravel(), e0.ravel(), np.zeros(n)])
    return f, x0, n
