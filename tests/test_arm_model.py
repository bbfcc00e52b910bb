"""The n-link arm model against an independent symbolic derivation and physics.

The reference is sympy's Euler–Lagrange equations of the arm written from the
Cartesian positions of the centres of mass (``T = ½ Σ m|ṗ_c|² + ½ Σ Ic φ̇²``,
``V = Σ m g y_c``), not from the closed form the package uses.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from flexjoint.errors import ParameterError
from flexjoint.model.arm import ArmParameters, ArmPerturbation, Joint, Link
from flexjoint.model.arm_dynamics import (
    arm_energy,
    inverse_dynamics,
    inverse_dynamics_rate,
    jerk_terms,
    link_accelerations,
    mass_matrix,
    static_rate,
)
from flexjoint.model.params import PlantParameters

THREE_LINKS = ArmParameters(
    links=(
        Link(mass=1.3, length=0.9, com=0.4, inertia=0.08),
        Link(mass=0.8, length=0.7, com=0.35, inertia=0.03),
        Link(mass=0.5, length=0.5, com=0.2, inertia=0.01),
    ),
    joints=(Joint(120.0, 0.4), Joint(80.0, 0.3), Joint(50.0, 0.2)),
    g=9.81,
)


@functools.cache
def symbolic_model(n: int):
    """``(M, h, Ξ)`` as numeric functions from sympy's Euler–Lagrange derivation."""
    t = sp.Symbol("t")
    q = [sp.Function(f"q{i}")(t) for i in range(n)]
    m = sp.symbols(f"m0:{n}")
    length = sp.symbols(f"l0:{n}")
    com = sp.symbols(f"c0:{n}")
    inertia = sp.symbols(f"I0:{n}")
    g = sp.Symbol("g")
    kinetic = 0
    potential = 0
    x = y = 0
    phi = 0
    for i in range(n):
        phi = phi + q[i]
        xc, yc = x + com[i] * sp.sin(phi), y - com[i] * sp.cos(phi)
        kinetic += m[i] * (sp.diff(xc, t) ** 2 + sp.diff(yc, t) ** 2) / 2
        kinetic += inertia[i] * sp.diff(phi, t) ** 2 / 2
        potential += m[i] * g * yc
        x, y = x + length[i] * sp.sin(phi), y - length[i] * sp.cos(phi)
    lagrangian = kinetic - potential
    h = [
        sp.diff(sp.diff(lagrangian, sp.diff(qi, t)), t) - sp.diff(lagrangian, qi) for qi in q
    ]
    # jets: q_i and its derivatives as plain symbols
    jet = [sp.symbols(f"q{i}_0:5") for i in range(n)]
    subs = {}
    for i in range(n):
        for order in range(4, -1, -1):
            subs[sp.diff(q[i], t, order) if order else q[i]] = jet[i][order]
    M = sp.Matrix(n, n, lambda a, b: sp.diff(h[a], sp.diff(q[b], t, 2)))
    h1 = [sp.diff(hi, t).subs(subs) for hi in h]
    h2 = [sp.diff(hi, t, 2) for hi in h]
    xi = [
        (h2[a] - sum(M[a, b] * sp.diff(q[b], t, 4) for b in range(n))).subs(subs)
        for a in range(n)
    ]
    params = (*m, *length, *com, *inertia, g)
    states = [s for i in range(n) for s in jet[i]]
    args = (*params, *states)
    return (
        sp.lambdify(args, M.subs(subs), "numpy"),
        sp.lambdify(args, [hi.subs(subs) for hi in h], "numpy"),
        sp.lambdify(args, [sp.simplify(v) if n == 1 else v for v in xi], "numpy"),
        sp.lambdify(args, h1, "numpy"),
    )


def _symbolic_args(arm: ArmParameters, jet: np.ndarray) -> tuple[float, ...]:
    links = arm.links
    params = (
        *[k.mass for k in links],
        *[k.length for k in links],
        *[k.com for k in links],
        *[k.inertia for k in links],
        arm.g,
    )
    return (*params, *jet.ravel())


def _random_jet(rng: np.random.Generator, n: int) -> np.ndarray:
    """Columns q, q̇, q̈, q⁽³⁾, q⁽⁴⁾ for n joints, shape (n, 5)."""
    return rng.uniform(-2.0, 2.0, size=(n, 5))


def test_static_rate_is_the_derivative_of_sympys_mass_matrix_and_gravity() -> None:
    # reference: d/dt [M(q) a + g(q)] along q̇ with a held, by central differences
    # (step 1e-6 rad: truncation ~1e-12, rounding ~1e-10 on O(10) numbers) of sympy's
    # M and of its h at zero velocity and acceleration (= g)
    arm = THREE_LINKS
    M_ref, h_ref, _, _ = symbolic_model(arm.n)
    H, G, _ = arm.dynamics_coefficients()
    rng = np.random.default_rng(5)

    def static(q: np.ndarray, a: np.ndarray) -> np.ndarray:
        jet = np.zeros((arm.n, 5))
        jet[:, 0] = q
        args = _symbolic_args(arm, jet)
        return np.array(M_ref(*args), dtype=float) @ a + np.array(h_ref(*args), dtype=float)

    for _ in range(5):
        q, q1, a = rng.uniform(-2.0, 2.0, size=(3, arm.n))
        step = 1e-6
        expected = (static(q + step * q1, a) - static(q - step * q1, a)) / (2 * step)
        np.testing.assert_allclose(static_rate(q, q1, a, H, G, arm.g), expected, rtol=1e-8,
                                   atol=1e-8)


