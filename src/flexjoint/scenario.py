"""Scenarios: a plant, its uncertainty, a reference and a controller, as data.

A scenario is a frozen :class:`Scenario`, loaded from a TOML file (the paper
presets ship in ``flexjoint/scenarios``) or built in Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from ._schema import describe
from ._validation import non_negative, positive
from .control.digital import DigitalSettings
from .control.registry import DesignContext, controller_names, eid_observer_design, entry_for
from .design.cache import eid_design, loop_certificate
from .design.certificate import StabilityCertificate
from .design.eid import EIDDesign, EIDSettings
from .design.kalman import KalmanWeights
from .design.observer_eid import (
    LoopCheck,
    ObserverCertificate,
    ObserverEIDDesign,
    ObserverEIDSettings,
)
from .errors import ScenarioError
from .model.actuator import ActuatorDynamics
from .model.arm import ArmParameters, ArmPerturbation
from .model.disturbance import Disturbances
from .model.params import Perturbation, PlantParameters
from .model.plant import InitialState
from .model.sensors import SensorModel
from .model.uncertainty import ArmBox, UncertaintySet
from .reference import Reference, first_time_beyond, reference_beyond_message
from .scenario_joints import joint_fields
from .solver import SolverOptions
from .specification import Specification

if TYPE_CHECKING:
    from .control.arm_loop_check import CoupledLoopVerdict
    from .design.arm_eid import ArmEIDDesign


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop simulation needs, as data; equal scenarios compare equal.

    Only the plant, the reference and the controller are required:

    >>> import flexjoint
    >>> scenario = flexjoint.Scenario(
    ...     plant=flexjoint.PlantParameters(m=2.0, L=1.0, I=2.0, J=0.5, K=10.0),
    ...     reference=flexjoint.SetPoint(1.57),
    ...     controller=flexjoint.PDSettings(),
    ... )
    >>> flexjoint.simulate(scenario).status
    <Status.OK: 'ok'>

    One type serves a single link (the paper's joint, n = 1) and an n-link arm: the
    plant's type decides (:attr:`is_arm`). On an arm the per-joint fields
    (``reference``, ``initial_state``, ``disturbances``, ``controller``) hold one entry
    per joint, base first; a single entry applies to every joint. The joint-axis views
    (:attr:`n`, :attr:`references`, :attr:`initial_states`, :attr:`joint_disturbances`,
    :attr:`arm`, :attr:`true_arm`) read the same for both.

    Parameters
    ----------
    plant : PlantParameters or ArmParameters
        The nominal model the controller is designed from (``[plant]``, or an arm file's
        ``[[links]]`` and ``[joint]``).
    reference : Reference or tuple of Reference
        Desired link angle q_d(t); one per joint on an arm.
    controller : settings of a registered controller
        The controller and its design choices (``[controller] type``):
        :class:`~flexjoint.design.eid.EIDSettings`, ``ObserverEIDSettings`` or a
        baseline's settings (:mod:`flexjoint.control.registry`); on an arm EID settings,
        one per joint.
    name : str
        Short identifier.
    perturbation : Perturbation or ArmPerturbation
        Turns ``plant`` into the true plant (5)-(6); none by default.
    initial_state : InitialState or tuple of InitialState
        True plant state at t = 0; at rest at zero by default.
    disturbances : Disturbances or tuple of Disturbances
        ε1, ε2 of (4); none by default.
    duration : float
        Simulated time, s (> 0).
    output_step : float
        Spacing of the returned samples, s (> 0, <= duration).
    torque_limit : float
        Actuator saturation |τ| <= torque_limit, N·m (> 0; ``inf`` for none); per joint
        on an arm.
    allow_uncertified : bool
        Simulate even if the stability certificate fails.
    solver : SolverOptions
    description : str
    metrics_after : float
        Start of the window of "after" metrics (max |e| after, RMS error), s.
    settling_band : float
        Relative band of the settling time (0.02 = 2 %).
    digital : DigitalSettings or None
        Run the controller as a digital loop in the sampled-data engine
        (``[controller] sample_time`` and companions); ``None`` for the
        continuous controller.
    sensor : SensorModel
        Encoders read by a digital controller (``[sensor]``); exact by default; every
        joint's two on an arm.
    actuator : ActuatorDynamics
        Rate limit and motor lag (``[actuator]``) of a digital loop; an arm's takes its
        DC motor only.
    uncertainty : UncertaintySet, ArmBox or None
        The box a Monte Carlo study draws true plants from (``[uncertainty]``).
    specification : Specification
        What a run must achieve to meet the specification (``[specification]``); every
        joint on an arm.
    derivatives : KalmanWeights or None
        An arm's tracker chains read Kalman filters of these weights instead of the
        tracker (``[controller] derivatives = "kalman"``); arms only.
    """

    plant: PlantParameters | ArmParameters
    reference: Reference | tuple[Reference, ...]
    controller: Any
    name: str = "scenario"
    perturbation: Perturbation | ArmPerturbation = field(default_factory=Perturbation)
    initial_state: InitialState | tuple[InitialState, ...] = field(default_factory=InitialState)
    disturbances: Disturbances | tuple[Disturbances, ...] = field(default_factory=Disturbances)
    duration: float = 20.0
    output_step: float = 1e-3
    torque_limit: float = math.inf
    allow_uncertified: bool = False
    solver: SolverOptions = field(default_factory=SolverOptions)
    description: str = ""
    metrics_after: float = 5.0
    settling_band: float = 0.02
    digital: DigitalSettings | None = None
    sensor: SensorModel = field(default_factory=SensorModel)
    actuator: ActuatorDynamics = field(default_factory=ActuatorDynamics)
    uncertainty: UncertaintySet | ArmBox | None = None
    specification: Specification = field(default_factory=Specification)
    derivatives: KalmanWeights | None = None

    def __post_init__(self) -> None:
        if isinstance(self.plant, ArmParameters):
            if self.perturbation == Perturbation():
                object.__setattr__(self, "perturbation", ArmPerturbation())
            for key, value in joint_fields(self.plant, vars(self)).items():
                object.__setattr__(self, key, value)
        self._check_types()
        object.__setattr__(self, "duration", positive("duration", self.duration))
        object.__setattr__(self, "output_step", positive("output_step", self.output_step))
        if self.output_step > self.duration:
            raise ScenarioError(
                f"output_step must be <= duration ({self.duration:g} s), got {self.output_step!r}"
            )
        if not (isinstance(self.torque_limit, (int, float)) and self.torque_limit > 0):
            raise ScenarioError(
                f"actuator.torque_limit must be > 0 (inf for none), got {self.torque_limit!r}"
            )
        if not 0 < self.settling_band < 1:
            raise ScenarioError(
                f"metrics.settling_band must lie in (0, 1), got {self.settling_band!r}"
            )
        object.__setattr__(self, "metrics_after", non_negative("metrics.after", self.metrics_after))
        if self.is_arm:
            self.true_arm  # noqa: B018 - a perturbation that makes a parameter <= 0 fails here
        bound = self.solver.state_bound
        for i, (initial, reference) in enumerate(
            zip(self.initial_states, self.references, strict=True)
        ):
            at = f"[{i}]" if self.is_arm else ""
            for key, value in zip(
                ("q", "theta", "q_dot", "theta_dot"), initial.as_array(), strict=True
            ):
                if abs(value) > bound:
                    raise ScenarioError(
                        f"initial_state{at}.{key} = {value:g} lies beyond solver.state_bound "
                        f"({bound:g}): the run would stop at once"
                    )
            beyond = first_time_beyond(reference, self.duration, bound)
            if beyond is not None:
                raise ScenarioError(
                    reference_beyond_message(f"reference{at}", reference, beyond, bound)
                )

    def __hash__(self) -> int:
        # an arm's perturbation and box hold mappings: hashed by what identifies a scenario
        return hash((self.name, self.plant, self.reference, self.controller, self.duration))

    def _check_types(self) -> None:
        """Each part of its type, as the scenario-file reader checks (the field named)."""
        arm = self.is_arm
        parts: dict[str, type | tuple[type, ...]] = {
            "solver": SolverOptions,
            "sensor": SensorModel,
            "actuator": ActuatorDynamics,
            "specification": Specification,
            "digital": (DigitalSettings, type(None)),
            "derivatives": (KalmanWeights, type(None)),
            "name": str,
            "description": str,
            "allow_uncertified": bool,
        }
        if not arm:
            parts |= {
                "plant": (PlantParameters, ArmParameters),
                "reference": Reference,
                "perturbation": Perturbation,
                "initial_state": InitialState,
                "disturbances": Disturbances,
                "uncertainty": (UncertaintySet, type(None)),
            }
        for name, kind in parts.items():
            value = getattr(self, name)
            if not isinstance(value, kind):
                names = " or ".join(
                    k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,))
                ).replace("NoneType", "None")
                raise ScenarioError(f"Scenario.{name} must be {names}, got {describe(value)}")
        for name in ("duration", "output_step", "torque_limit", "metrics_after", "settling_band"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ScenarioError(f"Scenario.{name} must be a number, got {describe(value)}")
        if arm:
            return
        if self.derivatives is not None:
            raise ScenarioError(
                "Scenario.derivatives (Kalman derivatives per chain) belongs to an arm's "
                "tracker chains; a single link's Kalman estimator is ObserverEIDSettings"
            )
        try:
            entry_for(self.controller)
        except ScenarioError:
            raise ScenarioError(
                "Scenario.controller must be the settings of a registered controller "
                f"({', '.join(controller_names())}), e.g. flexjoint.EIDSettings(...) or "
                f"flexjoint.PDSettings(), got {describe(self.controller)}"
            ) from None

    @property
    def is_arm(self) -> bool:
        """Whether the plant is an n-link arm (:class:`~flexjoint.model.arm.ArmParameters`,
        a file with ``[[links]]``), run by the arm engines; a single link's
        :class:`~flexjoint.model.params.PlantParameters` runs the paper's engines."""
        return isinstance(self.plant, ArmParameters)

    @property
    def n(self) -> int:
        """Number of joints (1 for a single link)."""
        return self.plant.n if isinstance(self.plant, ArmParameters) else 1

    @property
    def references(self) -> tuple[Reference, ...]:
        """One reference per joint."""
        ref = self.reference
        return ref if isinstance(ref, tuple) else (ref,)

    @property
    def initial_states(self) -> tuple[InitialState, ...]:
        """One initial state per joint."""
        x0 = self.initial_state
        return x0 if isinstance(x0, tuple) else (x0,)

    @property
    def joint_disturbances(self) -> tuple[Disturbances, ...]:
        """One set of disturbances per joint."""
        d = self.disturbances
        return d if isinstance(d, tuple) else (d,)

    @property
    def sample_time(self) -> float | None:
        """Ts of the digital loop, s, or ``None`` for a continuous loop."""
        return None if self.digital is None else self.digital.sample_time

    @property
    def arm(self) -> ArmParameters:
        """The nominal model as an arm: the plant of an arm scenario, the one-link arm
        of a single link's (:meth:`ArmParameters.from_single_link`)."""
        plant = self.plant
        return plant if isinstance(plant, ArmParameters) else ArmParameters.from_single_link(plant)

    @cached_property
    def true_arm(self) -> ArmParameters:
        """The perturbed arm the runs integrate (for a single link, its one-link arm)."""
        if isinstance(self.plant, PlantParameters):
            return ArmParameters.from_single_link(self.true_plant)
        assert isinstance(self.perturbation, ArmPerturbation)
        return self.perturbation.apply(self.plant)

    @property
    def arm_box(self) -> ArmBox:
        """An arm's Monte Carlo box (:class:`~flexjoint.model.uncertainty.ArmBox`: ±
        relative fraction per key, drawn independently for every link and joint; empty
        without ``[uncertainty]``).

        Raises
        ------
        ScenarioError
            For a single link, whose box is the :class:`UncertaintySet` in ``uncertainty``.
        """
        box = self.uncertainty
        if not self.is_arm:
            raise ScenarioError(
                f"{self.name} is a single link: its box is Scenario.uncertainty (an "
                "UncertaintySet)"
            )
        assert box is None or isinstance(box, ArmBox)
        return ArmBox((), self.n) if box is None else box

    @property
    def uncertainty_set(self) -> UncertaintySet | None:
        """A single link's Monte Carlo box (``uncertainty``); an arm's is :attr:`arm_box`."""
        box = self.uncertainty
        if self.is_arm:
            raise ScenarioError(
                f"{self.name} is an arm of {self.n} joints: its box is Scenario.arm_box"
            )
        assert box is None or isinstance(box, UncertaintySet)
        return box

    @cached_property
    def arm_design(self) -> ArmEIDDesign:
        """Per-joint EID designs on the nominal arm (arms only)."""
        from .design.arm_eid import ArmEIDDesign

        return ArmEIDDesign.from_settings(self.arm, self.controller, self.references,
                                          self.derivatives)

    @cached_property
    def coupled_check(self) -> CoupledLoopVerdict:
        """An arm's coupled loop: local stability along the references
        (:mod:`flexjoint.control.arm_loop_check`)."""
        from .control.arm_eid import arm_eid_controller
        from .control.arm_loop_check import check_coupled_loop

        return check_coupled_loop(arm_eid_controller(self.arm_design), self.arm,
                                  self.references, self.duration)

    @cached_property
    def refusal(self) -> str | None:
        """Why an arm's EID design may not run (a chain's certificate or the coupled
        loop), or None."""
        certificates: tuple[StabilityCertificate | ObserverCertificate, ...] = (
            self.arm_design.certificates
        )
        reasons = [
            f"joint {i + 1}: {'; '.join(c.failures())}"
            for i, c in enumerate(certificates)
            if not c.certified
        ]
        verdict = self.coupled_check
        if verdict.unworkable:
            reasons.append(
                f"the coupled loop is unstable at {verdict.unstable_fraction:.0%} of the "
                f"checked points (largest real part {verdict.largest_real_part:+.3g} 1/s at "
                f"t = {verdict.time:g} s)"
            )
        return f"{self.name}: " + "; ".join(reasons) if reasons else None

    @property
    def nominal(self) -> PlantParameters:
        """A single link's nominal model, the controller is designed from (the ``plant``
        field); an arm's is :attr:`arm`."""
        return self._link(self.plant, "arm")

    @cached_property
    def true_plant(self) -> PlantParameters:
        """A single link's perturbed parameters the simulation uses, e.g. (48); an arm's
        are :attr:`true_arm`."""
        plant = self._link(self.plant, "true_arm")
        assert isinstance(self.perturbation, Perturbation)
        return self.perturbation.apply(plant)

    def _link(self, plant: PlantParameters | ArmParameters, instead: str) -> PlantParameters:
        if not isinstance(plant, PlantParameters):
            raise ScenarioError(
                f"{self.name} is an arm of {self.n} joints: its model is Scenario.{instead}"
            )
        return plant

    @property
    def design(self) -> EIDDesign | ObserverEIDDesign:
        """The EID design from the nominal model; ``.certificate`` holds (45)-(47)
        (``estimator = "tracker"``) or the loop check of the Kalman estimator.
        Designs are remembered by value (:mod:`flexjoint.design.cache`). An arm's
        per-joint designs are :attr:`arm_design`.

        Raises
        ------
        ScenarioError
            If the scenario's controller is not EID, or the plant is an arm.
        """
        if not isinstance(self.plant, PlantParameters):
            raise ScenarioError(
                f"{self.name} is an arm of {self.n} joints: its per-joint EID designs are "
                "Scenario.arm_design"
            )
        if isinstance(self.controller, ObserverEIDSettings):
            return eid_observer_design(self.plant, self.controller, self.design_context)
        if not isinstance(self.controller, EIDSettings):
            raise ScenarioError(
                f"scenario {self.name!r} uses controller type {self.controller.type!r}; "
                "the EID design and its certificate need type 'eid'"
            )
        return eid_design(self.plant, self.controller)

    @property
    def certificate(self) -> StabilityCertificate | ObserverCertificate:
        """The certificate of the EID design: (45)-(47) for the tracker, the loop check
        at the scenario's sample time for the Kalman estimator."""
        design = self.design
        if isinstance(design, ObserverEIDDesign):
            return loop_certificate(design, self.loop_check)
        return design.certificate

    @property
    def loop_check(self) -> LoopCheck:
        """Where an observer design's certificate checks the loop: the scenario's
        sample time and delay, at the set-point or along the reference."""
        self._link(self.plant, "arm_design")  # an arm's chains check their own loops
        settings = self.controller
        angle = getattr(settings, "linearization_angle", None)
        if angle is not None:
            angles: tuple[float, ...] = (float(angle),)
        else:
            q_d = self.references[0].evaluate(np.linspace(0.0, self.duration, 201))[0]
            spread = float(np.ptp(q_d))
            angles = (float(q_d[-1]),) if spread < 1e-9 else tuple(map(float, q_d))
        digital = self.digital
        return LoopCheck(
            sample_time=None if digital is None else digital.sample_time,
            computation_delay=False if digital is None else digital.computation_delay,
            angles=angles,
        )

    @cached_property
    def design_context(self) -> DesignContext:
        """Where the controller's loop runs, for the registry's builders: the digital
        loop's sample time and, for an observer design without ``linearization_angle``,
        the angle where ``cos q_d`` takes its mean over the first
        :data:`LINEARIZATION_HORIZON` s (a fixed horizon, so that the design does not
        change with the run's length)."""
        angle = None
        if (isinstance(self.controller, ObserverEIDSettings)
                and self.controller.linearization_angle is None):
            q_d = self.references[0].evaluate(np.linspace(0.0, LINEARIZATION_HORIZON, 2001))[0]
            angle = float(np.arccos(np.clip(np.mean(np.cos(q_d)), -1.0, 1.0)))
        return DesignContext(
            noise_sample_time=None if self.digital is None else self.digital.sample_time,
            linearization_angle=angle,
            name=self.name,
        )


LINEARIZATION_HORIZON = 20.0
"""Horizon, s: an observer design without ``linearization_angle`` is linearised
where ``cos q_d`` takes its mean over ``[0, LINEARIZATION_HORIZON]``."""
