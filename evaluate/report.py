"""The report's tables: the paper's three, ours, the paired comparisons, and the metric definitions.

Per-policy numbers are plain means over episodes of the per-episode metrics of
:mod:`evaluate.metrics`, except: ``success`` and ``collided`` are fractions of episodes,
``time_to_goal_s`` is averaged over successful episodes and ``path_length_ratio`` over episodes
whose ground truth moves. Each is given with its bootstrap interval over episodes, and policies are
compared by paired bootstrap differences (:mod:`evaluate.statistics`, :mod:`evaluate.comparison`).
The paper's published values (:mod:`evaluate.paper`) sit beside ours. Rendering: :mod:`evaluate.tables`;
``episodes.csv``: :mod:`evaluate.episodes_csv`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from evaluate.comparison import HEADLINE_METRICS, EpisodeValues, policy_intervals
from evaluate.episodes_csv import METRIC_KEYS
from evaluate.paper import ABLATION, DISTANCE, ablation_variant, paper_numbers
from evaluate.statistics import BootstrapSpec, Interval
from evaluate.tables import METRIC_TITLES, Table, fmt, metric_cell
from evaluate.types import EpisodeRecord, PolicyEntry

Intervals = dict[str, dict[str, Interval]]  # label -> metric -> mean with its interval


def definitions(radii_m: Sequence[float], costs: Sequence[float], body_radius_m: float, success_radius_m: float,
                bootstrap: BootstrapSpec) -> str:
    """The report's metric definitions (Markdown list) for the configured circles, bodies, goal and intervals.

    Args:
        radii_m, costs: the social score's circles (``metrics``), metres; body_radius_m: ``humans``;
        success_radius_m: the goal circle (``episodes``), metres; bootstrap: ``report.bootstrap``.
    """
    circles, prices = " / ".join(f"{float(r)}" for r in radii_m), " / ".join(f"{c:g}" for c in costs)
    level = f"{bootstrap.confidence:.0%}"
    return f"""\
- **Social score**: at each step, each replayed pedestrian present costs {prices} when the agent is
  within {circles} m of it (centre to centre, innermost circle); the per-step cost is the sum over
  pedestrians; an episode's score is the mean per-step cost over its steps; the table shows the mean over
  episodes. *No group mates*: the same without the agent's own group (`groups.txt`).
- **Collisions**: contact events per episode (a run of consecutive steps in contact counts once) with a
  pedestrian (centre distance < {2 * body_radius_m:g} m, twice the body radius) or an obstacle (centre within
  the body radius {body_radius_m:g} m of a map polygon or authored footprint); *episodes with a collision*: fraction.
- **Success**: fraction of episodes that came within {success_radius_m:g} m (the success radius) of the goal
  before the time limit.
- **ADE**: mean distance to the replaced pedestrian's ground truth at the same timestamps, while both exist.
  **FDE**: distance to the goal at the end of the episode.
- **Time to goal**: seconds to enter the goal circle (successful episodes). **Path length ratio**: agent path
  over the ground truth's path up to where it would end the episode itself. **Min distance**: mean over episodes of the closest approach to any pedestrian.
- **Intervals** `value [low, high]`: the {level} percentile bootstrap interval of the value over episodes: the
  episodes are resampled with replacement {bootstrap.resamples:,} times (seed {bootstrap.seed}), the value (the same
  mean, over the episodes where the metric is defined) is recomputed on each resample, and low / high are its
  {(1 - bootstrap.confidence) / 2:.1%} and {(1 + bootstrap.confidence) / 2:.1%} quantiles. It shows how much the value
  depends on which episodes were drawn, not the spread of single episodes.
- **Differences** A − B: A's value minus B's, with the {level} *paired* bootstrap interval: both policies ran the same
  episodes, and each resample recomputes both values on the same drawn episodes. *A is lower / higher* only where
  that interval excludes zero; otherwise the two are not distinguishable with these episodes.
"""


def aggregate(records: Sequence[EpisodeRecord]) -> dict[str, float]:
    """Mean metrics of one policy's episodes (see the module docstring); ``episodes``, ``timeouts``."""
    out: dict[str, float] = {"episodes": float(len(records))}
    for key in METRIC_KEYS:
        values = np.array([r.metrics.get(key, math.nan) for r in records], float)
        finite = values[np.isfinite(values)]
        out[key] = float(finite.mean()) if len(finite) else math.nan
    out["timeouts"] = float(sum(r.end == "timeout" for r in records))
    out["cpu_s"] = float(np.mean([r.cpu_s for r in records])) if records else math.nan
    out["wall_s"] = float(np.mean([r.wall_s for r in records])) if records else math.nan
    return out


def summarise(records: Sequence[EpisodeRecord], labels: Sequence[str]) -> dict[str, dict[str, float]]:
    """label -> :func:`aggregate` of its records, in ``labels`` order."""
    return {label: aggregate([r for r in records if r.policy == label]) for label in labels}


