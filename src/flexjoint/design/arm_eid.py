"""EID design for an n-link arm: one error chain per joint, designed as in (17)-(44).

The arm's converter (:mod:`flexjoint.control.arm_eid`) leaves, per joint i,
``e_i⁽⁴⁾ = −D_i ë_i + u_e,i + δ_i`` with ``D_i = K_i / M_ii(0)`` (the nominal
joint stiffness over the inertia joint i sees with the arm straight). That is
the paper's error system (17) with ``J = M_ii(0)``, so each chain gets the
paper's observer (23), feedback (44), filter (40) and certificate (45)-(47);
the converter's mismatch with the true arm (parameters, coupling through the
estimated derivatives, disturbances) is each chain's equivalent disturbance.
For one link ``M_11(0) = J``: the design is the paper's, to the bit.

With ``[controller] estimator = "observer"`` each chain gets instead the
Kalman-estimator EID of :mod:`flexjoint.design.observer_eid` on the same
single-link model, fed the joint's gravity of the measured angles (normalised
by the chain's ``mgL``, so one link reads ``sin q``) and linearised where the
mean normalised gravity stiffness ``∂g_i/∂q_i / (mgL)_i`` along the joint's
reference (first 20 s) equals ``cos q_lin``: for one link, the single-link rule.

With ``[controller] derivatives = "kalman"`` the chains are the tracker design's,
but each joint's derivatives come from a Kalman filter on its chain model
(:mod:`flexjoint.control.arm_kalman`) instead of the tracker (13); the gains are
designed here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..model.arm import ArmParameters
from ..model.arm_dynamics import inverse_dynamics
from ..model.params import PlantParameters
from ..reference import Reference
from .certificate import StabilityCertificate
from .eid import EIDDesign, EIDSettings
from .kalman import KalmanWeights, ObserverModel, kalman_gain
from .observer_eid import (
    LoopCheck,
    ObserverCertificate,
    ObserverEIDDesign,
    ObserverEIDSettings,
    observer_certificate,
)

LINEARIZATION_HORIZON = 20.0
"""s: the Kalman chains are linearised over this much of each reference (as one link)."""
CHECK_SAMPLES = 21
"""Angles along a moving reference at which a Kalman chain's loop is certified."""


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
    try:
        return PlantParameters(
            m=mass,
            L=moment / mass if moment > 0.0 else arm.links[joint].length,
            I=j.rotor_inertia,
            J=float(M0[joint, joint]),
            K=j.stiffness,
            g=arm.g,
        )
    except ParameterError as exc:  # say which joint, in the arm's own words
        raise ParameterError(
            f"joint {joint + 1} (rotor_inertia I, stiffness K; J = M_ii(0)): {exc}"
        ) from None


def gravity_stiffness(arm: ArmParameters, joint: int, q: NDArray[np.float64]) -> float:
    """``∂g_i/∂q_i / (mgL)_i`` at joint angles ``q`` (central differences, 1e-6 rad):
    the joint's own gravity stiffness over its chain's ``mgL`` (``cos q`` for one link)."""
    H, G, Ic = arm.dynamics_coefficients()
    zero = np.zeros(arm.n)
    step = np.zeros(arm.n)
    step[joint] = 1e-6
    up = inverse_dynamics(q + step, zero, zero, H, G, Ic, arm.g)[joint]
    down = inverse_dynamics(q - step, zero, zero, H, G, Ic, arm.g)[joint]
    moment = chain_plant(arm, joint).mgL
    return float((up - down) / 2e-6 / moment) if moment > 0.0 else 0.0


def linearization_angles(
    arm: ArmParameters, references: Sequence[Reference], samples: int = 2001
) -> NDArray[np.float64]:
    """Per joint, the angle whose cosine is the mean normalised gravity stiffness along the
    references over :data:`LINEARIZATION_HORIZON` (the single-link rule for one link)."""
    times = np.linspace(0.0, LINEARIZATION_HORIZON, samples)
    q = np.stack([r.evaluate(times)[0] for r in references])  # (n, samples)
    out = np.empty(arm.n)
    for i in range(arm.n):
        k = np.mean([gravity_stiffness(arm, i, q[:, t]) for t in range(samples)])
        out[i] = np.arccos(np.clip(k, -1.0, 1.0))
    return out


