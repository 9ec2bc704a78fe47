"""``python -m evaluate.learning_curve``: closed-loop metrics of trained checkpoints against the windows they saw.

    python -m evaluate.learning_curve --baselines REPORT --out DIR \\
        --run cpu=outputs/train/A:reports/A --run cpu_2k=outputs/train/B:reports/B ...

Each ``--run LABEL=TRAIN_DIR:REPORT_DIR`` pairs a training run directory (its ``metrics.csv`` gives
the windows trained on, all stages) with the evaluation report of its checkpoint; ``--baselines`` is
a report of the baselines on the same episodes (ORCA, SFM, GT, CV). The runs are paired with the
baselines on their shared episodes (:mod:`evaluate.compare`: the same pedestrians, refused otherwise).
``DIR`` gets ``learning_curve.md`` (per run: windows seen, every metric with its 95% bootstrap
interval, and the paired difference to the reference, ``cv`` by default) and ``learning_curve.png``
(each metric against windows seen, with the intervals, the baselines as bands; runs of one budget
— seeds — side by side, the line through their mean).
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from common.errors import FactoryError, InputFileError
from evaluate.compare import load_comparison
from evaluate.comparison import bootstrap_note, difference_table, means_table, paired_differences, policy_intervals
from evaluate.statistics import BootstrapSpec, Interval
from evaluate.tables import METRIC_TITLES, Table, to_markdown

METRICS: Final = ("collisions", "success", "ade_m", "fde_m", "social_score", "social_score_nogroup")
BASELINES: Final = ("orca", "sfm", "gt", "cv")


@dataclass(frozen=True)
class CurveRun:
    """Attributes: label; train_dir (its metrics.csv); report (its evaluation report dir); windows (trained on);
    train_lv, val_lv: the velocity loss ``Lv`` of the run's last epoch on its train and validation windows
    (None where not logged)."""

    label: str
    train_dir: Path
    report: Path
    windows: int
    train_lv: float | None = None
    val_lv: float | None = None


def last_epoch(train_dir: Path) -> dict[str, str]:
    """The last row of a run's ``metrics.csv`` (its final epoch, whatever the stage).

    Raises:
        InputFileError: no metrics.csv, or no windows_seen column.
    """
    path = train_dir / "metrics.csv"
    if not path.is_file():
        raise InputFileError(path, "no metrics.csv: not a training run directory")
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows or not rows[-1].get("windows_seen"):
        raise InputFileError(path, "no windows_seen column (a run of an older trainer)")
    return rows[-1]


def windows_seen(train_dir: Path) -> int:
    """Windows a run trained on, over all its stages (``metrics.csv``'s last ``windows_seen``)."""
    return int(last_epoch(train_dir)["windows_seen"])


def _number(text: str | None) -> float | None:
    return float(text) if text not in (None, "", "nan") else None


def parse_run(text: str) -> CurveRun:
    """``LABEL=TRAIN_DIR:REPORT_DIR``."""
    label, sep, dirs = text.partition("=")
    train_dir, sep2, report = dirs.partition(":")
    if not (sep and sep2 and label and train_dir and report):
        raise ValueError(f"--run {text!r}: expected LABEL=TRAIN_DIR:REPORT_DIR")
    last = last_epoch(Path(train_dir))
    return CurveRun(label, Path(train_dir), Path(report), int(last["windows_seen"]), _number(last.get("train_lv")),
                    _number(last.get("val_lv")))


def curve_tables(runs: Sequence[CurveRun], baselines: Path, reference: str, spec: BootstrapSpec) -> tuple[
        list[Table], dict[str, dict[str, Interval]]]:
    """The runs' and baselines' means with intervals, and each run's paired difference to ``reference``."""
    comparison = load_comparison([str(baselines), *(str(r.report) for r in runs)], METRICS, intersect=False)
    data = comparison.data
    checkpoint_labels = comparison.checkpoints
    if len(checkpoint_labels) != len(runs):
        raise InputFileError(runs[0].report, f"expected one checkpoint row per run report, found {checkpoint_labels}")
    renamed = dict(zip(checkpoint_labels, (r.label for r in runs)))
    values = {renamed.get(label, label): v for label, v in data.values.items()}
    data = type(data)(data.keys, data.metrics, values)
    intervals = policy_intervals(data, spec)
    means = means_table("Closed-loop metrics [95% interval]", {r.label: intervals[r.label] for r in runs}
                        | {b: intervals[b] for b in BASELINES if b in intervals}, METRICS,
                        bootstrap_note(spec, len(data.keys), paired=False))
    loss = lambda value: "-" if value is None else f"{value:.4f}"  # noqa: E731
    windows = Table("Training windows seen (all stages) and the last epoch's velocity loss",
                    ["Run", "Windows", "Train Lv", "Validation Lv"],
                    [[r.label, f"{r.windows:,}", loss(r.train_lv), loss(r.val_lv)] for r in runs])
    diffs = paired_differences(data, [(r.label, reference) for r in runs], spec)
    difference = difference_table(f"Difference to {reference}", diffs, ("collisions", "success", "ade_m", "fde_m",
                                  "social_score"), bootstrap_note(spec, len(data.keys), paired=True))
    return [windows, means, difference], intervals


def repeat_indices(windows: Sequence[int]) -> list[int]:
    """For each run, how many earlier runs saw the same windows (0 for a budget's first run, 1 for its next
    seed, ...): the plot draws a budget's runs 4% apart and alternates their labels."""
    return [list(windows[:i]).count(w) for i, w in enumerate(windows)]


def curve_figure(path: Path, runs: Sequence[CurveRun], intervals: dict[str, dict[str, Interval]]) -> None:
    """Each metric against windows seen (log scale), the runs with their intervals, the baselines as bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401  (matplotlib.ticker.NullFormatter)

    metrics = METRICS[:5]
    fig, axes = plt.subplots(1, len(metrics), figsize=(4 * len(metrics), 3.6))
    repeats = repeat_indices([r.windows for r in runs])
    x = np.array([r.windows * 1.04 ** k for r, k in zip(runs, repeats)], float)
    budgets = sorted({r.windows for r in runs})
    colours = dict(zip(BASELINES, ("tab:green", "tab:purple", "tab:gray", "tab:orange")))
    for ax, metric in zip(axes, metrics):
        for name in BASELINES:
            if name in intervals:
                band = intervals[name][metric]
                ax.axhline(band.estimate, lw=1, ls="--", color=colours[name], label=name)
                ax.axhspan(band.low, band.high, color=colours[name], alpha=0.10)
        est = np.array([intervals[r.label][metric].estimate for r in runs])
        low = np.array([intervals[r.label][metric].low for r in runs])
        high = np.array([intervals[r.label][metric].high for r in runs])
        ax.errorbar(x, est, yerr=[est - low, high - est], fmt="o", color="black", capsize=3, label="DeepSocNav")
        means = [np.mean([e for r, e in zip(runs, est) if r.windows == b]) for b in budgets]
        ax.plot(budgets, means, "-", color="black", lw=1)  # through the mean over seeds of each budget
        for r, xi, yi, k in zip(runs, x, est, repeats):  # seeds of one budget: labels alternate below
            ax.annotate(r.label, (xi, yi), textcoords="offset points", xytext=(4, 4 - 14 * (k % 2)), fontsize=7)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())  # decade labels only: no overlap
        ax.set_xlabel("training windows seen")
        ax.set_title(METRIC_TITLES[metric][0], fontsize=10)
    axes[0].legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m evaluate.learning_curve", description=__doc__.splitlines()[0])
    parser.add_argument("--run", action="append", required=True, help="LABEL=TRAIN_DIR:REPORT_DIR (in budget order)")
    parser.add_argument("--baselines", type=Path, required=True, help="report of the baselines on the same episodes")
    parser.add_argument("--reference", default="cv", help="the paired differences' reference row (default cv)")
    parser.add_argument("--out", type=Path, required=True, help="directory for learning_curve.md / .png")
    parser.add_argument("--resamples", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        runs = [parse_run(text) for text in args.run]
        tables, intervals = curve_tables(runs, args.baselines, args.reference, BootstrapSpec(args.resamples, args.seed,
                                                                                            0.95))
    except (FactoryError, ValueError) as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    sources = "\n".join(f"- `{r.label}`: training run `{r.train_dir}`, evaluation `{r.report}`" for r in runs)
    preamble = f"Baselines: `{args.baselines}`.\n\n{sources}\n\n![learning curve](learning_curve.png)"
    (args.out / "learning_curve.md").write_text(to_markdown("Learning curve", preamble, tables))
    curve_figure(args.out / "learning_curve.png", runs, intervals)
    sys.stdout.write(f"wrote {args.out / 'learning_curve.md'} and learning_curve.png\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
