"""The report directory: ``report.md``, ``report.html``, ``episodes.csv`` (plots and videos elsewhere).

Per-policy numbers are plain means over episodes of the per-episode metrics of
:mod:`evaluate.metrics`, except: ``success`` and ``collided`` are fractions of episodes,
``time_to_goal_s`` is averaged over successful episodes and ``path_length_ratio`` over episodes
whose ground truth moves. The paper's published values (:mod:`evaluate.paper`) sit beside ours.
"""

from __future__ import annotations

import csv
import html
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from evaluate.paper import ABLATION, DISTANCE, ablation_variant, paper_numbers
from evaluate.types import EpisodeRecord, EpisodeSpec, PolicyEntry

METRIC_KEYS: Final = (
    "social_score", "social_score_nogroup", "ped_collisions", "obstacle_collisions", "collisions", "collided",
    "success", "time_to_goal_s", "ade_m", "fde_m", "closest_goal_m", "path_length_m", "path_length_ratio",
    "min_ped_distance_m", "duration_s",
)


def definitions(radii_m: Sequence[float], costs: Sequence[float], body_radius_m: float, success_radius_m: float) -> str:
    """The report's metric definitions (Markdown list) for the configured circles, bodies and goal.

    Args:
        radii_m, costs: the social score's circles (``metrics``), metres; body_radius_m: ``humans``;
        success_radius_m: the goal circle (``episodes``), metres.
    """
    circles, prices = " / ".join(f"{float(r)}" for r in radii_m), " / ".join(f"{c:g}" for c in costs)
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
"""


@dataclass(frozen=True)
class Table:
    """A report table: a title, a header row, string cells and an optional note."""

    title: str
    headers: list[str]
    rows: list[list[str]]
    note: str = ""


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


def fmt(value: float | None, digits: int = 3) -> str:
    """A cell: ``-`` for missing / NaN, else fixed-point."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if math.isinf(value):
        return "inf"
    return f"{value:.{digits}f}"


def build_tables(summary: dict[str, dict[str, float]], entries: Sequence[PolicyEntry]) -> list[Table]:
    """The paper's three tables (ablations only with several checkpoints) plus ours."""
    ablation = [e for e in entries if e.checkpoint is not None]
    social, distance = [], []
    for e in entries:
        s, p = summary[e.label], paper_numbers(e, len(ablation))
        social.append([e.label, fmt(s["social_score"]), fmt(p["social_score"]), fmt(s["social_score_nogroup"]),
                       fmt(s["collisions"]), fmt(p["collisions"]), fmt(s["collided"]), fmt(s["success"]),
                       fmt(p["success"])])
        distance.append([e.label, fmt(s["ade_m"], 2), fmt(p["ade_m"], 2), fmt(s["fde_m"], 2), fmt(p["fde_m"], 2)])
    distance.append(["NaviGAN (paper only)", "-", fmt(DISTANCE["navigan"][0], 2), "-", fmt(DISTANCE["navigan"][1], 2)])
    tables = [
        Table("Social results (paper: Social results in online evaluation)",
              ["Model", "Social score", "paper", "Social (no group mates)", "Collisions / episode", "paper",
               "Episodes with a collision", "Success", "paper"], social,
              "Paper rows: GT, RVO (Unity NavMesh; ours: RVO2 ORCA), SFM, DeepSocNav" + _no_paper_row(entries)
              + ". The paper does not say whether the agent's group mates count: 'no group mates' leaves them out."),
        Table("Distance results (paper: Distance relative to GT during testing)",
              ["Model", "ADE [m]", "paper", "FDE [m]", "paper"], distance),
    ]
    if len(ablation) > 1:
        rows = []
        for e in ablation:
            s, variant = summary[e.label], ablation_variant(e.label)
            p = ABLATION.get(variant, (None,) * 4)
            rows.append([e.label, fmt(s["social_score"]), fmt(p[0]), fmt(s["collisions"]), fmt(p[1]),
                         fmt(s["ade_m"], 2), fmt(p[2], 2), fmt(s["fde_m"], 2), fmt(p[3], 2)])
        tables.append(Table("Ablations (paper: Ablation results of online evaluation)",
                            ["Model", "Social score", "paper", "Collisions", "paper", "ADE [m]", "paper",
                             "FDE [m]", "paper"], rows, "Paper row matched by the variant name in the checkpoint path."))
    tables.append(Table("Other metrics", ["Model", "Episodes", "Timeouts", "Time to goal [s]", "Path length ratio",
                                          "Min distance to a pedestrian [m]", "Pedestrian / obstacle collisions"],
                        [[e.label, f"{summary[e.label]['episodes']:.0f}", f"{summary[e.label]['timeouts']:.0f}",
                          fmt(summary[e.label]["time_to_goal_s"], 2), fmt(summary[e.label]["path_length_ratio"], 2),
                          fmt(summary[e.label]["min_ped_distance_m"], 2),
                          f"{fmt(summary[e.label]['ped_collisions'])} / {fmt(summary[e.label]['obstacle_collisions'])}"]
                         for e in entries]))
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