@pytest.mark.parametrize("arm", [THREE_LINKS], ids=["3-link"])
def test_mass_matrix_bias_rate_and_jerk_terms_match_sympy(arm: ArmParameters) -> None:
    # reference: sympy Euler-Lagrange from Cartesian positions; agreement to
    # rounding (1e-12 relative on O(1)-O(10) numbers)
    M_ref, h_ref, xi_ref, h1_ref = symbolic_model(arm.n)
    H, G, Ic = arm.dynamics_coefficients()
    rng = np.random.default_rng(3)
    for _ in range(5):
        jet = _random_jet(rng, arm.n)
        args = _symbolic_args(arm, jet)
        q, q1, q2, q3, _ = jet.T
        M = mass_matrix(q, H, Ic)
        np.testing.assert_allclose(M, np.array(M_ref(*args), dtype=float), rtol=1e-12, atol=1e-12)
        h = inverse_dynamics(q, q1, q2, H, G, Ic, arm.g)
        np.testing.assert_allclose(h, np.array(h_ref(*args), dtype=float), rtol=1e-12, atol=1e-11)
        xi = jerk_terms(q, q1, q2, q3, H, G, arm.g)
        np.testing.assert_allclose(xi, np.array(xi_ref(*args), dtype=float), rtol=1e-11, atol=1e-10)
        h1 = inverse_dynamics_rate(q, q1, q2, q3, H, G, Ic, arm.g)
        np.testing.assert_allclose(h1, np.array(h1_ref(*args), dtype=float), rtol=1e-12,
                                   atol=1e-11)


def test_mass_matrix_is_symmetric_positive_definite() -> None:
    H, _, Ic = THREE_LINKS.dynamics_coefficients()
    rng = np.random.default_rng(0)
    for q in rng.uniform(-np.pi, np.pi, size=(200, 3)):
        M = mass_matrix(q, H, Ic)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0.0


def test_free_arm_conserves_energy() -> None:
    # ε = 0, τ = 0, no damping: the total energy is a constant of motion; DOP853 at
    # rtol 1e-13 keeps it to about 1e-11, so 1e-9 relative is the model's check
    arm = THREE_LINKS
    H, G, Ic = arm.dynamics_coefficients()
    K, I = arm.stiffness, arm.rotor_inertia  # noqa: E741 - the model's symbol
    n = arm.n

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        q, theta, q1, theta1 = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :]
        spring = K * (q - theta)
        q2 = link_accelerations(q, q1, -spring, H, G, Ic, arm.g)
        return np.concatenate([q1, theta1, q2, spring / I])

    x0 = np.array([1.0, -0.5, 0.8, 1.1, -0.4, 0.9, 0.5, 0.0, -1.0, 0.0, 0.3, 0.0])
    sol = solve_ivp(rhs, (0.0, 10.0), x0, method="DOP853", rtol=1e-13, atol=1e-13,
                    dense_output=False, t_eval=np.linspace(0.0, 10.0, 201))
    assert sol.success
    energy = np.array([
        arm_energy(x[:n], x[n:2*n], x[2*n:3*n], x[3*n:], H, G, Ic, arm.g, K, I)
        for x in sol.y.T
    ])
    rest = -arm.g * G.sum()  # the hanging arm at rest: the energy's minimum
    drift = np.max(np.abs(energy - energy[0])) / (energy[0] - rest)
    assert drift < 1e-9


@pytest.mark.parametrize(
    "plant",
    [PlantParameters(m=2.0, L=1.0, I=0.5, J=2.0, K=10.0),
     PlantParameters(m=2.2, L=1.1, I=0.55, J=1.6, K=11.0)],
    ids=["J=mL2", "J<mL2"],
)
def test_one_link_arm_is_the_paper_link(plant: PlantParameters) -> None:
    # (3)-(4): J q̈ + mgL sin q, and the paper's ξ term of (15) (for one link)
    arm = ArmParameters.from_single_link(plant)
    H, G, Ic = arm.dynamics_coefficients()
    q, q1, q2, q3 = (np.array([v]) for v in (0.7, -0.3, 1.2, 0.4))
    np.testing.assert_allclose(mass_matrix(q, H, Ic), [[plant.J]], rtol=1e-14)
    np.testing.assert_allclose(
        inverse_dynamics(q, q1, q2, H, G, Ic, arm.g),
        plant.J * q2 + plant.mgL * np.sin(q), rtol=1e-14)
    np.testing.assert_allclose(
        jerk_terms(q, q1, q2, q3, H, G, arm.g),
        plant.mgL * (q2 * np.cos(q) - q1**2 * np.sin(q)), rtol=1e-14)


def test_parameters_are_validated_with_the_field_named() -> None:
    with pytest.raises(ParameterError, match=r"link\.mass"):
        Link(mass=0.0, length=1.0, com=0.5)
    with pytest.raises(ParameterError, match="one joint per link"):
        ArmParameters(links=THREE_LINKS.links, joints=THREE_LINKS.joints[:2])
    with pytest.raises(ParameterError, match="unknown key"):
        ArmPerturbation(links=({"masss": 0.1},))
    with pytest.raises(ParameterError, match="1 table"):
        ArmPerturbation(links=({"mass": 0.1}, {"mass": 0.1})).apply(THREE_LINKS)


def test_perturbation_scales_each_parameter() -> None:
    true = ArmPerturbation.uniform(0.1).apply(THREE_LINKS)
    assert true.links[1].mass == pytest.approx(0.88)
    assert true.joints[2].stiffness == pytest.approx(55.0)
    assert true.g == THREE_LINKS.g
