"""Percentile bootstrap over episodes: intervals for a policy's mean metric and for paired differences.

Definitions (what the report's ``[low, high]`` mean):

- **Resample**: ``n`` episodes drawn with replacement from the ``n`` evaluated ones (every episode
  equally likely). ``resamples`` of them are drawn from a generator seeded with ``seed``
  (:func:`resample_counts`), so the same settings and the same number of episodes give the same
  resamples — whichever policies, metrics or report they are used for.
- **Statistic**: the report's own per-policy value, the mean over the episodes where the metric is
  defined (finite; e.g. time to goal only over successful episodes), recomputed on each resample with
  every drawn episode counted as often as it was drawn.
- **Interval**: the ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` quantiles (numpy's linear
  interpolation) of the statistic over the resamples (the percentile bootstrap), beside the value on
  the episodes themselves. Resamples in which the metric is defined for no drawn episode are left out
  of the quantiles.
- **Paired difference** of policies A and B that ran the same episodes: A's statistic minus B's,
  both recomputed on the *same* resample, so what the episodes share (how crowded, how long) cancels
  and only the policies' difference varies. It "excludes zero" when both bounds are on one side of 0:
  A is then ``lower`` or ``higher`` than B; otherwise the two are ``not distinguishable`` at this
  number of episodes.

Vectorised: the resamples are a ``(resamples, n)`` matrix of draw counts, and a statistic over all
resamples is one matrix product (10,000 resamples x 73 episodes x all metrics of a policy in a few ms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LOWER, HIGHER, NOT_DISTINGUISHABLE, UNDEFINED = "lower", "higher", "not distinguishable", "-"


@dataclass(frozen=True)
class BootstrapSpec:
    """How intervals are drawn (``report.bootstrap`` in ``conf/evaluate.yaml``).

    Attributes:
        resamples: resamples of the episodes (>= 1).
        seed: the generator's seed.
        confidence: the interval's coverage, in (0, 1) (0.95: a 95% interval).
    """

    resamples: int
    seed: int
    confidence: float

    def __post_init__(self) -> None:
        if self.resamples < 1:
            raise ValueError(f"resamples must be >= 1, got {self.resamples}")
        if not 0.0 < self.confidence < 1.0:
            raise ValueError(f"confidence must be in (0, 1), got {self.confidence}")


@dataclass(frozen=True)
class Interval:
    """A value and its bootstrap interval (NaN where undefined: no episode has the metric)."""

    estimate: float
    low: float
    high: float

    @property
    def direction(self) -> str:
        """For a difference A - B: ``lower`` / ``higher`` where the interval excludes zero, else
        ``not distinguishable``; ``-`` when undefined."""
        if not (np.isfinite(self.estimate) and np.isfinite(self.low) and np.isfinite(self.high)):
            return UNDEFINED
        if self.high < 0.0:
            return LOWER
        if self.low > 0.0:
            return HIGHER
        return NOT_DISTINGUISHABLE


def resample_counts(episodes: int, spec: BootstrapSpec) -> np.ndarray:
    """How often each episode is drawn in each resample.

    Args:
        episodes: the number of episodes n (>= 1).
        spec: resamples and seed.

    Returns:
        (resamples, n) float64 counts; each row sums to n. The same for the same (n, spec).
    """
    if episodes < 1:
        raise ValueError("no episode to resample")
    rng = np.random.default_rng(spec.seed)
    drawn = rng.integers(0, episodes, size=(spec.resamples, episodes))
    offsets = np.arange(spec.resamples)[:, None] * episodes
    counts = np.bincount((drawn + offsets).ravel(), minlength=spec.resamples * episodes)
    return counts.reshape(spec.resamples, episodes).astype(np.float64)


def resampled_means(values: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The mean over defined (finite) values of each column, on each resample.

    Args:
        values: (n, k) per-episode values of k metrics; NaN = undefined for that episode.
        counts: (resamples, n) from :func:`resample_counts`.

    Returns:
        (resamples, k); NaN where a resample draws no episode with the metric defined.
    """
    defined = np.isfinite(values)
    sums = counts @ np.where(defined, values, 0.0)
    drawn = counts @ defined.astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(drawn > 0, sums / np.where(drawn > 0, drawn, 1.0), np.nan)


def means(values: np.ndarray) -> np.ndarray:
    """(n, k) -> (k,) mean of each column over its finite values (the report's statistic), NaN if none."""
    out = np.full(values.shape[1], np.nan)
    for j in range(values.shape[1]):
        finite = values[:, j][np.isfinite(values[:, j])]
        if len(finite):
            out[j] = float(finite.mean())
    return out


def percentile_intervals(estimates: np.ndarray, draws: np.ndarray, confidence: float) -> list[Interval]:
    """Intervals from (resamples, k) bootstrap ``draws`` of k statistics whose values are ``estimates``
    (NaN draws left out; NaN bounds where the estimate or every draw is undefined)."""
    tail = 50.0 * (1.0 - confidence)
    bounds = np.percentile(draws, [tail, 100.0 - tail], axis=0)  # all columns at once; NaN where a draw is
    for j in np.flatnonzero(~np.isfinite(draws).all(axis=0)):
        column = draws[:, j][np.isfinite(draws[:, j])]
        bounds[:, j] = np.percentile(column, [tail, 100.0 - tail]) if len(column) else np.nan
    bounds[:, ~np.isfinite(estimates)] = np.nan
    return [Interval(float(e), float(low), float(high)) for e, low, high in zip(estimates, *bounds)]


def mean_intervals(values: np.ndarray, spec: BootstrapSpec, counts: np.ndarray | None = None) -> list[Interval]:
    """Each column's mean over episodes with its percentile bootstrap interval.

    Args:
        values: (n, k) per-episode values (NaN = undefined).
        spec: the bootstrap settings.
        counts: the resamples (:func:`resample_counts` of n and ``spec``) when already drawn.

    Returns:
        k intervals.
    """
    counts = resample_counts(len(values), spec) if counts is None else counts
    return percentile_intervals(means(values), resampled_means(values, counts), spec.confidence)


def paired_difference_intervals(
    a: np.ndarray, b: np.ndarray, spec: BootstrapSpec, counts: np.ndarray | None = None
) -> list[Interval]:
    """A's mean minus B's for each column, with the paired percentile bootstrap interval.

    Args:
        a, b: (n, k) per-episode values of two policies on the same n episodes (row i = episode i).
        spec: the bootstrap settings.
        counts: the resamples when already drawn.

    Returns:
        k intervals of ``mean(A) - mean(B)``, both means taken on the same resample.
    """
    if a.shape != b.shape:
        raise ValueError(f"paired values need the same episodes and metrics: {a.shape} vs {b.shape}")
    counts = resample_counts(len(a), spec) if counts is None else counts
    draws = resampled_means(a, counts) - resampled_means(b, counts)
    return percentile_intervals(means(a) - means(b), draws, spec.confidence)
