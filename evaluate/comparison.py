"""Policies on the same episodes: their means with intervals, and paired differences, as report tables.

:class:`EpisodeValues` holds every policy's per-episode metrics aligned on one episode order (from a
run's records, or from saved ``episodes.csv`` files); :func:`policy_intervals` and
:func:`paired_differences` apply :mod:`evaluate.statistics` to it (one set of resamples for all
policies, so every difference is paired); :func:`means_table` and :func:`difference_table` make the
report's tables. Used by the report, the evaluator's closing summary and ``python -m evaluate.compare``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Final

import numpy as np

from common.errors import ConfigError
from evaluate.episodes_csv import EpisodeKey
from evaluate.statistics import BootstrapSpec, Interval, mean_intervals, paired_difference_intervals
from evaluate.tables import METRIC_TITLES, Table, interval_cell, metric_cell
from evaluate.types import EpisodeRecord, EpisodeSpec

# What the summary printed at the end of a run shows, and the compare command by default.
HEADLINE_METRICS: Final = ("social_score", "collisions", "success", "ade_m", "fde_m")
# What the report compares to its reference policy, and its checkpoints with each other.
REFERENCE_METRICS: Final = ("social_score", "social_score_nogroup", "collisions", "collided", "success", "ade_m",
                            "fde_m")
PAIRWISE_METRICS: Final = ("social_score", "collisions", "success", "ade_m", "fde_m")
DEFAULT_REFERENCE: Final = "cv"  # the question: does a policy collide less than walking straight at the goal


@dataclass(frozen=True)
class EpisodeValues:
    """Per-episode metrics of several policies on the same episodes.

    Attributes:
        keys: (scene, ped_id) of each episode: the row order of every array.
        metrics: metric keys (:mod:`evaluate.metrics`): the column order.
        values: policy label -> (n, k) values, NaN = undefined for that episode; in report row order.
    """

    keys: tuple[EpisodeKey, ...]
    metrics: tuple[str, ...]
    values: dict[str, np.ndarray]

    @property
    def labels(self) -> list[str]:
        return list(self.values)

    def select(self, metrics: Sequence[str]) -> EpisodeValues:
        """Only these metrics (columns)."""
        columns = [self.metrics.index(m) for m in metrics]
        return EpisodeValues(self.keys, tuple(metrics), {label: v[:, columns] for label, v in self.values.items()})

    def scene(self, name: str) -> EpisodeValues:
        """The episodes of one scene."""
        rows = np.array([scene == name for scene, _ in self.keys])
        return EpisodeValues(tuple(k for k, keep in zip(self.keys, rows) if keep), self.metrics,
                             {label: v[rows] for label, v in self.values.items()})


def episode_values(records: Sequence[EpisodeRecord], episodes: Sequence[EpisodeSpec], labels: Sequence[str],
                   metrics: Sequence[str]) -> EpisodeValues:
    """A run's records as :class:`EpisodeValues` (rows in episode index order).

    Raises:
        ValueError: a policy lacks an episode or has one twice (a run always has every pair once).
    """
    order = sorted({r.episode for r in records})
    values = {}
    for label in labels:
        mine = sorted((r for r in records if r.policy == label), key=lambda r: r.episode)
        if [r.episode for r in mine] != order:
            raise ValueError(f"{label} did not run every episode once")
        values[label] = np.array([[r.metrics.get(m, np.nan) for m in metrics] for r in mine], float).reshape(
            len(mine), len(metrics))
    keys = tuple((episodes[i].scene, episodes[i].ped_id) for i in order)
    return EpisodeValues(keys, tuple(metrics), values)


def policy_intervals(data: EpisodeValues, spec: BootstrapSpec) -> dict[str, dict[str, Interval]]:
    """label -> metric -> its mean over the episodes with the bootstrap interval (NaN without episodes)."""
    if not data.keys:
        nan = Interval(np.nan, np.nan, np.nan)
        return {label: {m: nan for m in data.metrics} for label in data.values}
    stacked = mean_intervals(np.hstack(list(data.values.values())), spec)  # every policy in one product
    return _split(stacked, data.labels, data.metrics)


def paired_differences(data: EpisodeValues, pairs: Sequence[tuple[str, str]],
                       spec: BootstrapSpec) -> dict[tuple[str, str], dict[str, Interval]]:
    """(A, B) -> metric -> A's mean minus B's with the paired bootstrap interval (same resamples for all)."""
    if not pairs:
        return {}
    a, b = (np.hstack([data.values[pair[side]] for pair in pairs]) for side in (0, 1))
    return _split(paired_difference_intervals(a, b, spec), list(pairs), data.metrics)


def _split(intervals: list[Interval], rows: Sequence, metrics: Sequence[str]) -> dict:
    """Intervals of stacked (rows x metrics) columns -> row -> metric -> interval."""
    k = len(metrics)
    return {row: dict(zip(metrics, intervals[i * k:(i + 1) * k])) for i, row in enumerate(rows)}


def choose_reference(requested: str | None, labels: Sequence[str], setting: str) -> str | None:
    """The reference row: ``requested``, or :data:`DEFAULT_REFERENCE` when None and evaluated (else None).

    Raises:
        ConfigError: ``requested`` is not among ``labels`` (naming ``setting`` and the labels).
    """
    if requested is None:
        return DEFAULT_REFERENCE if DEFAULT_REFERENCE in labels else None
    if requested not in labels:
        raise ConfigError(setting, f"{requested!r} is not among the policies compared: {', '.join(labels)}")
    return requested


def reference_pairs(labels: Sequence[str], reference: str) -> list[tuple[str, str]]:
    """(label, reference) for every other label."""
    return [(label, reference) for label in labels if label != reference]


def all_pairs(labels: Sequence[str]) -> list[tuple[str, str]]:
    """(A, B) for every A listed before B."""
    return list(combinations(labels, 2))


def means_table(title: str, intervals: dict[str, dict[str, Interval]], metrics: Sequence[str], note: str = "") -> Table:
    """Rows: policies; columns: ``metrics`` as ``mean [low, high]``."""
    return Table(title, ["Model", *(METRIC_TITLES[m][0] for m in metrics)],
                 [[label, *(metric_cell(mine, m) for m in metrics)] for label, mine in intervals.items()], note)


def difference_table(title: str, differences: dict[tuple[str, str], dict[str, Interval]], metrics: Sequence[str],
                     note: str = "") -> Table:
    """Rows grouped by metric: ``A - B``, the difference with its interval, and whether A is lower or
    higher than B (only where the interval excludes zero: :attr:`Interval.direction`)."""
    rows = []
    for metric in metrics:
        name, digits = METRIC_TITLES[metric]
        for (a, b), mine in differences.items():
            cell = interval_cell(mine[metric], digits, difference=True)
            rows.append([name, f"{a} − {b}", cell, mine[metric].direction])
    return Table(title, ["Metric", "A − B", "Difference [interval]", "A is"], rows, note)


def paired_tables(data: EpisodeValues, reference: str | None, checkpoints: Sequence[str], spec: BootstrapSpec,
                  reference_metrics: Sequence[str] = REFERENCE_METRICS,
                  pairwise_metrics: Sequence[str] = PAIRWISE_METRICS) -> list[Table]:
    """"Difference to <reference>" (every other policy; none without a reference) and, with several
    ``checkpoints`` (labels), their pairwise differences; both paired over the episodes of ``data``."""
    tables = []
    note = bootstrap_note(spec, len(data.keys), paired=True)
    if reference is not None and len(data.labels) > 1:
        diffs = paired_differences(data.select(reference_metrics), reference_pairs(data.labels, reference), spec)
        tables.append(difference_table(f"Difference to {reference}", diffs, reference_metrics, note))
    if len(checkpoints) > 1:
        diffs = paired_differences(data.select(pairwise_metrics), all_pairs(checkpoints), spec)
        tables.append(difference_table("Ablations: pairwise differences", diffs, pairwise_metrics, note))
    return tables


def bootstrap_note(spec: BootstrapSpec, episodes: int, paired: bool) -> str:
    """The sentence under a table saying what its intervals are."""
    what = ("paired percentile bootstrap of the difference (the same resample of episodes for A and B)" if paired
            else "percentile bootstrap over episodes")
    note = (f"[low, high]: {spec.confidence:.0%} {what}, {spec.resamples:,} resamples of the {episodes} "
            f"episodes, seed {spec.seed}.")
    if paired:
        note += " 'lower'/'higher' only where the interval excludes zero; otherwise not distinguishable at this budget."
    return note
