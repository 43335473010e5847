"""Slow noise of a simulated person: zero-mean, unit-std Gaussian noise correlated over a time
constant (a first-order autoregressive process, sampled at the operator period), scaled by the
caller to a motor noise, a tremor's drift or a wobble of how a device is held."""

from __future__ import annotations

import math

import numpy as np


class CorrelatedNoise:
    """``dim`` channels of unit-std AR(1) noise with correlation time ``tau_s`` at step ``dt``:
    x ← a x + sqrt(1 − a²) n, a = exp(−dt / tau_s), so the std stays 1 at any ``dt``."""

    def __init__(self, rng: np.random.Generator, dim: int, tau_s: float, dt: float) -> None:
        self.rng, self.a = rng, math.exp(-dt / max(tau_s, 1e-9))
        self.x = rng.normal(size=dim)

    def __call__(self) -> np.ndarray:
        self.x = self.a * self.x + math.sqrt(1.0 - self.a**2) * self.rng.normal(size=self.x.size)
        return self.x
