"""EID design for an n-link arm: one error chain per joint, designed as in (17)-(44).

The arm's converter (:mod:`flexjoint.control.arm_eid`) leaves, per joint i,
``e_i⁽⁴⁾ = −D_i ë_i + u_e,i + δ_i`` with ``D_i = K_i / M_ii(0)`` (the nominal
joint stiffness over the inertia joint i sees with the arm straight). That is
the paper's error system (17) with ``J = M_ii(0)``, so each chain gets the
paper's observer (23), feedback (44), filter (40) and certificate (45)-(47);
the converter's mismatch with the true arm (parameters, coupling through the
estimated derivatives, disturbances) is each chain's equivalent disturbance.
For one link ``M_11(0) = J``: the design is the paper's, to the bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..model.arm import ArmParameters
from ..model.params import PlantParameters
from .certificate import StabilityCertificate
from .eid import EIDDesign, EIDSettings


def chain_plant(arm: ArmParameters, joint: int) -> PlantParameters:
    """The single-link model whose error system (17) is joint ``joint``'s chain.

    ``J = M_ii(0)``, ``K`` and ``I`` of the joint; ``m`` and ``L`` are the mass
    outboard of the joint and the lever of its gravity moment with the arm
    straight (they enter reports only, not the chain's gains).
    """
    _, G, _ = arm.dynamics_coefficients()
    M0 = arm.mass_matrix(np.zeros(arm.n))
    mass = sum(link.mass for link in arm.links[joint:])
    moment = float(G[joint:].sum())
    j = arm.joints[joint]
    return PlantParameters(
        m=mass,
        L=moment / mass if moment > 0.0 else arm.links[joint].length,
        I=j.rotor_inertia,
        J=float(M0[joint, joint]),
        K=j.stiffness,
        g=arm.g,
    )


@dataclass(frozen=True, eq=False)
class ArmEIDDesign:
    """Per-joint EID designs of an arm.

    Attributes
    ----------
    nominal : ArmParameters
        The model the design and the converter use.
    chains : tuple of EIDDesign
        Joint i's design, on :func:`chain_plant` ``(nominal, i)``.
    decoupling : ndarray, shape (n,)
        ``D_i = K_i / M_ii(0)``, 1/s²: the ``−A[3, 2]`` of each chain (17).
    """

    nominal: ArmParameters
    chains: tuple[EIDDesign, ...]
    decoupling: NDArray[np.float64] = field(repr=False)

    @classmethod
    def from_settings(
        cls, nominal: ArmParameters, settings: EIDSettings | Sequence[EIDSettings]
    ) -> ArmEIDDesign:
        """Design every chain, with one ``settings`` for all joints or one per joint."""
        per_joint = [settings] * nominal.n if isinstance(settings, EIDSettings) else list(settings)
        if len(per_joint) != nominal.n:
            raise ParameterError(
                f"controller settings: give one table for all joints or {nominal.n} "
                f"(one per joint), got {len(per_joint)}"
            )
        chains = tuple(
            EIDDesign.from_settings(chain_plant(nominal, i), s) for i, s in enumerate(per_joint)
        )
        decoupling = np.array([c.nominal.K / c.nominal.J for c in chains])
        return cls(nominal=nominal, chains=chains, decoupling=decoupling)

    @property
    def certificates(self) -> tuple[StabilityCertificate, ...]:
        """Conditions (45)-(47) per chain."""
        return tuple(chain.certificate for chain in self.chains)

    @property
    def certified(self) -> bool:
        """Whether every chain passes conditions 1) and 2)."""
        return all(c.certified for c in self.certificates)
