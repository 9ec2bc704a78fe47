"""The bootstrap helper against hand-computed cases (evaluate/statistics.py)."""

from __future__ import annotations

import numpy as np
import pytest

from evaluate.statistics import (
    BootstrapSpec,
    Interval,
    mean_intervals,
    paired_difference_intervals,
    resample_counts,
    resampled_means,
)

SPEC = BootstrapSpec(resamples=10_000, seed=0, confidence=0.95)


def test_resamples_draw_n_episodes_each_and_are_seeded() -> None:
    counts = resample_counts(7, SPEC)
    assert counts.shape == (10_000, 7) and np.all(counts.sum(axis=1) == 7)
    assert np.array_equal(counts, resample_counts(7, SPEC))
    assert not np.array_equal(counts, resample_counts(7, BootstrapSpec(10_000, 1, 0.95)))
    assert counts.mean() == pytest.approx(1.0, abs=0.01)  # every episode drawn once per resample on average


def test_resampled_means_count_each_drawn_episode_and_skip_undefined_values() -> None:
    values = np.array([[1.0, 2.0], [3.0, np.nan], [5.0, np.nan]])
    counts = np.array([[3.0, 0.0, 0.0], [0.0, 1.0, 2.0], [1.0, 1.0, 1.0]])
    means = resampled_means(values, counts)
    assert means[:, 0] == pytest.approx([1.0, 13.0 / 3.0, 3.0])
    assert means[0, 1] == 2.0 and np.isnan(means[1, 1]) and means[2, 1] == 2.0  # only episode 0 defines it


def test_a_known_small_sample() -> None:
    # 9 zeros and a one: a resample's mean is K/10 with K ~ Binomial(10, 0.1); P(K = 0) = 0.349 > 0.025
    # and P(K <= 2) = 0.930 < 0.975 <= P(K <= 3) = 0.987, so the 95% interval is [0.0, 0.3].
    (interval,) = mean_intervals(np.array([[0.0]] * 9 + [[1.0]]), SPEC)
    assert interval == Interval(0.1, 0.0, 0.3)


def test_a_constant_value_or_difference_has_a_zero_width_interval() -> None:
    (same,) = mean_intervals(np.full((5, 1), 0.25), SPEC)
    assert (same.estimate, same.low, same.high) == (0.25, 0.25, 0.25)
    b = np.random.default_rng(3).normal(size=(40, 1))
    (diff,) = paired_difference_intervals(b + 0.5, b, SPEC)
    assert diff.estimate == pytest.approx(0.5) and diff.low == pytest.approx(0.5) and diff.high == pytest.approx(0.5)
    assert diff.direction == "higher"
    (zero,) = paired_difference_intervals(b, b, SPEC)
    assert (zero.low, zero.high, zero.direction) == (0.0, 0.0, "not distinguishable")


def test_pairing_narrows_the_interval_on_correlated_episodes() -> None:
    # Episodes differ a lot (how crowded), the two policies little: B is A + 0.1 +- 0.05.
    rng = np.random.default_rng(7)
    a = rng.normal(1.0, 1.0, size=(60, 1))
    b = a + 0.1 + rng.normal(0.0, 0.05, size=(60, 1))
    (paired,) = paired_difference_intervals(b, a, SPEC)
    independent = resampled_means(b, resample_counts(60, SPEC)) - resampled_means(a, resample_counts(60, BootstrapSpec(
        10_000, 1, 0.95)))
    low, high = np.percentile(independent, [2.5, 97.5])
    assert high - low > 10 * (paired.high - paired.low)
    assert low < 0.0 < high, "unpaired, the difference is lost in the episodes' spread"
    assert paired.low > 0.0 and paired.direction == "higher"


def test_same_seed_same_intervals_and_the_confidence_sets_the_width() -> None:
    values = np.random.default_rng(1).exponential(size=(73, 3))
    assert mean_intervals(values, SPEC) == mean_intervals(values, BootstrapSpec(10_000, 0, 0.95))
    assert mean_intervals(values, SPEC) != mean_intervals(values, BootstrapSpec(10_000, 5, 0.95))
    wide, narrow = mean_intervals(values, SPEC)[0], mean_intervals(values, BootstrapSpec(10_000, 0, 0.5))[0]
    assert wide.low < narrow.low < wide.estimate < narrow.high < wide.high


def test_undefined_metrics_give_undefined_intervals() -> None:
    (interval,) = mean_intervals(np.full((4, 1), np.nan), SPEC)
    assert np.isnan(interval.estimate) and np.isnan(interval.low) and interval.direction == "-"


@pytest.mark.parametrize("resamples, confidence", [(0, 0.95), (100, 1.0), (100, 0.0)])
def test_bad_settings_are_refused(resamples: int, confidence: float) -> None:
    with pytest.raises(ValueError):
        BootstrapSpec(resamples, 0, confidence)
