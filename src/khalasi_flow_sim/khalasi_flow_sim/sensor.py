"""The point flow sensor: Gaussian noise and dropout, reproducible per stamp.

The noise of a measurement is a function of ``(seed, stamp)`` only: each
call draws from a generator seeded with ``SeedSequence([seed, stamp_ns])``.
A lost, duplicated or reordered odometry message therefore never shifts the
noise of the others, and a lockstep run is reproducible however the graph
schedules its callbacks.  Draw order: one uniform for the dropout decision,
then two normals (east, north), always all three.
"""
from __future__ import annotations

import math

import numpy as np


class FlowSensor:
    """``measure(u, v, stamp_ns)`` -> noisy (u, v), or None when the sample drops out."""

    def __init__(self, noise_std: float = 0.0, dropout: float = 0.0, seed: int = 0):
        if not (math.isfinite(noise_std) and noise_std >= 0):
            raise ValueError(f"noise_std must be >= 0 m/s, got {noise_std}")
        if not 0.0 <= dropout <= 1.0:
            raise ValueError(f"dropout must be a probability in [0, 1], got {dropout}")
        if int(seed) != seed or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed}")
        self.noise_std = float(noise_std)
        self.dropout = float(dropout)
        self.seed = int(seed)

    def measure(self, u: float, v: float, stamp_ns: int) -> tuple[float, float] | None:
        if stamp_ns < 0:
            raise ValueError(f"stamp_ns must be >= 0, got {stamp_ns}")
        rng = np.random.default_rng([self.seed, int(stamp_ns)])
        drop = rng.random()
        n = rng.normal(0.0, 1.0, 2)
        if drop < self.dropout:
            return None
        return float(u) + self.noise_std * float(n[0]), float(v) + self.noise_std * float(n[1])
