"""The DART driver noise: an AR(1) process per episode, seeded by its key alone, with the stated std and
correlation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evaluate.driver_noise import DriverNoise


def draws(noise: DriverNoise, key: str, n: int, dt_s: float = 0.1) -> np.ndarray:
    process = noise.process(key, dt_s)
    return np.stack([process.sample() for _ in range(n)])


def test_the_same_key_and_seed_give_the_same_noise_and_others_differ() -> None:
    noise = DriverNoise(0.25, 1.0, seed=3)
    np.testing.assert_array_equal(draws(noise, "hotel-real-00012", 50), draws(noise, "hotel-real-00012", 50))
    assert not np.allclose(draws(noise, "hotel-real-00012", 50), draws(noise, "hotel-real-00013", 50))
    assert not np.allclose(draws(noise, "hotel-real-00012", 50), draws(DriverNoise(0.25, 1.0, 4), "hotel-real-00012", 50))


@pytest.mark.parametrize("correlation_s", [0.0, 1.0])
def test_std_and_lag_one_correlation_are_the_settings(correlation_s: float) -> None:
    x = np.concatenate([draws(DriverNoise(0.3, correlation_s), f"k{i}", 400) for i in range(50)])  # 20,000 steps
    assert x.std(axis=0) == pytest.approx([0.3, 0.3], rel=0.08)
    rho = math.exp(-0.1 / correlation_s) if correlation_s else 0.0
    series = [draws(DriverNoise(0.3, correlation_s), f"k{i}", 400)[:, 0] for i in range(50)]
    lag1 = np.mean([np.corrcoef(s[:-1], s[1:])[0, 1] for s in series])
    assert lag1 == pytest.approx(rho, abs=0.06)


@pytest.mark.parametrize(("std", "tau"), [(0.0, 1.0), (-0.1, 1.0), (math.inf, 1.0), (0.2, -1.0), (0.2, math.nan)])
def test_bad_settings_are_refused(std: float, tau: float) -> None:
    with pytest.raises(ValueError, match="std_mps|correlation_s"):
        DriverNoise(std, tau)
