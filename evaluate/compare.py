"""``python -m evaluate.compare REPORT [REPORT ...]``: compare saved evaluations without re-running episodes.

Reads the ``episodes.csv`` of one or several reports (a report directory or the file itself) whose
episodes are the same pedestrians, pairs their rows by (scene, pedestrian id), and prints every
policy's means with their bootstrap intervals, the paired differences to a reference policy and the
pairwise differences among the checkpoints (:mod:`evaluate.comparison`; the same resamples as the
report, so one report's own ``episodes.csv`` gives back its own intervals). Exit 0, or 2 with one
line on bad input.

Rows: a checkpoint row is labelled ``<policy>[<name>]``, the name being the ablation variant in its
path or its training run's directory (longer tails of that path where two would look alike), so
checkpoints evaluated in separate runs stay apart. One label in two reports: kept once (the first) when both
hold the same values on the episodes they share (a baseline evaluated twice), else each gets
``@<report>``. Reports that hold different episodes are refused, or with ``--intersect`` paired on
the episodes all share (the dropped ones are counted in the output); reports evaluated under
different episode rules or metrics (their ``config.yaml``) are refused.

``--pool NAME=LABEL,LABEL,...`` adds a row ``NAME`` whose value on each episode is the mean of those rows'
(e.g. one recipe's seeds; NaN where any of them is undefined), compared like a checkpoint row. Its interval
is over episodes with those seeds fixed: it narrows the seed-to-seed noise of one checkpoint, and says
nothing of seeds not pooled.
"""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from common.errors import ConfigError, FactoryError, InputFileError
from common.paths import CONF_DIR
from evaluate.comparison import (
    HEADLINE_METRICS,
    EpisodeValues,
    bootstrap_note,
    choose_reference,
    means_table,
    paired_tables,
    policy_intervals,
)
from evaluate.episodes_csv import METRIC_KEYS, EpisodeKey, SavedPolicy, read_episodes_csv
from evaluate.paper import checkpoint_name
from evaluate.statistics import BootstrapSpec
from evaluate.tables import Table, to_markdown, to_text

# Settings of config.yaml that must agree for two reports' episodes to be the same episodes.
SAME_SETTINGS = ("episodes", "metrics", "humans")
FREE_SETTINGS = ("episodes.max_episodes", "episodes.ped_ids")  # choose episodes: checked by pairing instead


@dataclass(frozen=True)
class Row:
    """One report row to compare: its policy rows in one ``episodes.csv`` and the label it gets here."""

    label: str
    saved: SavedPolicy
    is_checkpoint: bool


@dataclass(frozen=True)
class Comparison:
    """Saved rows paired on their shared episodes: the values, which rows are checkpoints, what was done."""

    data: EpisodeValues
    checkpoints: list[str]
    notes: list[str]


def report_csv(path: str) -> Path:
    """A report directory's ``episodes.csv``, or the file given."""
    p = Path(path).expanduser()
    return p / "episodes.csv" if p.is_dir() else p


def unique_tails(paths: Sequence[Path]) -> dict[Path, str]:
    """Each path's shortest tail of components (``a/b``) that no other path in ``paths`` shares."""
    distinct = list(dict.fromkeys(paths))
    for depth in range(1, max((len(p.parts) for p in distinct), default=1) + 1):
        tails = {p: "/".join(p.parts[-depth:]) for p in distinct}
        if len(set(tails.values())) == len(distinct):
            return tails
    return {p: str(p) for p in distinct}


def checkpoint_names(paths: Sequence[str]) -> dict[str, str]:
    """Checkpoint path -> the name in its row's brackets: :func:`evaluate.paper.checkpoint_name` when
    those are all different, else the shortest distinct tails of the training runs' directories."""
    distinct = list(dict.fromkeys(paths))
    names = {p: checkpoint_name(p) for p in distinct}
    if len(set(names.values())) == len(distinct):
        return names
    run_dirs = {p: Path(p).parent.parent if Path(p).parent.name == "checkpoints" else Path(p).parent for p in distinct}
    tails = unique_tails(list(run_dirs.values()))
    names = {p: tails[run_dirs[p]] for p in distinct}
    return names if len(set(names.values())) == len(distinct) else {p: p for p in distinct}