def build_tables(summary: dict[str, dict[str, float]], intervals: Intervals, entries: Sequence[PolicyEntry],
                 note: str) -> list[Table]:
    """The paper's three tables (ablations only with several checkpoints) plus ours; every metric of ours
    with its interval (``intervals``: :func:`evaluate.comparison.policy_intervals`; ``note``: what they are)."""
    ablation = [e for e in entries if e.checkpoint is not None]
    social, distance = [], []
    for e in entries:
        i, p = intervals[e.label], paper_numbers(e, len(ablation))
        social.append([e.label, metric_cell(i, "social_score"), fmt(p["social_score"]),
                       metric_cell(i, "social_score_nogroup"), metric_cell(i, "collisions"), fmt(p["collisions"]),
                       metric_cell(i, "collided"), metric_cell(i, "success"), fmt(p["success"])])
        distance.append([e.label, metric_cell(i, "ade_m"), fmt(p["ade_m"], 2), metric_cell(i, "fde_m"),
                         fmt(p["fde_m"], 2)])
    distance.append(["NaviGAN (paper only)", "-", fmt(DISTANCE["navigan"][0], 2), "-", fmt(DISTANCE["navigan"][1], 2)])
    tables = [
        Table("Social results (paper: Social results in online evaluation)",
              ["Model", "Social score", "paper", "Social (no group mates)", "Collisions / episode", "paper",
               "Episodes with a collision", "Success", "paper"], social,
              "Paper rows: GT, RVO (Unity NavMesh; ours: RVO2 ORCA), SFM, DeepSocNav" + _no_paper_row(entries)
              + ". The paper does not say whether the agent's group mates count: 'no group mates' leaves them out. "
              + note),
        Table("Distance results (paper: Distance relative to GT during testing)",
              ["Model", "ADE [m]", "paper", "FDE [m]", "paper"], distance, note),
    ]
    if len(ablation) > 1:
        rows = []
        for e in ablation:
            i, p = intervals[e.label], ABLATION.get(ablation_variant(e.label), (None,) * 4)
            rows.append([e.label, metric_cell(i, "social_score"), fmt(p[0]), metric_cell(i, "collisions"), fmt(p[1]),
                         metric_cell(i, "ade_m"), fmt(p[2], 2), metric_cell(i, "fde_m"), fmt(p[3], 2)])
        tables.append(Table("Ablations (paper: Ablation results of online evaluation)",
                            ["Model", "Social score", "paper", "Collisions", "paper", "ADE [m]", "paper",
                             "FDE [m]", "paper"], rows,
                            "Paper row matched by the variant name in the checkpoint path. Which ablation is better "
                            "than which: the pairwise table below. " + note))
    tables.append(Table("Other metrics", ["Model", "Episodes", "Timeouts", "Time to goal [s]", "Path length ratio",
                                          "Min distance to a pedestrian [m]", "Pedestrian collisions",
                                          "Obstacle collisions"],
                        [[e.label, f"{summary[e.label]['episodes']:.0f}", f"{summary[e.label]['timeouts']:.0f}",
                          *(metric_cell(intervals[e.label], key) for key in (
                              "time_to_goal_s", "path_length_ratio", "min_ped_distance_m", "ped_collisions",
                              "obstacle_collisions"))]
                         for e in entries],
                        "Timeouts: episodes that ran to the time limit, including any that had entered the success "
                        "circle without arriving or passing the goal (those count as successes). " + note))
    return tables


def _no_paper_row(entries: Sequence[PolicyEntry]) -> str:
    """``; cv has no paper row`` for the rows whose policy config names no paper row."""
    names = [e.label for e in entries if e.paper is None]
    if not names:
        return ""
    return f"; {', '.join(names)} {'has' if len(names) == 1 else 'have'} no paper row"


def throughput_table(summary: dict[str, dict[str, float]], entries: Sequence[PolicyEntry], note: str) -> Table:
    """Episodes per minute per core (60 / mean process CPU seconds per episode) and wall time."""
    rows = []
    for e in entries:
        cpu, wall = summary[e.label]["cpu_s"], summary[e.label]["wall_s"]
        rows.append([e.label, fmt(cpu, 3), fmt(60.0 / cpu if cpu > 0 else math.nan, 1), fmt(wall, 3)])
    return Table("Throughput", ["Model", "CPU s / episode", "Episodes / min / core", "Wall s / episode"], rows, note)


def per_scene_table(data: EpisodeValues, spec: BootstrapSpec, note: str) -> Table:
    """Main metrics split by scene, each with its interval over that scene's episodes."""
    scenes = sorted({scene for scene, _ in data.keys})
    by_scene = {scene: data.select(HEADLINE_METRICS).scene(scene) for scene in scenes}
    intervals = {scene: policy_intervals(part, spec) for scene, part in by_scene.items()}
    rows = [[label, scene, f"{len(by_scene[scene].keys)}",
             *(metric_cell(intervals[scene][label], key) for key in HEADLINE_METRICS)]
            for label in data.labels for scene in scenes]
    return Table("Per scene", ["Model", "Scene", "Episodes", *(METRIC_TITLES[key][0] for key in HEADLINE_METRICS)],
                 rows, note)
