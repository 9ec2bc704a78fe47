"""The trainer end to end, today's code against an earlier revision's, on the same shards, interleaved.

    python -m bench.run --only trainer --trainer-data-root /data/datasets --trainer-baseline 195ab7c

Each side runs its own ``python -m train.run`` (the baseline from a temporary ``git worktree`` of
``--trainer-baseline``, so its code is exactly that commit's) with one identical config: fine-tuning
only, 1 epoch on a fixed key-hash budget of train-split trajectories of ``hotel-real`` and
``eth-real``, ``preset=cpu`` (80x60, T = 10, batch 32, one loader worker, the trainer's thread
setting). Windows/s is the trainer's own figure (``metrics.csv``: training windows over the
seconds of the training loop, loader and optimiser included); CPU-s per 1,000 windows counts the
whole process tree (start-up and validation included). Rounds alternate baseline and current, so
both see the same machine load; the speed-up is the ratio of medians.
"""

from __future__ import annotations

import csv
import logging
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from bench.report import Section, table
from common.paths import REPO_ROOT

log = logging.getLogger(__name__)
DATASETS: Final = ("hotel-real", "eth-real")


@dataclass(frozen=True)
class TrainerRun:
    """Attributes: side (``baseline`` | ``current``); windows trained; windows_per_s (training loop);
    cpu_s (whole process tree); wall_s (whole command)."""

    side: str
    windows: int
    windows_per_s: float
    cpu_s: float
    wall_s: float


def _overrides(data_root: Path, trajectories: int, out_dir: Path) -> list[str]:
    return ["preset=cpu", "stages.pretrain.enabled=false", f"stages.finetune.datasets=[{','.join(DATASETS)}]",
            f"stages.finetune.max_trajectories={trajectories}", "stages.finetune.epochs=1", f"data.root={data_root}",
            "progress=false", f"hydra.run.dir={out_dir}"]


def run_trainer(side: str, code_dir: Path, overrides: list[str], out_dir: Path) -> TrainerRun:
    """One ``python -m train.run`` from ``code_dir`` (its code, this interpreter's packages)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "train.run", *overrides], cwd=code_dir, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{side} trainer failed ({done.returncode}): {done.stderr[-2000:]}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(out_dir / "metrics.csv") as handle:
        row = list(csv.DictReader(handle))[-1]
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return TrainerRun(side, int(row["train_windows"]), float(row["windows_per_s"]), cpu, wall)


def compare(baseline_rev: str, data_root: Path, trajectories: int, rounds: int) -> list[TrainerRun]:
    """Alternate baseline and current runs ``rounds`` times."""
    runs: list[TrainerRun] = []
    with tempfile.TemporaryDirectory(prefix="bench-trainer-") as tmp:
        baseline_dir = Path(tmp) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", str(baseline_dir), baseline_rev], cwd=REPO_ROOT,
                       check=True, capture_output=True)
        try:
            for k in range(rounds):
                for side, code in (("baseline", baseline_dir), ("current", REPO_ROOT)):
                    out = Path(tmp) / f"{side}-{k}"
                    runs.append(run_trainer(side, code, _overrides(data_root, trajectories, out), out))
                    log.info("%s", runs[-1])
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(baseline_dir)], cwd=REPO_ROOT,
                           capture_output=True)
    return runs


def trainer_section(baseline_rev: str, data_root: Path, trajectories: int, rounds: int) -> Section:
    runs = compare(baseline_rev, data_root, trajectories, rounds)
    rows, medians = [], {}
    for side in ("baseline", "current"):
        mine = [r for r in runs if r.side == side]
        rate = statistics.median(r.windows_per_s for r in mine)
        cpu_per_k = statistics.median(1000 * r.cpu_s / r.windows for r in mine)
        medians[side] = (rate, cpu_per_k)
        label = f"baseline {baseline_rev}" if side == "baseline" else "current"
        rows.append([label, mine[0].windows, " / ".join(f"{r.windows_per_s:.0f}" for r in mine), rate, cpu_per_k])
    speedup = medians["current"][0] / medians["baseline"][0]
    cpu_ratio = medians["baseline"][1] / medians["current"][1]
    body = [
        f"Fine-tune 1 epoch on {trajectories} train-split trajectories of {' + '.join(DATASETS)} (key-hash budget), "
        "preset=cpu (80x60, T=10, batch 32, 1 loader worker); rounds alternate baseline and current.", "",
        *table(["trainer", "windows / epoch", "windows/s per round", "windows/s (median)",
                "CPU-s per 1,000 windows (median)"], rows), "",
        f"**Speed-up: {speedup:.2f}x windows/s** ({cpu_ratio:.2f}x fewer CPU-seconds per window, whole process).",
    ]
    return Section("trainer", "Trainer throughput: current vs baseline (same shards, same config)", tuple(body))