def _settings(csv_path: Path) -> dict | None:
    """The report's settings that define its episodes (its ``config.yaml``), flattened; None without one."""
    config = csv_path.parent / "config.yaml"
    if not config.is_file():
        return None
    try:
        tree = OmegaConf.to_container(OmegaConf.load(config), resolve=False)
    except (yaml.YAMLError, OmegaConfBaseException) as exc:
        raise InputFileError(config, f"not a saved evaluation config: {exc}".splitlines()[0]) from None
    if not isinstance(tree, dict):
        raise InputFileError(config, "not a saved evaluation config (no mapping)")
    flat: dict = {}

    def walk(prefix: str, node: object) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                walk(f"{prefix}.{key}" if prefix else str(key), value)
        elif prefix not in FREE_SETTINGS:
            flat[prefix] = node

    walk("", {key: tree.get(key) for key in SAME_SETTINGS})
    return flat


@functools.cache
def per_checkpoint(policy: str) -> bool:
    """Whether policy ``policy`` has a report row per checkpoint (its ``conf/policies/<policy>.yaml``)."""
    path = CONF_DIR / "policies" / f"{policy}.yaml"
    return path.is_file() and bool(OmegaConf.load(path).get("per_checkpoint", False))


def check_same_settings(configs: dict[Path, dict | None]) -> list[str]:
    """Refuse reports whose episode rules, metrics or bodies differ (a one-line InputFileError naming the
    keys); returns notes on the reports that have no ``config.yaml`` to check."""
    known = [(path, c) for path, c in configs.items() if c is not None]
    for path, settings in known[1:]:
        first_path, first = known[0]
        keys = sorted(k for k in set(first) | set(settings) if first.get(k) != settings.get(k))
        if keys:
            shown = ", ".join(f"{k} ({first.get(k)!r} vs {settings.get(k)!r})" for k in keys[:3])
            raise InputFileError(path.parent / "config.yaml", f"evaluated under other settings than "
                                 f"{first_path.parent / 'config.yaml'}: {shown}{' ...' if len(keys) > 3 else ''}")
    unchecked = [str(path) for path, c in configs.items() if c is None]
    return [f"no config.yaml beside {', '.join(unchecked)}: its episode rules are not checked"] if unchecked else []


def label_rows(saved: Sequence[SavedPolicy]) -> tuple[list[Row], list[str]]:
    """The rows with their labels (see the module docstring); returns (rows, notes on merged or renamed rows).

    A row is a checkpoint's when episodes.csv names one, or (reports without that column) when its
    policy is a per-checkpoint one.
    """
    names = checkpoint_names([s.checkpoint for s in saved if s.checkpoint])
    rows = []
    for s in saved:
        base = s.label.split("[")[0]
        rows.append(Row(f"{base}[{names[s.checkpoint]}]" if s.checkpoint else s.label, s,
                        bool(s.checkpoint) or per_checkpoint(base)))
    sources = unique_tails([s.source.parent for s in saved])
    out, notes = [], []
    for label in dict.fromkeys(r.label for r in rows):
        same = [r for r in rows if r.label == label]
        if len(same) == 1 or all(_same_values(same[0].saved, r.saved) for r in same[1:]):
            out.append(same[0])
            if len(same) > 1:
                notes.append(f"{label}: the same values in {', '.join(sources[r.saved.source.parent] for r in same)} "
                             "(kept once)")
            continue
        renamed = [replace(r, label=f"{label}@{sources[r.saved.source.parent]}") for r in same]
        out += renamed
        notes.append(f"{label}: different values in several reports, shown as {', '.join(r.label for r in renamed)}")
    return out, notes


