"""Designs remembered by value: the same nominal model and settings give the same
design object, whichever scenario asks (a tuner's candidates, a study's chunks)."""

from __future__ import annotations

from functools import lru_cache

from ..model.params import PlantParameters
from .eid import EIDDesign, EIDSettings
from .observer_eid import (
    LoopCheck,
    ObserverCertificate,
    ObserverEIDDesign,
    ObserverEIDSettings,
    observer_certificate,
)

DESIGNS_REMEMBERED = 256
"""Designs kept per kind (a few kB each); the least recently used is dropped first."""


@lru_cache(maxsize=DESIGNS_REMEMBERED)
def eid_design(nominal: PlantParameters, settings: EIDSettings) -> EIDDesign:
    """:meth:`EIDDesign.from_settings`, computed once per value of its arguments."""
    return EIDDesign.from_settings(nominal, settings)


@lru_cache(maxsize=DESIGNS_REMEMBERED)
def observer_design(
    nominal: PlantParameters,
    settings: ObserverEIDSettings,
    noise_sample_time: float,
    linearization_angle: float,
) -> ObserverEIDDesign:
    """:meth:`ObserverEIDDesign.from_settings`, computed once per value of its arguments."""
    return ObserverEIDDesign.from_settings(
        nominal, settings, noise_sample_time, linearization_angle
    )


@lru_cache(maxsize=DESIGNS_REMEMBERED)
def loop_certificate(design: ObserverEIDDesign, check: LoopCheck) -> ObserverCertificate:
    """:func:`~flexjoint.design.observer_eid.observer_certificate`, computed once per
    design and check. The design is keyed by identity, which :func:`observer_design`
    makes one object per value. Along a reference the check is a sampled loop's
    spectral radius at 201 angles: 46 ms, which every run of ``tracking-4096`` paid."""
    return observer_certificate(design, check)
