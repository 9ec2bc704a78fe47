"""``episodes.csv``: one row per (policy, episode) of a report, written by the evaluator and read back by
``python -m evaluate.compare``.

Columns: ``policy`` (the report row's label), ``scene``, ``ped_id`` (the replaced pedestrian: with the
scene, what identifies an episode across reports), ``episode`` (its index in that run), ``group_id``,
``end``, ``steps``, every metric of :data:`METRIC_KEYS` (``repr`` of a float, ``nan`` = undefined),
``cpu_s``, ``wall_s``, and ``checkpoint`` (the absolute path of a checkpoint row's policy file, empty
for the other policies; reports written before it have no such column).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from common.errors import InputFileError
from evaluate.types import EpisodeRecord, EpisodeSpec

METRIC_KEYS: Final = (
    "social_score", "social_score_nogroup", "ped_collisions", "obstacle_collisions", "collisions", "collided",
    "success", "time_to_goal_s", "ade_m", "fde_m", "closest_goal_m", "path_length_m", "path_length_ratio",
    "min_ped_distance_m", "duration_s", "ped_collisions_in_view", "ped_collisions_behind",
)
IDENTITY: Final = ("policy", "scene", "ped_id")
EpisodeKey = tuple[str, int]  # (scene, ped_id)


def write_episodes_csv(path: Path, records: Sequence[EpisodeRecord], episodes: Sequence[EpisodeSpec],
                       checkpoints: Mapping[str, str | None]) -> None:
    """One row per record: identity, how it ended, every metric, timing, the checkpoint (label -> path)."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["policy", "scene", "ped_id", "episode", "group_id", "end", "steps", *METRIC_KEYS,
                         "cpu_s", "wall_s", "checkpoint"])
        for r in records:
            e = episodes[r.episode]
            writer.writerow([r.policy, e.scene, e.ped_id, e.index, e.group_id, r.end, len(r.positions_m) - 1,
                             *(repr(float(r.metrics.get(k, math.nan))) for k in METRIC_KEYS),
                             f"{r.cpu_s:.4f}", f"{r.wall_s:.4f}", checkpoints.get(r.policy) or ""])


@dataclass(frozen=True)
class SavedPolicy:
    """One policy's rows of an ``episodes.csv``.

    Attributes:
        source: the file read.
        label: its ``policy`` column.
        checkpoint: its checkpoint path, or None (a baseline, or a file without the column).
        keys: (scene, ped_id) of its episodes, in file order.
        values: (n, k) the metrics asked for, NaN = undefined.
    """

    source: Path
    label: str
    checkpoint: str | None
    keys: tuple[EpisodeKey, ...]
    values: np.ndarray


def read_episodes_csv(path: Path, metrics: Sequence[str]) -> list[SavedPolicy]:
    """The policies of an ``episodes.csv`` (in the order they first appear) with the ``metrics`` columns.

    Raises:
        InputFileError: the file is missing or not an episodes.csv (a column missing, a value that is
            not a number, a policy with the same pedestrian twice), naming the line.
    """
    if not path.is_file():
        raise InputFileError(path, "no such file (a report directory or its episodes.csv is expected)")
    rows: dict[str, list[tuple[EpisodeKey, list[float]]]] = {}
    checkpoints: dict[str, str | None] = {}
    with path.open(newline="") as handle:
        reader = csv.DictReader(handle)
        missing = [c for c in (*IDENTITY, *metrics) if c not in (reader.fieldnames or ())]
        if missing:
            raise InputFileError(path, f"no column {', '.join(missing)} (not an evaluator episodes.csv?)", 1)
        for line, row in enumerate(reader, start=2):
            key, values = _parse_row(path, line, row, metrics)
            mine = rows.setdefault(row["policy"], [])
            if any(k == key for k, _ in mine):
                raise InputFileError(path, f"policy {row['policy']} has scene {key[0]} pedestrian {key[1]} twice", line)
            mine.append((key, values))
            checkpoints[row["policy"]] = row.get("checkpoint") or None
    return [SavedPolicy(path, label, checkpoints[label], tuple(k for k, _ in mine),
                        np.array([v for _, v in mine], float).reshape(len(mine), len(metrics)))
            for label, mine in rows.items()]


def _parse_row(path: Path, line: int, row: dict[str, str], metrics: Sequence[str]) -> tuple[EpisodeKey, list[float]]:
    try:
        return (row["scene"], int(row["ped_id"])), [float(row[m]) for m in metrics]
    except (TypeError, ValueError) as exc:
        raise InputFileError(path, f"not a number: {exc}", line) from None