def _same_values(a: SavedPolicy, b: SavedPolicy) -> bool:
    """The same values on every episode both hold (at least one)."""
    shared = [k for k in a.keys if k in set(b.keys)]
    rows_a, rows_b = [a.keys.index(k) for k in shared], [b.keys.index(k) for k in shared]
    return bool(shared) and np.array_equal(a.values[rows_a], b.values[rows_b], equal_nan=True)


def pair_episodes(rows: Sequence[Row], intersect: bool, metrics: Sequence[str]) -> tuple[EpisodeValues, list[str]]:
    """The rows' values on the episodes they all hold, in the first row's order; returns (values, notes).

    Raises:
        InputFileError: two rows hold different episodes and ``intersect`` is off.
    """
    first = rows[0].saved
    shared = set(first.keys).intersection(*(r.saved.keys for r in rows))
    notes = []
    for row in rows:
        dropped = len(row.saved.keys) - len(shared)
        if dropped and not intersect:
            other = next(r for r in rows if set(r.saved.keys) != set(row.saved.keys))
            raise InputFileError(row.saved.source, f"{row.saved.label} holds {len(row.saved.keys)} episodes, "
                                 f"{other.saved.label} of {other.saved.source} {len(other.saved.keys)}, "
                                 f"{len(shared)} shared: pass --intersect to pair on those")
        if dropped:
            notes.append(f"{row.label}: {dropped} of its {len(row.saved.keys)} episodes dropped (not in every report)")
    if not shared:
        raise InputFileError(first.source, "no episode (scene, ped_id) is shared by every policy compared")
    keys: tuple[EpisodeKey, ...] = tuple(k for k in first.keys if k in shared)
    values = {}
    for row in rows:
        where = {k: i for i, k in enumerate(row.saved.keys)}
        values[row.label] = row.saved.values[[where[k] for k in keys]]
    return EpisodeValues(keys, tuple(metrics), values), notes


def load_comparison(inputs: Sequence[str], metrics: Sequence[str], intersect: bool) -> Comparison:
    """Read, label and pair the reports ``inputs`` (directories or ``episodes.csv`` files)."""
    paths = [report_csv(p) for p in inputs]
    twice = [p for p in dict.fromkeys(paths) if paths.count(p) > 1]
    if twice:
        raise InputFileError(twice[0], "given twice")
    saved = [policy for path in paths for policy in read_episodes_csv(path, metrics)]
    unchecked = check_same_settings({path: _settings(path) for path in paths})
    rows, notes = label_rows(saved)
    data, dropped = pair_episodes(rows, intersect, metrics)
    return Comparison(data, [r.label for r in rows if r.is_checkpoint], unchecked + notes + dropped)


def require_rows(option: str, labels: Sequence[str], known: Sequence[str]) -> None:
    """Raises ConfigError naming ``option`` when one of ``labels`` is not among the rows ``known``."""
    unknown = [label for label in labels if label not in known]
    if unknown:
        raise ConfigError(option, f"{unknown[0]!r} is not among the policies compared: {', '.join(known)}")


def parse_pool(text: str) -> tuple[str, list[str]]:
    """``NAME=LABEL,LABEL,...`` -> (NAME, labels).

    Raises:
        ConfigError: not of that form, or fewer than two labels.
    """
    name, sep, labels = text.partition("=")
    chosen = [label for label in labels.split(",") if label]
    if not sep or not name or len(chosen) < 2:
        raise ConfigError("--pool", f"{text!r} is not NAME=LABEL,LABEL[,...] (two rows or more)")
    return name, chosen


def with_pools(comparison: Comparison, pools: Sequence[str]) -> Comparison:
    """``comparison`` with a pooled row per ``--pool`` (module docstring), after the rows it pools.

    Raises:
        ConfigError: a pooled label is not a row, or a pool's name is already one.
    """
    data = comparison.data
    values, checkpoints, notes = dict(data.values), list(comparison.checkpoints), list(comparison.notes)
    for text in pools:
        name, labels = parse_pool(text)
        require_rows("--pool", labels, list(values))
        if name in values:
            raise ConfigError("--pool", f"{name!r} is already a row")
        values[name] = np.mean([values[label] for label in labels], axis=0)
        checkpoints.append(name)
        notes.append(f"{name}: per-episode mean of {', '.join(labels)}")
    return Comparison(EpisodeValues(data.keys, data.metrics, values), checkpoints, notes)


