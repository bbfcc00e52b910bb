"""An arm scenario: an n-link flexible-joint arm, its per-joint signals and its EID design.

The data only; files are read by :mod:`flexjoint.arm_scenario_toml`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

from ._validation import finite, in_range, non_negative, positive
from .control.arm_eid import arm_eid_controller
from .control.arm_loop_check import CoupledLoopVerdict, check_coupled_loop
from .control.discretize import Discretization
from .design.arm_eid import ArmEIDDesign
from .design.certificate import StabilityCertificate
from .design.eid import EIDSettings
from .design.kalman import KalmanWeights
from .design.observer_eid import ObserverCertificate, ObserverEIDSettings
from .errors import ParameterError
from .model.actuator import DCMotor
from .model.arm import JOINT_FIELDS, LINK_FIELDS, ArmParameters, ArmPerturbation
from .model.disturbance import Disturbances
from .model.plant import InitialState
from .model.sensors import SensorModel
from .reference import Reference, first_time_beyond, reference_beyond_message
from .specification import Specification

UNCERTAIN_FIELDS = LINK_FIELDS + JOINT_FIELDS
"""Parameters a Monte Carlo box can draw, for every link and joint."""


@dataclass(frozen=True)
class ArmScenario:
    """Everything one arm run needs; equal scenarios compare equal, as single-link ones do.

    Parameters
    ----------
    name, description : str
    nominal : ArmParameters
        The model the controller is designed from.
    perturbation : ArmPerturbation
        Nominal → true arm.
    references, disturbances, initial_state : tuple
        One per joint.
    controller : tuple of EIDSettings or ObserverEIDSettings
        One per joint (the same object repeated for a shared table); the Kalman
        estimator needs ``kalman.sample_time``.
    derivatives : KalmanWeights or None
        With tracker settings: Kalman filters of these weights give each chain's
        derivatives instead of the tracker (:mod:`flexjoint.control.arm_kalman`).
    sample_time : float or None
        Ts of the digital loop, s, when the scenario runs one (``None``: continuous).
    computation_delay : bool
        The digital loop's torque acts one sample late.
    discretization : Discretization or None
        How the digital loop discretises the linear parts (``None``: the first of
        foh, tustin and zoh whose sampled loop works).
    sensor : SensorModel
        Every joint's two encoders (each joint's random parts seeded ``seed + i``);
        applied by the digital loop only.
    duration, output_step : float
        s.
    step : float or None
        RK4 step, s; None picks it from the controller's fastest mode.
    torque_limit : float
        Per-joint limit, N·m (inf for none).
    metrics_after, settling_band : float
        As in the single-link scenarios.
    specification : Specification
        Per joint: every joint must meet it.
    uncertainty : mapping
        Monte Carlo box: ± relative fraction per :data:`UNCERTAIN_FIELDS` key,
        drawn independently for every link and joint.
    state_bound : float
        A run stops as diverged beyond this (rad, rad/s).
    """

    name: str
    nominal: ArmParameters
    references: tuple[Reference, ...]
    controller: tuple[EIDSettings | ObserverEIDSettings, ...]
    perturbation: ArmPerturbation = field(default_factory=ArmPerturbation)
    derivatives: KalmanWeights | None = None
    sample_time: float | None = None
    computation_delay: bool = False
    discretization: Discretization | None = None
    sensor: SensorModel = field(default_factory=SensorModel)
    disturbances: tuple[Disturbances, ...] = ()
    initial_state: tuple[InitialState, ...] = ()
    description: str = ""
    duration: float = 20.0
    output_step: float = 1e-3
    step: float | None = None
    torque_limit: float = math.inf
    metrics_after: float = 5.0
    settling_band: float = 0.02
    specification: Specification = field(default_factory=Specification)
    uncertainty: Mapping[str, float] = field(default_factory=dict)
    state_bound: float = 1e6
    motor: DCMotor | None = None

    def __post_init__(self) -> None:
        n = self.nominal.n
        if self.motor is not None and not isinstance(self.motor, DCMotor):
            raise ParameterError(f"motor must be a DCMotor or None, got {self.motor!r}")
        if not self.disturbances:
            object.__setattr__(self, "disturbances", (Disturbances(),) * n)
        if not self.initial_state:
            object.__setattr__(self, "initial_state", (InitialState(),) * n)
        for what in ("references", "disturbances", "initial_state", "controller"):
            items = tuple(getattr(self, what))
            if len(items) != n:
                raise ParameterError(
                    f"{what} must hold one entry per joint ({n} joints), got {len(items)}"
                )
            object.__setattr__(self, what, items)
        if self.derivatives is not None and not isinstance(self.derivatives, KalmanWeights):
            raise ParameterError(
                f"derivatives must be KalmanWeights or None, got {self.derivatives!r}"
            )
        if not isinstance(self.sensor, SensorModel):
            raise ParameterError(f"sensor must be a SensorModel, got {self.sensor!r}")
        if self.sample_time is not None:
            Ts = positive("controller.sample_time", self.sample_time)
            if Ts > 0.1:
                raise ParameterError(f"controller.sample_time must lie in (0, 0.1] s, got {Ts!r}")
            object.__setattr__(self, "sample_time", Ts)
        if not isinstance(self.computation_delay, bool):
            raise ParameterError(
                "controller.computation_delay must be true or false, got "
                f"{self.computation_delay!r}"
            )
        if self.discretization is not None and not isinstance(self.discretization,
                                                               Discretization):
            allowed = ", ".join(m.value for m in Discretization)
            raise ParameterError(
                f"controller.discretization must be one of {allowed}, got {self.discretization!r}"
            )
        object.__setattr__(self, "duration", positive("duration", self.duration))
        object.__setattr__(self, "output_step", positive("output_step", self.output_step))
        if self.output_step > self.duration:
            raise ParameterError(
                f"output_step must be <= duration ({self.duration:g} s), got {self.output_step!r}"
            )
        if self.step is not None:
            object.__setattr__(self, "step", positive("solver.step", self.step))
        if not math.isinf(self.torque_limit):
            object.__setattr__(self, "torque_limit", positive("torque_limit", self.torque_limit))
        object.__setattr__(self, "metrics_after", non_negative("metrics.after", self.metrics_after))
        object.__setattr__(
            self, "settling_band", in_range("metrics.settling_band", self.settling_band, 1e-9, 1.0)
        )
        object.__setattr__(self, "state_bound", positive("solver.state_bound", self.state_bound))
        box = {}
        for key, value in dict(self.uncertainty).items():
            if key not in UNCERTAIN_FIELDS:
                raise ParameterError(
                    f"uncertainty.{key} is not an arm parameter; allowed: "
                    f"{', '.join(UNCERTAIN_FIELDS)}"
                )
            box[key] = in_range(f"uncertainty.{key}", finite(f"uncertainty.{key}", value),
                                0.0, 0.9)
        object.__setattr__(self, "uncertainty", box)
        self.true_arm  # noqa: B018 - a perturbation that makes a parameter <= 0 fails here
        for i, reference in enumerate(self.references):
            beyond = first_time_beyond(reference, self.duration, self.state_bound)
            if beyond is not None:
                raise ParameterError(
                    reference_beyond_message(f"reference[{i}]", reference, beyond, self.state_bound)
                )

    def __hash__(self) -> int:
        # the uncertainty box is a dict: hashed as its sorted items
        return hash((self.name, self.nominal, self.references, self.controller,
                     self.duration, tuple(sorted(self.uncertainty.items()))))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.nominal.n

    @cached_property
    def true_arm(self) -> ArmParameters:
        """The perturbed arm the runs integrate."""
        return self.perturbation.apply(self.nominal)

    @cached_property
    def design(self) -> ArmEIDDesign:
        """Per-joint EID designs on the nominal arm."""
        return ArmEIDDesign.from_settings(self.nominal, self.controller, self.references,
                                          self.derivatives)

    @cached_property
    def coupled_check(self) -> CoupledLoopVerdict:
        """The coupled loop's local stability along the references
        (:mod:`flexjoint.control.arm_loop_check`)."""
        return check_coupled_loop(arm_eid_controller(self.design), self.nominal,
                                  self.references, self.duration)

    @cached_property
    def refusal(self) -> str | None:
        """Why the EID design may not run (a chain's certificate or the coupled loop), or
        None."""
        certificates: tuple[StabilityCertificate | ObserverCertificate, ...] = (
            self.design.certificates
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
