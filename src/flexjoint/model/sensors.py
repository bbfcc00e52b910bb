"""Encoder models for the sampled-data engine.

A reading passes the stages in their physical order, each optional:
``angle + bias + noise`` → quantisation to the encoder's counts → a dropped
sample (no reading: NaN) or a corrupt one (NaN, ±inf or a huge value). The
random parts are drawn up front from one :class:`numpy.random.Generator`
seeded by ``seed``, so a run is reproducible bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validation import finite, in_range, non_negative, positive_int
from ..errors import ParameterError

Array = NDArray[np.float64]

READING_OK = 0
READING_DROPPED = 1
READING_CORRUPT = 2

CORRUPT_VALUES = (math.nan, math.inf, -math.inf, 1e300)
"""What a corrupt reading holds, drawn uniformly."""


@dataclass(frozen=True)
class SensorModel:
    """The two angle encoders (link q and motor θ), alike.

    Parameters
    ----------
    counts_per_revolution : int or None
        Encoder resolution (≥ 4); ``None`` for an exact reading. A reading is
        rounded to the nearest multiple of ``2π/counts`` (mid-tread quantiser).
    noise_std : float
        Standard deviation of additive white Gaussian noise, rad (≥ 0).
    bias_q, bias_theta : float
        Constant offsets of the two readings, rad.
    dropout_probability : float
        Chance that a reading is missing (NaN), per sample and channel, in [0, 1].
    corrupt_probability : float
        Chance that a reading is corrupt (NaN, ±inf, 1e300), in [0, 1].
    seed : int
        Seed of the generator of the random parts (≥ 0).
    """

    counts_per_revolution: int | None = None
    noise_std: float = 0.0
    bias_q: float = 0.0
    bias_theta: float = 0.0
    dropout_probability: float = 0.0
    corrupt_probability: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        counts = self.counts_per_revolution
        if counts is not None and (positive_int("sensor.counts_per_revolution", counts) < 4):
            raise ParameterError(
                f"sensor.counts_per_revolution must be an integer >= 4, got {counts}"
            )
        object.__setattr__(self, "noise_std", non_negative("sensor.noise_std", self.noise_std))
        for name in ("bias_q", "bias_theta"):
            object.__setattr__(self, name, finite(f"sensor.{name}", getattr(self, name)))
        for name in ("dropout_probability", "corrupt_probability"):
            object.__setattr__(self, name, in_range(f"sensor.{name}", getattr(self, name), 0, 1))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"sensor.seed must be an integer >= 0, got {self.seed!r}")

    @property
    def ideal(self) -> bool:
        """True if readings are the exact angles."""
        return (
            self.counts_per_revolution is None
            and self.noise_std == 0.0
            and self.bias_q == 0.0
            and self.bias_theta == 0.0
            and self.dropout_probability == 0.0
            and self.corrupt_probability == 0.0
        )

    @property
    def quantum(self) -> float:
        """Angle of one count, rad (0 for an exact reading)."""
        if self.counts_per_revolution is None:
            return 0.0
        return 2.0 * math.pi / self.counts_per_revolution

    def draws(self, n_samples: int) -> tuple[Array, NDArray[np.int8], Array]:
        """The random parts for ``n_samples`` samples of both channels.

        Returns ``(noise, kind, corrupt)``, each shaped (n_samples, 2): additive
        noise (rad), the reading kind (``READING_OK``, ``READING_DROPPED``,
        ``READING_CORRUPT``) and the value a corrupt reading holds.
        """
        rng = np.random.default_rng(self.seed)
        shape = (n_samples, 2)
        noise = self.noise_std * rng.standard_normal(shape) if self.noise_std else np.zeros(shape)
        kind = np.full(shape, READING_OK, dtype=np.int8)
        if not (self.dropout_probability or self.corrupt_probability):
            return noise, kind, np.zeros(shape)
        u = rng.random(shape)
        kind[u < self.dropout_probability + self.corrupt_probability] = READING_CORRUPT
        kind[u < self.dropout_probability] = READING_DROPPED
        corrupt = np.asarray(CORRUPT_VALUES)[rng.integers(0, len(CORRUPT_VALUES), shape)]
        return noise, kind, corrupt

    def read(self, q: Array, theta: Array) -> Array:
        """Readings of the angle series ``q``, ``theta`` (rad), shape (n, 2).

        The same arithmetic as the compiled engine, for use outside it.
        """
        q = np.atleast_1d(np.asarray(q, dtype=float))
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        return self.apply(np.column_stack([q, theta]), *self.draws(q.size))

    def apply(self, angles: Array, noise: Array, kind: NDArray[np.int8], corrupt: Array) -> Array:
        """Readings of true ``angles`` (n, 2) given the random parts of :meth:`draws`."""
        out = angles + np.array([self.bias_q, self.bias_theta]) + noise
        if self.quantum:
            out = np.round(out / self.quantum) * self.quantum
        out = np.where(kind == READING_DROPPED, math.nan, out)
        return np.where(kind == READING_CORRUPT, corrupt, out)