def comparison_tables(comparison: Comparison, reference: str | None, pairwise: Sequence[str] | None,
                      spec: BootstrapSpec) -> list[Table]:
    """Means with intervals, the differences to ``reference``, the pairwise differences among ``pairwise``
    (default: the checkpoint rows)."""
    data = comparison.data
    intervals = policy_intervals(data, spec)
    means = means_table("Mean [interval]", intervals, data.metrics, bootstrap_note(spec, len(data.keys), paired=False))
    chosen = comparison.checkpoints if pairwise is None else list(pairwise)
    require_rows("--pairwise", chosen, data.labels)
    return [means, *paired_tables(data, reference, chosen, spec, data.metrics, data.metrics)]


def summary_lines(comparison: Comparison, inputs: Sequence[str]) -> list[str]:
    """What was compared: the reports, the episodes per scene, the notes."""
    scenes: dict[str, int] = {}
    for scene, _ in comparison.data.keys:
        scenes[scene] = scenes.get(scene, 0) + 1
    per_scene = ", ".join(f"{scene} {n}" for scene, n in scenes.items())
    first = (f"episodes: {len(comparison.data.keys)} ({per_scene}); policies: {len(comparison.data.labels)}; "
             f"reports: {', '.join(inputs)}")
    return [first, *comparison.notes]


def _parser() -> argparse.ArgumentParser:
    defaults = OmegaConf.load(CONF_DIR / "evaluate.yaml").report.bootstrap  # the report's own settings
    parser = argparse.ArgumentParser(prog="python -m evaluate.compare", description=__doc__.split("\n\n")[0])
    parser.add_argument("reports", nargs="+", help="report directories or their episodes.csv files")
    parser.add_argument("--reference", help="the row every other is compared with (default: cv when present)")
    parser.add_argument("--metrics", nargs="+", choices=METRIC_KEYS, default=list(HEADLINE_METRICS), metavar="KEY",
                        help=f"episodes.csv columns (default: {' '.join(HEADLINE_METRICS)}; any of "
                             f"{', '.join(METRIC_KEYS)})")
    parser.add_argument("--pairwise", nargs="*", metavar="LABEL",
                        help="rows compared with each other (default: the checkpoint rows; none: no labels)")
    parser.add_argument("--intersect", action="store_true", help="pair on the episodes every report holds")
    parser.add_argument("--pool", action="append", default=[], metavar="NAME=LABEL,LABEL",
                        help="add a row NAME: the per-episode mean of those rows (e.g. seeds); repeatable")
    parser.add_argument("--markdown", type=Path, metavar="PATH", help="also write the tables as Markdown")
    parser.add_argument("--resamples", type=int, default=int(defaults.resamples))
    parser.add_argument("--seed", type=int, default=int(defaults.seed))
    parser.add_argument("--confidence", type=float, default=float(defaults.confidence))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: print the comparison (and write ``--markdown``); returns the exit status (0 or 2)."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        spec = BootstrapSpec(args.resamples, args.seed, args.confidence)
    except ValueError as exc:
        parser.error(str(exc))
    try:
        comparison = with_pools(load_comparison(args.reports, args.metrics, args.intersect), args.pool)
        reference = choose_reference(args.reference, comparison.data.labels, "--reference")
        tables = comparison_tables(comparison, reference, args.pairwise, spec)
    except FactoryError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    lines = summary_lines(comparison, args.reports)
    sys.stdout.write("\n\n".join(["\n".join(lines), *(to_text(t) for t in tables)]) + "\n")
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(to_markdown("Comparison of saved evaluations", "\n\n".join(lines), tables))
    return 0


if __name__ == "__main__":
    sys.exit(main())
