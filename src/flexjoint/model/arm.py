"""Parameters of an n-link planar flexible-joint arm in a vertical plane.

Spong's reduced model: ``M(q) q̈ + c(q, q̇) + g(q) + K(q − θ) = ε1`` and
``I θ̈ − K(q − θ) = τ + ε2`` with diagonal joint stiffness ``K`` and rotor
inertia ``I``. Joint angles are relative (joint i turns link i against link
i − 1) and measured from the downward vertical, so one link is the paper's
(3)-(4): ``J q̈ + K(q − θ) + mgL sin q = ε1``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validation import finite, non_negative, positive
from ..errors import ParameterError
from .params import PlantParameters

Array = NDArray[np.float64]
MAX_LINKS = 12
"""Most links an arm may have: the model and the design grow as n² and n³, and the
kernels are written for small n (a Cholesky solve per step)."""
LINK_FIELDS = ("mass", "length", "com", "inertia")
JOINT_FIELDS = ("stiffness", "rotor_inertia")


@dataclass(frozen=True)
class Link:
    """One rigid link.

    Parameters
    ----------
    mass : float
        kg (> 0).
    length : float
        Joint-to-joint length, m (> 0); where the next link is attached.
    com : float
        Distance from the link's joint to its centre of mass along the link, m (>= 0).
    inertia : float
        Moment of inertia about the centre of mass, kg·m² (>= 0).
    """

    mass: float
    length: float
    com: float
    inertia: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", positive("link.mass", self.mass))
        object.__setattr__(self, "length", positive("link.length", self.length))
        object.__setattr__(self, "com", non_negative("link.com", self.com))
        object.__setattr__(self, "inertia", non_negative("link.inertia", self.inertia))


@dataclass(frozen=True)
class Joint:
    """One elastic joint and its motor.

    Parameters
    ----------
    stiffness : float
        Joint stiffness K, N·m/rad (> 0).
    rotor_inertia : float
        Motor-side inertia I, kg·m² (> 0).
    """

    stiffness: float
    rotor_inertia: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness", positive("joint.stiffness", self.stiffness))
        object.__setattr__(
            self, "rotor_inertia", positive("joint.rotor_inertia", self.rotor_inertia)
        )


@dataclass(frozen=True)
class ArmParameters:
    """An n-link arm: its links (base first), its joints and gravity.

    Parameters
    ----------
    links : sequence of Link
        At least one link.
    joints : sequence of Joint
        One per link.
    g : float
        Gravitational acceleration, m/s² (>= 0).

    Examples
    --------
    >>> arm = ArmParameters.from_single_link(PlantParameters(m=2, L=1, I=0.5, J=2, K=10))
    >>> arm.n, round(float(arm.mass_matrix(np.zeros(1))[0, 0]), 12)
    (1, 2.0)
    """

    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    g: float = 9.8

    def __post_init__(self) -> None:
        links, joints = tuple(self.links), tuple(self.joints)
        if not links:
            raise ParameterError("an arm needs at least one link, got none")
        if len(links) > MAX_LINKS:
            raise ParameterError(
                f"an arm may have at most {MAX_LINKS} links, got {len(links)}"
            )
        if len(joints) != len(links):
            raise ParameterError(
                f"an arm needs one joint per link: {len(links)} links, {len(joints)} joints"
            )
        for i, link in enumerate(links):
            if not isinstance(link, Link):
                raise ParameterError(f"links[{i}] must be a Link, got {link!r}")
        for i, joint in enumerate(joints):
            if not isinstance(joint, Joint):
                raise ParameterError(f"joints[{i}] must be a Joint, got {joint!r}")
        object.__setattr__(self, "links", links)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "g", non_negative("g", self.g))
        H, G, Ic = self.dynamics_coefficients()
        scale = max(float(np.max(np.abs(H))), float(np.max(Ic)), 1e-300)
        if not (np.all(np.isfinite(H)) and np.all(np.isfinite(G)) and np.isfinite(scale)
                and scale < 1e150):
            raise ParameterError(
                "links: mass × length² overflows (the inertia constants are not finite or "
                "exceed 1e150 kg·m²); give masses in kg and lengths in m"
            )
        if not self.g * float(np.max(np.abs(G))) < 1e150:
            raise ParameterError("links: the gravity torques m·g·length exceed 1e150 N·m")

    @classmethod
    def from_single_link(cls, p: PlantParameters) -> ArmParameters:
        """The one-link arm with the same (3)-(4) as ``p``: ``M = J``, gravity ``mgL sin q``.

        A link with ``J < mL²`` cannot be a rigid body of mass m with its centre
        at L; it is represented by a point mass ``(mL)²/J`` at ``J/(mL)``, which
        has the same ``mL`` and ``J``.
        """
        if p.m * p.L**2 <= p.J:
            link = Link(mass=p.m, length=p.L, com=p.L, inertia=p.J - p.m * p.L**2)
        else:
            moment = p.m * p.L
            link = Link(mass=moment**2 / p.J, length=p.L, com=p.J / moment, inertia=0.0)
        return cls((link,), (Joint(stiffness=p.K, rotor_inertia=p.I),), g=p.g)

    @property
    def n(self) -> int:
        """Number of links (and joints)."""
        return len(self.links)

    @property
    def stiffness(self) -> Array:
        """Joint stiffnesses K, N·m/rad, shape (n,)."""
        return np.array([j.stiffness for j in self.joints])

    @property
    def rotor_inertia(self) -> Array:
        """Rotor inertias I, kg·m², shape (n,)."""
        return np.array([j.rotor_inertia for j in self.joints])

    def dynamics_coefficients(self) -> tuple[Array, Array, Array]:
        """``(H, G, Ic)``: the constants of the model in absolute link angles.

        With ``φ_k = q_1 + … + q_k`` and ``a_ik`` the lever of link k's angle on
        link i's centre of mass (``l_k`` for k < i, ``com_i`` for k = i),
        ``T = ½ Σ H_kn cos(φ_k − φ_n) φ̇_k φ̇_n + ½ Σ Ic_k φ̇_k²`` with
        ``H_kn = Σ_i m_i a_ik a_in`` (kg·m²), and ``V = −g Σ G_k cos φ_k`` with
        ``G_k = Σ_i m_i a_ik`` (kg·m).
        """
        n = self.n
        lever = np.zeros((n, n))
        for i, link in enumerate(self.links):
            lever[i, :i] = [self.links[k].length for k in range(i)]
            lever[i, i] = link.com
        mass = np.array([link.mass for link in self.links])
        H = lever.T @ (mass[:, None] * lever)
        G = lever.T @ mass
        Ic = np.array([link.inertia for link in self.links])
        return H, G, Ic

    def mass_matrix(self, q: Array) -> Array:
        """``M(q)``, kg·m², shape (n, n), at joint angles ``q`` (rad)."""
        from .arm_dynamics import mass_matrix

        H, _, Ic = self.dynamics_coefficients()
        return mass_matrix(np.asarray(q, dtype=float), H, Ic)

    def spring_frequency(self) -> float:
        """``max_i √(K_i/I_i + K_i/M_ii(0))``, rad/s: the fastest joint mode of the
        straight arm; integration steps must resolve it."""
        M0 = self.mass_matrix(np.zeros(self.n))
        return max(
            math.sqrt(j.stiffness / j.rotor_inertia + j.stiffness / M0[i, i])
            for i, j in enumerate(self.joints)
        )

    def as_dict(self) -> dict[str, object]:
        """The parameters as plain data (for reports and JSON)."""
        return {
            "links": [{f: getattr(link, f) for f in LINK_FIELDS} for link in self.links],
            "joints": [{f: getattr(joint, f) for f in JOINT_FIELDS} for joint in self.joints],
            "g": self.g,
        }


@dataclass(frozen=True)
class ArmPerturbation:
    """Relative perturbations turning the nominal arm into the true one, ``p̂ = (1 + δ) p``.

    Parameters
    ----------
    links : sequence of mapping
        Per link, fractions keyed by :data:`LINK_FIELDS`; one mapping applies to
        every link, otherwise one per link. Missing keys are 0.
    joints : sequence of mapping
        Per joint, fractions keyed by :data:`JOINT_FIELDS`, read as ``links``.
    """

    links: tuple[Mapping[str, float], ...] = ()
    joints: tuple[Mapping[str, float], ...] = ()

    def __post_init__(self) -> None:
        for what, tables, fields in (
            ("links", self.links, LINK_FIELDS),
            ("joints", self.joints, JOINT_FIELDS),
        ):
            checked = []
            for i, table in enumerate(tables):
                unknown = sorted(set(table) - set(fields))
                if unknown:
                    raise ParameterError(
                        f"perturbation.{what}[{i}] has unknown key(s) {', '.join(unknown)}; "
                        f"allowed: {', '.join(fields)}"
                    )
                checked.append(
                    {k: finite(f"perturbation.{what}[{i}].{k}", v) for k, v in table.items()}
                )
            object.__setattr__(self, what, tuple(checked))

    @classmethod
    def uniform(cls, fraction: float) -> ArmPerturbation:
        """Every link and joint parameter scaled by ``1 + fraction``."""
        return cls(
            links=({f: fraction for f in LINK_FIELDS},),
            joints=({f: fraction for f in JOINT_FIELDS},),
        )

    def apply(self, nominal: ArmParameters) -> ArmParameters:
        """The perturbed arm; g is not perturbed."""
        try:
            links = [
                Link(**_scaled(link, LINK_FIELDS, _table(self.links, i, nominal.n, "links")))
                for i, link in enumerate(nominal.links)
            ]
            joints = [
                Joint(**_scaled(joint, JOINT_FIELDS,
                                _table(self.joints, i, nominal.n, "joints")))
                for i, joint in enumerate(nominal.joints)
            ]
        except ParameterError as exc:
            raise ParameterError(f"the perturbed arm is not physical: {exc}") from None
        return ArmParameters(tuple(links), tuple(joints), g=nominal.g)


def _table(
    tables: Sequence[Mapping[str, float]], i: int, n: int, what: str
) -> Mapping[str, float]:
    if not tables:
        return {}
    if len(tables) == 1:
        return tables[0]
    if len(tables) != n:
        raise ParameterError(
            f"perturbation.{what} must hold 1 table (for all) or {n} (one each), "
            f"got {len(tables)}"
        )
    return tables[i]


def _scaled(part: object, fields: Sequence[str], table: Mapping[str, float]) -> dict[str, float]:
    return {f: getattr(part, f) * (1.0 + table.get(f, 0.0)) for f in fields}