@dataclass(frozen=True, eq=False)
class ArmEIDDesign:
    """Per-joint EID designs of an arm.

    Attributes
    ----------
    nominal : ArmParameters
        The model the design and the converter use.
    chains : tuple of EIDDesign or ObserverEIDDesign
        Joint i's design, on :func:`chain_plant` ``(nominal, i)``.
    decoupling : ndarray, shape (n,)
        ``D_i = K_i / M_ii(0)``, 1/s²: the ``−A[3, 2]`` of each chain (17).
    check_angles : tuple of tuple of float
        Per Kalman chain, the angles its loop is certified at (empty for the tracker).
    kalman : KalmanWeights or None
        The Kalman derivative filters' weights (``derivatives = "kalman"``), else None.
    kalman_gains : tuple of ndarray
        Their gains ``L`` (7, 2) per joint (empty for the tracker).
    """

    nominal: ArmParameters
    chains: tuple[EIDDesign, ...] | tuple[ObserverEIDDesign, ...]
    decoupling: NDArray[np.float64] = field(repr=False)
    check_angles: tuple[tuple[float, ...], ...] = ()
    kalman: KalmanWeights | None = None
    kalman_gains: tuple[NDArray[np.float64], ...] = field(default=(), repr=False)

    @classmethod
    def from_settings(
        cls,
        nominal: ArmParameters,
        settings: EIDSettings | ObserverEIDSettings | Sequence[EIDSettings | ObserverEIDSettings],
        references: Sequence[Reference] = (),
        derivatives: KalmanWeights | None = None,
    ) -> ArmEIDDesign:
        """Design every chain, with one ``settings`` for all joints or one per joint.

        The Kalman estimator (``ObserverEIDSettings``) needs the joints' ``references``
        (to linearise) and ``kalman.sample_time`` (the readings' noise period).
        ``derivatives`` (tracker settings only) replaces the tracker by Kalman filters
        with these weights; its ``sample_time`` is required.
        """
        single = isinstance(settings, EIDSettings | ObserverEIDSettings)
        per_joint = [settings] * nominal.n if single else list(settings)  # type: ignore[arg-type]
        if len(per_joint) != nominal.n:
            raise ParameterError(
                f"controller settings: give one table for all joints or {nominal.n} "
                f"(one per joint), got {len(per_joint)}"
            )
        plants = [chain_plant(nominal, i) for i in range(nominal.n)]
        decoupling = np.array([p.K / p.J for p in plants])
        if all(isinstance(s, EIDSettings) for s in per_joint):
            chains = tuple(EIDDesign.from_settings(p, s) for p, s in zip(plants, per_joint,  # type: ignore[arg-type]
                                                                          strict=True))
            if derivatives is None:
                return cls(nominal=nominal, chains=chains, decoupling=decoupling)
            if derivatives.sample_time is None:
                raise ParameterError(
                    "controller.kalman.sample_time (the readings' noise period, s) is required "
                    "for Kalman derivatives"
                )
            gains = tuple(kalman_gain(ObserverModel.from_nominal(p), derivatives,
                                      derivatives.sample_time) for p in plants)
            return cls(nominal=nominal, chains=chains, decoupling=decoupling,
                       kalman=derivatives, kalman_gains=gains)
        if derivatives is not None:
            raise ParameterError(
                'controller.derivatives = "kalman" replaces the tracker: it needs the tracker '
                'estimator, not estimator = "observer"'
            )
        if not all(isinstance(s, ObserverEIDSettings) for s in per_joint):
            raise ParameterError("every joint must use the same estimator (tracker or observer)")
        if len(references) != nominal.n:
            raise ParameterError("the Kalman estimator of an arm needs one reference per joint")
        angles = linearization_angles(nominal, references)
        check = _check_angles(nominal, references)
        observers = []
        for i, (plant, s) in enumerate(zip(plants, per_joint, strict=True)):
            assert isinstance(s, ObserverEIDSettings)
            if s.kalman.sample_time is None:
                raise ParameterError(
                    "controller.kalman.sample_time (the readings' noise period, s) is required "
                    "for the Kalman estimator of an arm"
                )
            angle = s.linearization_angle if s.linearization_angle is not None else angles[i]
            observers.append(ObserverEIDDesign.from_settings(plant, s, s.kalman.sample_time,
                                                             float(angle)))
        return cls(nominal=nominal, chains=tuple(observers), decoupling=decoupling,
                   check_angles=check)

    @property
    def estimator(self) -> str:
        """``"tracker"`` or ``"observer"`` (the Kalman estimator)."""
        return "observer" if isinstance(self.chains[0], ObserverEIDDesign) else "tracker"

    @property
    def derivatives(self) -> str:
        """Where the tracker chains' derivatives come from: ``"tracker"`` (13) or
        ``"kalman"``."""
        return "kalman" if self.kalman is not None else "tracker"

    @cached_property
    def certificates(self) -> tuple[StabilityCertificate, ...] | tuple[ObserverCertificate, ...]:
        """Conditions (45)-(47) per chain, or each Kalman chain's loop check on its own
        single-link model along its reference."""
        if self.estimator == "tracker":
            return tuple(chain.certificate for chain in self.chains)  # type: ignore[union-attr]
        return tuple(
            observer_certificate(chain, LoopCheck(None, False, angles))  # type: ignore[arg-type]
            for chain, angles in zip(self.chains, self.check_angles, strict=True)
        )

    @property
    def certified(self) -> bool:
        """Whether every chain passes conditions 1) and 2)."""
        return all(c.certified for c in self.certificates)


def _check_angles(
    arm: ArmParameters, references: Sequence[Reference]
) -> tuple[tuple[float, ...], ...]:
    """Per joint, the equivalent angles ``arccos`` of the normalised gravity stiffness at
    :data:`CHECK_SAMPLES` points of the references over the horizon."""
    times = np.linspace(0.0, LINEARIZATION_HORIZON, CHECK_SAMPLES)
    q = np.stack([r.evaluate(times)[0] for r in references])
    return tuple(
        tuple(float(np.arccos(np.clip(gravity_stiffness(arm, i, q[:, t]), -1.0, 1.0)))
              for t in range(CHECK_SAMPLES))
        for i in range(arm.n)
    )