def per_scene_table(records: Sequence[EpisodeRecord], episodes: Sequence[EpisodeSpec], labels: Sequence[str]) -> Table:
    """Main metrics split by scene."""
    scenes = sorted({e.scene for e in episodes})
    rows = []
    for label in labels:
        for scene in scenes:
            mine = [r for r in records if r.policy == label and episodes[r.episode].scene == scene]
            s = aggregate(mine)
            rows.append([label, scene, f"{len(mine)}", fmt(s["social_score"]), fmt(s["collisions"]),
                         fmt(s["success"]), fmt(s["ade_m"], 2), fmt(s["fde_m"], 2)])
    return Table("Per scene", ["Model", "Scene", "Episodes", "Social score", "Collisions", "Success", "ADE [m]",
                               "FDE [m]"], rows)


def to_markdown(
    title: str, preamble: str, tables: Sequence[Table], figures: Sequence[tuple[str, str]], terms: str
) -> str:
    """The report as Markdown (``figures``: (caption, relative path); ``terms``: :func:`definitions`)."""
    lines = [f"# {title}", "", preamble.rstrip(), ""]
    for t in tables:
        lines += [f"## {t.title}", "", "| " + " | ".join(t.headers) + " |", "|" + "---|" * len(t.headers)]
        lines += ["| " + " | ".join(row) + " |" for row in t.rows]
        lines += ["", t.note, ""] if t.note else [""]
    lines += ["## Definitions", "", terms]
    if figures:
        lines += ["## Figures", ""] + [f"![{cap}]({path})" for cap, path in figures] + [""]
    return "\n".join(lines)


def to_html(title: str, preamble: str, tables: Sequence[Table], figures: Sequence[tuple[str, str]], terms: str) -> str:
    """The report as one self-contained HTML page (images referenced relatively; ``terms``: :func:`definitions`)."""
    esc = html.escape
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(title)}</title><style>"
             "body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;margin:1em 0}"
             "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}td:first-child{text-align:left}"
             "img{max-width:100%;margin:0.5em 0}</style></head><body>", f"<h1>{esc(title)}</h1>"]
    parts += [f"<p>{esc(line)}</p>" for line in preamble.strip().splitlines() if line.strip()]
    for t in tables:
        parts.append(f"<h2>{esc(t.title)}</h2><table><tr>" + "".join(f"<th>{esc(h)}</th>" for h in t.headers) + "</tr>")
        parts += ["<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>" for row in t.rows]
        parts.append("</table>" + (f"<p><i>{esc(t.note)}</i></p>" if t.note else ""))
    parts.append("<h2>Definitions</h2><ul>")
    items = re.split(r"^- ", terms.replace("\n  ", " "), flags=re.MULTILINE)
    parts += [f"<li>{_inline_html(item.strip())}</li>" for item in items if item.strip()]
    parts.append("</ul>")
    for caption, path in figures:
        parts.append(f"<figure><img src='{esc(path)}' alt='{esc(caption)}'><figcaption>{esc(caption)}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def _inline_html(text: str) -> str:
    """Escape, then Markdown's **bold**, *italic* and `code` as HTML."""
    out = html.escape(text, quote=False)
    out = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)
    out = re.sub(r"\*(.+?)\*", r"<i>\1</i>", out)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", out)


def write_episodes_csv(path: Path, records: Sequence[EpisodeRecord], episodes: Sequence[EpisodeSpec]) -> None:
    """One row per (policy, episode): identity, how it ended, every metric, timing."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["policy", "scene", "ped_id", "episode", "group_id", "end", "steps", *METRIC_KEYS,
                         "cpu_s", "wall_s"])
        for r in records:
            e = episodes[r.episode]
            writer.writerow([r.policy, e.scene, e.ped_id, e.index, e.group_id, r.end, len(r.positions_m) - 1,
                             *(repr(float(r.metrics.get(k, math.nan))) for k in METRIC_KEYS),
                             f"{r.cpu_s:.4f}", f"{r.wall_s:.4f}"])

