"""What the tuner searches for each controller: the parameters, their ranges, and how
a point of the search becomes that controller's settings.

Every range is searched in log10. EID's are the design weights of (13), (21), (40)
and (42); a baseline's are its gains and, where it differentiates q with the tracker
(13), the tracker's γ, so that on coarse encoders it may trade speed for noise as
EID's design does. ``flexjoint tune`` searches EID, ``flexjoint compare
--tune-baselines`` every listed controller with the same tuner.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..control.baselines import ESOSettings, FLMeasurement, FLSettings, PDSettings, SMCSettings
from ..design.eid import EIDSettings
from ..design.observer_eid import ObserverEIDSettings

BOUNDS = {
    "rho": (1e3, 1e8),
    "time_constant": (2e-3, 0.2),
    "q2": (10.0, 1e5),
    "gamma": (100.0, 3000.0),
    "bandwidth": (0.5, 10.0),
}
"""Search ranges of the tracker design."""
OBSERVER_BOUNDS = {
    "link_disturbance": (1.0, 1e6),
    "motor_disturbance": (0.1, 1e5),
    "q2": (0.1, 1e4),
    "bandwidth": (1.0, 15.0),
    "time_constant": (5e-3, 0.5),
}
"""Search ranges of the Kalman-estimator design."""
TRACKER_GAMMA = (20.0, 3000.0)
"""γ of a baseline's tracker (13), 1/s: down to where it differentiates slowly enough
for a 4096-count encoder, up to the fastest EID range."""
PD_BOUNDS = {"kp": (0.1, 1e3), "kd": (0.1, 1e3), "derivative_time_constant": (1e-3, 0.1)}
ESO_BOUNDS = {"observer_bandwidth": (5.0, 1e3), "controller_bandwidth": (0.3, 30.0)}
FL_BOUNDS = {"q2": (10.0, 1e8), "bandwidth": (0.5, 10.0), "gamma": TRACKER_GAMMA}
FL_STATE_BOUNDS = {"q2": (10.0, 1e8), "bandwidth": (0.5, 10.0)}
"""fl on a full state (measured, or a Kalman filter's): no tracker γ."""
SMC_BOUNDS = {
    "surface_pole": (0.3, 30.0),
    "switching_gain": (1.0, 5e3),
    "boundary_layer": (1e-2, 1e2),
    "gamma": TRACKER_GAMMA,
}
SMC_KALMAN_BOUNDS = {k: v for k, v in SMC_BOUNDS.items() if k != "gamma"}
"""On Kalman derivatives the filter is EID's own (not searched) and there is no γ."""


@dataclass(frozen=True)
class SearchSpace:
    """One controller's searched parameters.

    Parameters
    ----------
    bounds : dict
        Name -> (low, high), in the settings' units; searched in log10.
    at : callable
        ``at(base, values) -> settings``: ``base`` with the parameters at ``values``
        (in the order of ``bounds``).
    values : callable
        ``values(settings) -> tuple``: the parameters of ``settings``, same order.
    """

    bounds: dict[str, tuple[float, float]]
    at: Callable[[Any, tuple[float, ...]], Any]
    values: Callable[[Any], tuple[float, ...]]

    def clipped(self, settings: Any) -> tuple[float, ...]:
        """The parameters of ``settings``, clipped into :attr:`bounds`."""
        ranges = self.bounds.values()
        return tuple(
            min(max(v, lo), hi) for v, (lo, hi) in zip(self.values(settings), ranges, strict=True)
        )


def _eid_at(base: EIDSettings, v: tuple[float, ...]) -> EIDSettings:
    rho, T, q2, gamma, omega = v
    return dataclasses.replace(
        base,
        gamma=gamma,
        observer=dataclasses.replace(base.observer, rho=rho),
        feedback=dataclasses.replace(base.feedback, q2=q2, bandwidth=omega),
        lowpass=dataclasses.replace(base.lowpass, time_constant=T),
    )


def _eid_values(s: EIDSettings) -> tuple[float, ...]:
    # Q2 = q2·I is ω = 1
    return (s.observer.rho, s.lowpass.time_constant, s.feedback.q2, s.gamma,
            s.feedback.bandwidth or 1.0)  # fmt: skip


def _observer_at(base: ObserverEIDSettings, v: tuple[float, ...]) -> ObserverEIDSettings:
    link, motor, q2, omega, T = v
    return dataclasses.replace(
        base,
        kalman=dataclasses.replace(base.kalman, link_disturbance=link, motor_disturbance=motor),
        feedback=dataclasses.replace(base.feedback, q2=q2, bandwidth=omega),
        lowpass=dataclasses.replace(base.lowpass, time_constant=T),
    )


def _observer_values(s: ObserverEIDSettings) -> tuple[float, ...]:
    return (s.kalman.link_disturbance, s.kalman.motor_disturbance, s.feedback.q2,
            s.feedback.bandwidth or 1.0, s.lowpass.time_constant)  # fmt: skip


def _fields_at(names: tuple[str, ...]) -> Callable[[Any, tuple[float, ...]], Any]:
    return lambda base, v: dataclasses.replace(base, **dict(zip(names, v, strict=True)))


def _fields_of(names: tuple[str, ...]) -> Callable[[Any], tuple[float, ...]]:
    return lambda s: tuple(float(getattr(s, n)) for n in names)


def _fl_at(base: FLSettings, v: tuple[float, ...]) -> FLSettings:
    feedback = dataclasses.replace(base.feedback, q2=v[0], bandwidth=v[1])
    if base.measurement is not FLMeasurement.TRACKER:
        return dataclasses.replace(base, feedback=feedback)
    return dataclasses.replace(base, feedback=feedback, gamma=v[2])


def _fl_values(s: FLSettings) -> tuple[float, ...]:
    head = (s.feedback.q2, s.feedback.bandwidth or 1.0)
    return head if s.measurement is not FLMeasurement.TRACKER else (*head, s.gamma)


_PD = tuple(PD_BOUNDS)
_ESO = tuple(ESO_BOUNDS)
_SMC = tuple(SMC_BOUNDS)
_SMC_KALMAN = tuple(SMC_KALMAN_BOUNDS)


def space_for(settings: object) -> SearchSpace | None:
    """The search space of ``settings``' controller, ``None`` if it has none."""
    if isinstance(settings, ObserverEIDSettings):
        return SearchSpace(OBSERVER_BOUNDS, _observer_at, _observer_values)
    if isinstance(settings, EIDSettings):
        return SearchSpace(BOUNDS, _eid_at, _eid_values)
    if isinstance(settings, PDSettings):
        return SearchSpace(PD_BOUNDS, _fields_at(_PD), _fields_of(_PD))
    if isinstance(settings, ESOSettings):
        return SearchSpace(ESO_BOUNDS, _fields_at(_ESO), _fields_of(_ESO))
    if isinstance(settings, SMCSettings):
        if settings.measurement is FLMeasurement.KALMAN:
            return SearchSpace(SMC_KALMAN_BOUNDS, _fields_at(_SMC_KALMAN), _fields_of(_SMC_KALMAN))
        return SearchSpace(SMC_BOUNDS, _fields_at(_SMC), _fields_of(_SMC))
    if isinstance(settings, FLSettings):
        tracker = settings.measurement is FLMeasurement.TRACKER
        return SearchSpace(FL_BOUNDS if tracker else FL_STATE_BOUNDS, _fl_at, _fl_values)
    return None
