"""Report tables as Markdown, HTML and plain text, and the cells they hold.

A :class:`Table` is strings only; the report (:mod:`evaluate.report`), the paired comparisons
(:mod:`evaluate.comparison`) and ``python -m evaluate.compare`` build them, and this module renders
them. A metric's cell is its value and its bootstrap interval (:mod:`evaluate.statistics`):
``0.521 [0.411, 0.644]``, both with the metric's digits.
"""

from __future__ import annotations

import html
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

from evaluate.statistics import Interval

# metric key (evaluate.metrics, a column of episodes.csv) -> (column title, digits after the point)
METRIC_TITLES: Final = {
    "social_score": ("Social score", 3),
    "social_score_nogroup": ("Social (no group mates)", 3),
    "collisions": ("Collisions / episode", 3),
    "ped_collisions": ("Pedestrian collisions", 3),
    "obstacle_collisions": ("Obstacle collisions", 3),
    "collided": ("Episodes with a collision", 3),
    "success": ("Success", 3),
    "time_to_goal_s": ("Time to goal [s]", 2),
    "ade_m": ("ADE [m]", 2),
    "fde_m": ("FDE [m]", 2),
    "closest_goal_m": ("Closest to the goal [m]", 2),
    "path_length_m": ("Path length [m]", 2),
    "path_length_ratio": ("Path length ratio", 2),
    "min_ped_distance_m": ("Min distance to a pedestrian [m]", 2),
    "duration_s": ("Duration [s]", 2),
    "ped_collisions_in_view": ("Pedestrian collisions in view 1 s before", 3),
    "ped_collisions_behind": ("Pedestrian collisions from behind", 3),
}


@dataclass(frozen=True)
class Table:
    """A report table: a title, a header row, string cells and an optional note."""

    title: str
    headers: list[str]
    rows: list[list[str]]
    note: str = ""


def fmt(value: float | None, digits: int = 3) -> str:
    """A cell: ``-`` for missing / NaN, else fixed-point."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if math.isinf(value):
        return "inf"
    return f"{value:.{digits}f}"


def interval_cell(interval: Interval, digits: int = 3, difference: bool = False) -> str:
    """``value [low, high]``; the value alone when it has no interval, ``-`` when undefined.

    With ``difference``, a bound that is not zero but rounds to zero at ``digits`` gets one
    significant digit (``-0.0003``), so an interval that excludes zero never looks as if it touched it.
    """
    if math.isnan(interval.low) or math.isnan(interval.high):
        return fmt(interval.estimate, digits)
    low, high = (_bound(b, digits) if difference else fmt(b, digits) for b in (interval.low, interval.high))
    return f"{fmt(interval.estimate, digits)} [{low}, {high}]"


def _bound(value: float, digits: int) -> str:
    if value != 0.0 and round(value, digits) == 0.0:
        return f"{value:.1g}"
    return fmt(value + 0.0, digits)  # + 0.0: no "-0.000"


def metric_cell(intervals: dict[str, Interval], key: str) -> str:
    """The cell of metric ``key`` (its digits from :data:`METRIC_TITLES`) from a label's intervals."""
    return interval_cell(intervals[key], METRIC_TITLES[key][1])


def to_text(table: Table) -> str:
    """A table as aligned plain text (title, header, rule, rows, note), for a terminal."""
    widths = [max(len(row[i]) for row in [table.headers, *table.rows]) for i in range(len(table.headers))]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()

    lines = [table.title, line(table.headers), line(["-" * w for w in widths])]
    lines += [line(row) for row in table.rows]
    return "\n".join(lines + ([table.note] if table.note else []))


def markdown_table(table: Table) -> list[str]:
    """A table as Markdown lines (``## title``, the table, its note)."""
    lines = [f"## {table.title}", "", "| " + " | ".join(table.headers) + " |", "|" + "---|" * len(table.headers)]
    lines += ["| " + " | ".join(row) + " |" for row in table.rows]
    return lines + (["", table.note, ""] if table.note else [""])


def to_markdown(
    title: str, preamble: str, tables: Sequence[Table], figures: Sequence[tuple[str, str]] = (), terms: str = ""
) -> str:
    """The report as Markdown (``figures``: (caption, relative path); ``terms``: a definitions list)."""
    lines = [f"# {title}", "", preamble.rstrip(), ""]
    for t in tables:
        lines += markdown_table(t)
    if terms:
        lines += ["## Definitions", "", terms]
    if figures:
        lines += ["## Figures", ""] + [f"![{cap}]({path})" for cap, path in figures] + [""]
    return "\n".join(lines)


def to_html(title: str, preamble: str, tables: Sequence[Table], figures: Sequence[tuple[str, str]], terms: str) -> str:
    """The report as one self-contained HTML page (images referenced relatively; ``terms``: a definitions list)."""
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
        parts.append(f"<figure><img src='{esc(path)}' alt='{esc(caption)}'>"
                     f"<figcaption>{esc(caption)}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def _inline_html(text: str) -> str:
    """Escape, then Markdown's **bold**, *italic* and `code` as HTML."""
    out = html.escape(text, quote=False)
    out = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)
    out = re.sub(r"\*(.+?)\*", r"<i>\1</i>", out)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", out)
