"""Noise injected into a driving policy's velocity, DART-style (Laskey et al. 2017).

Behaviour cloning on an expert's own episodes only shows the states the expert visits; the learner,
closed loop, drifts off them and has never seen how to come back. DART lets the expert drive with
noise added to what it executes while the recorded label stays the expert's clean choice, so the
data holds states off the expert's path together with the way back. :func:`evaluate.episodes.run_episode`
adds :meth:`NoiseProcess.sample` to the driver's (capped) velocity at every step and caps the sum again.

Each velocity component's noise is an AR(1) (discretised Ornstein-Uhlenbeck) process with stationary
standard deviation ``std_mps`` and correlation time ``correlation_s``: ``n_0 ~ N(0, std²)``,
``n_k = ρ n_{k-1} + sqrt(1 - ρ²) std ε_k`` with ``ρ = exp(-dt / correlation_s)`` (``correlation_s = 0``:
white). A correlated push makes the agent drift as a learner does, where white noise at 10 Hz would
average out within a few steps. Every episode's noise is seeded by ``seed`` and the episode's sample
key alone, so it is the same whatever the worker count or episode order.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DriverNoise:
    """Settings of the driver's velocity noise (module docstring).

    Attributes:
        std_mps: stationary standard deviation of each velocity component's noise, m/s (> 0).
        correlation_s: correlation time, seconds (>= 0; 0 = independent at every step).
        seed: with each episode's key, seeds its noise.
    """

    std_mps: float
    correlation_s: float
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.std_mps > 0 and math.isfinite(self.std_mps)):
            raise ValueError(f"std_mps must be a finite number > 0, got {self.std_mps}")
        if not (self.correlation_s >= 0 and math.isfinite(self.correlation_s)):
            raise ValueError(f"correlation_s must be a finite number >= 0, got {self.correlation_s}")

    def process(self, episode_key: str, dt_s: float) -> NoiseProcess:
        """A fresh noise process for the episode of sample key ``episode_key`` at step ``dt_s`` seconds."""
        digest = int.from_bytes(hashlib.sha256(episode_key.encode()).digest()[:8], "little")
        rho = math.exp(-dt_s / self.correlation_s) if self.correlation_s > 0 else 0.0
        return NoiseProcess(np.random.default_rng([int(self.seed), digest]), self.std_mps, rho)


class NoiseProcess:
    """One episode's (2,) velocity noise, m/s: :meth:`sample` once per step."""

    def __init__(self, rng: np.random.Generator, std_mps: float, rho: float) -> None:
        self._rng, self._std, self._rho = rng, float(std_mps), float(rho)
        self._state: np.ndarray | None = None

    def sample(self) -> np.ndarray:
        """The next step's (2,) noise, m/s (the first one drawn from the stationary distribution)."""
        fresh = self._rng.standard_normal(2) * self._std
        if self._state is None:
            self._state = fresh
        else:
            self._state = self._rho * self._state + math.sqrt(1.0 - self._rho ** 2) * fresh
        return self._state.copy()
