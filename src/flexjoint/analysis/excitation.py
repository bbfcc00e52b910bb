"""An identification experiment for a single-link rig: a motor-angle PD that follows a
multisine (``flexjoint excite``).

The PD is Tomei's (:mod:`flexjoint.control.baselines.pd`, gravity compensated) with
gains from one bandwidth ω on the rigid joint, ``k_p = (I + J) ω²``,
``k_d = 2 (I + J) ω``, starting at the spring mode ``ω_s = sqrt(K (1/J + 1/I))`` of
the nominal model and halved until the loop at the plant input keeps
:data:`MIN_PHASE_MARGIN` (python-control's margins, :mod:`flexjoint.analysis.margins`).
The reference is a :class:`~flexjoint.reference.Multisine` of :data:`TONES`
log-spaced tones from two periods of the log up to :data:`BAND_TOP` times the spring mode
(the mode makes K visible in ``q − θ``, the slow tones make gravity visible in
``sin q``), its RMS lowered until the nominal plant's run keeps ``|τ|`` within
:data:`TORQUE_SHARE` of the torque limit and ``|q − q0|`` within :data:`ANGLE_RANGE`.
The regressor's condition number of that run is what :func:`identify` will check.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..control.baselines.pd import PDSettings
from ..errors import ParameterError
from ..reference import Multisine
from ..scenario import Scenario
from ..sim.dispatch import simulate
from ..sim.result import SimulationResult
from .identify import CONDITION_LIMIT, regressor_condition
from .log_file import RigLog
from .margins import InputMargins, input_margins

MIN_PHASE_MARGIN = 45.0
"""deg: the experiment's PD keeps at least this at the plant input."""
TONES = 8
BAND_TOP = 1.5
"""The highest tone over the spring mode: above it the motor must shake the spring
hard (a 0.01 rad RMS multisine up to 3 ω_s needs 24 N·m on position-4096's model,
up to 1.5 ω_s 0.1 rad RMS needs 11 N·m)."""
TORQUE_SHARE = 0.8
"""Of the scenario's torque limit the experiment may use on the nominal plant."""
ANGLE_RANGE = math.pi / 2
"""rad: the link stays within this of the reference's offset on the nominal plant."""
DEFAULT_AMPLITUDE = 0.3
"""rad RMS of the reference, before the limits lower it."""
FADE_IN = 2.0
"""s: the reference's fade-in, so the experiment starts at rest."""
DERIVATIVE_FILTER = 0.01
"""s: the PD's derivative filter time constant."""


@dataclass(frozen=True, eq=False)
class Experiment:
    """The designed experiment: its scenario, its PD's margins and what it excites."""

    scenario: Scenario
    pd: PDSettings
    bandwidth: float
    margins: InputMargins
    reference: Multisine
    nominal_run: SimulationResult
    condition_number: float


def design_experiment(scenario: Scenario, duration: float = 40.0,
                      amplitude: float | None = None) -> Experiment:
    """The experiment of the module docstring for ``scenario``'s nominal model.

    ``duration`` (s, 5 to 600) is the log's length; ``amplitude`` (rad RMS, > 0) the
    reference's before the limits (default :data:`DEFAULT_AMPLITUDE`).

    Raises
    ------
    ParameterError
        For a duration or amplitude out of range, no PD bandwidth with the margin,
        or an excitation whose regressor's condition number exceeds the identifier's
        limit.
    """
    if not (isinstance(duration, int | float) and 5.0 <= duration <= 600.0):
        raise ParameterError(f"--duration must lie in [5, 600] s, got {duration!r}")
    start = DEFAULT_AMPLITUDE if amplitude is None else amplitude
    if not (isinstance(start, int | float) and math.isfinite(start) and start > 0):
        raise ParameterError(f"--amplitude must be a positive number of rad, got {amplitude!r}")
    p = scenario.nominal
    spring = math.sqrt(p.K * (1.0 / p.J + 1.0 / p.I))
    offset = scenario.initial_states[0].q  # the experiment starts where the rig rests
    base = dataclasses.replace(scenario, duration=float(duration), name=f"{scenario.name}-excite")
    pd, bandwidth, margins = _pd(base, spring, offset)
    lowest = 2.0 / duration
    highest = max(lowest, BAND_TOP * spring / (2.0 * math.pi))
    level = float(start)
    for _ in range(40):
        reference = Multisine(amplitude=level, lowest=lowest, highest=highest, tones=TONES,
                              offset=offset, fade_in=FADE_IN)
        experiment = dataclasses.replace(base, reference=reference, controller=pd)
        run = simulate(_nominal(experiment))
        if run.ok and _within(run, scenario, offset):
            break
        level *= 0.8
    else:
        raise ParameterError(f"{scenario.name}: no reference amplitude keeps the experiment "
                             "within the torque limit and the angle range")
    log = RigLog(t=run.t, q=run.q, theta=run.theta, tau=run.tau, source="nominal run")
    condition = regressor_condition(log)
    if condition > CONDITION_LIMIT:
        raise ParameterError(f"{scenario.name}: the experiment's regressor has condition "
                             f"number {condition:.3g}, above {CONDITION_LIMIT:g}")
    return Experiment(scenario=experiment, pd=pd, bandwidth=bandwidth, margins=margins,
                      reference=reference, nominal_run=run, condition_number=condition)


def _pd(base: Scenario, spring: float, offset: float) -> tuple[PDSettings, float,
                                                                InputMargins]:
    from ..reference import SetPoint

    inertia = base.nominal.I + base.nominal.J
    bandwidth = spring
    for _ in range(12):
        pd = PDSettings(kp=inertia * bandwidth**2, kd=2.0 * inertia * bandwidth,
                        derivative_time_constant=DERIVATIVE_FILTER)
        held = dataclasses.replace(base, controller=pd, reference=SetPoint(offset), digital=None)
        margins = input_margins(held)
        if margins.phase_margin >= MIN_PHASE_MARGIN:
            return pd, bandwidth, margins
        bandwidth /= 2.0
    raise ParameterError(f"{base.name}: no PD bandwidth down to {bandwidth:.3g} rad/s keeps a "
                         f"{MIN_PHASE_MARGIN:g}° phase margin")


def _nominal(experiment: Scenario) -> Scenario:
    """The experiment on the nominal plant, continuous, exact angles, no disturbances."""
    from ..model.disturbance import Disturbances
    from ..model.params import Perturbation
    from ..model.sensors import SensorModel

    return dataclasses.replace(experiment, perturbation=Perturbation(), digital=None,
                               sensor=SensorModel(), disturbances=Disturbances())


def _within(run: SimulationResult, scenario: Scenario, offset: float) -> bool:
    limit = scenario.torque_limit
    torque_ok = not math.isfinite(limit) or float(np.max(np.abs(run.tau))) <= TORQUE_SHARE * limit
    return torque_ok and float(np.max(np.abs(run.q - offset))) <= ANGLE_RANGE
