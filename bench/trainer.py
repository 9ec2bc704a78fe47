"""The trainer end to end, today's code against an earlier revision's, on the same shards, interleaved.

    python -m bench.run --only trainer --trainer-data-root /data/datasets --trainer-baseline 195ab7c \
        --trainer-layouts 1x2,2x1

Each side runs its own ``python -m train.run`` (the baseline from a temporary ``git worktree`` of
``--trainer-baseline``, so its code is exactly that commit's) with one identical config: fine-tuning
only, 1 epoch on a fixed key-hash budget of train-split trajectories of ``hotel-real`` and
``eth-real``, ``preset=cpu`` (80x60, T = 10, batch 32, one loader worker, the trainer's thread
setting). Each *layout* ``PxT`` runs P processes of T torch threads: ``1x2`` is one process on both
cores; ``2x1`` is ``torchrun --nproc_per_node=2`` (DDP over gloo, batch 32 per rank) with one thread
each. Windows/s is the trainer's own figure (``metrics.csv``: training windows over the
seconds of the training loop, loader and optimiser included); CPU-s per 1,000 windows counts the
whole process tree (start-up and validation included). Today's trainer runs twice per round and layout:
on an empty frame cache (``train.frame_cache``; it decodes every PNG and fills the cache, as a run's first
epoch does) and again on the filled cache (as every later epoch, and every later run at the same input
size, does); each command gets its own ``SOCNAV_CACHE_DIR``. Rounds alternate baseline and current, so
all sides see the same machine load; the speed-up is the ratio of medians, per layout and best against best.
"""

from __future__ import annotations

import csv
import logging
import os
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
from common.paths import CACHE_DIR_ENV, REPO_ROOT

log = logging.getLogger(__name__)
DATASETS: Final = ("hotel-real", "eth-real")
BASELINE: Final = "baseline"
COLD: Final = "current, cold cache"
WARM: Final = "current, warm cache"
SIDES: Final = (BASELINE, COLD, WARM)


@dataclass(frozen=True)
class TrainerRun:
    """Attributes: side (``baseline`` | ``current``); layout (``PxT``: processes x threads); windows trained; windows_per_s (training loop);
    cpu_s (whole process tree); wall_s (whole command)."""

    side: str
    layout: str
    windows: int
    windows_per_s: float
    cpu_s: float
    wall_s: float


def _overrides(data_root: Path, trajectories: int, out_dir: Path) -> list[str]:
    return ["preset=cpu", "stages.pretrain.enabled=false", f"stages.finetune.datasets=[{','.join(DATASETS)}]",
            f"stages.finetune.max_trajectories={trajectories}", "stages.finetune.epochs=1", f"data.root={data_root}",
            "progress=false", f"hydra.run.dir={out_dir}"]


def parse_layout(layout: str) -> tuple[int, int]:
    """``"2x1"`` -> (2 processes, 1 thread each).

    Raises:
        ValueError: not ``PxT`` with positive integers.
    """
    processes, sep, threads = layout.partition("x")
    if not (sep and processes.isdigit() and threads.isdigit() and int(processes) > 0 and int(threads) > 0):
        raise ValueError(f"--trainer-layouts: {layout!r} is not PxT (processes x threads, e.g. 1x2 or 2x1)")
    return int(processes), int(threads)


def trainer_command(layout: str, overrides: list[str]) -> list[str]:
    """``python -m train.run`` for one process, ``torchrun --standalone --nproc_per_node=P`` for more."""
    processes, threads = parse_layout(layout)
    launcher = [sys.executable, "-m"] if processes == 1 else [
        sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={processes}", "-m"]
    return [*launcher, "train.run", *overrides, f"threads={threads}"]


def run_trainer(side: str, layout: str, code_dir: Path, overrides: list[str], out_dir: Path,
                env: dict[str, str]) -> TrainerRun:
    """One training command from ``code_dir`` (its code, this interpreter's packages), with ``env`` added."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(trainer_command(layout, overrides), cwd=code_dir, capture_output=True, text=True,
                          env={**os.environ, **env})
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{side} trainer ({layout}) failed ({done.returncode}): {done.stderr[-2000:]}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(out_dir / "metrics.csv") as handle:
        row = list(csv.DictReader(handle))[-1]
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return TrainerRun(side, layout, int(row["train_windows"]), float(row["windows_per_s"]), cpu, wall)


def compare(baseline_rev: str, data_root: Path, trajectories: int, rounds: int,
            layouts: tuple[str, ...]) -> list[TrainerRun]:
    """Per round and layout: the baseline, today's trainer with an empty frame cache (it fills it as it
    decodes), then today's trainer again on that cache, ``rounds`` times."""
    for layout in layouts:
        parse_layout(layout)
    runs: list[TrainerRun] = []
    with tempfile.TemporaryDirectory(prefix="bench-trainer-") as tmp:
        baseline_dir = Path(tmp) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", str(baseline_dir), baseline_rev], cwd=REPO_ROOT,
                       check=True, capture_output=True)
        try:
            for k in range(rounds):
                for layout in layouts:
                    cache = {CACHE_DIR_ENV: str(Path(tmp) / f"cache-{layout}-{k}")}  # empty for COLD, filled for WARM
                    for side, code in ((BASELINE, baseline_dir), (COLD, REPO_ROOT), (WARM, REPO_ROOT)):
                        out = Path(tmp) / f"{SIDES.index(side)}-{layout}-{k}"
                        runs.append(run_trainer(side, layout, code, _overrides(data_root, trajectories, out), out,
                                                cache))
                        log.info("%s", runs[-1])
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(baseline_dir)], cwd=REPO_ROOT,
                           capture_output=True)
    return runs


def trainer_section(baseline_rev: str, data_root: Path, trajectories: int, rounds: int,
                    layouts: tuple[str, ...] = ("1x2",)) -> Section:
    runs = compare(baseline_rev, data_root, trajectories, rounds, layouts)
    rows, medians = [], {}
    for layout in layouts:
        for side in SIDES:
            mine = [r for r in runs if r.side == side and r.layout == layout]
            rate = statistics.median(r.windows_per_s for r in mine)
            cpu_per_k = statistics.median(1000 * r.cpu_s / r.windows for r in mine)
            medians[side, layout] = (rate, cpu_per_k)
            label = f"baseline {baseline_rev}" if side == BASELINE else side
            rows.append([label, layout, mine[0].windows, " / ".join(f"{r.windows_per_s:.0f}" for r in mine), rate,
                         cpu_per_k])

    def ratio(side: str, layout: str) -> str:
        (rate, cpu), (base_rate, base_cpu) = medians[side, layout], medians[BASELINE, layout]
        return f"**{rate / base_rate:.2f}x** windows/s ({base_cpu / cpu:.2f}x fewer CPU-s per window)"

    best = {side: max(layouts, key=lambda lay: medians[side, lay][0]) for side in SIDES}
    best_lines = [f"{side}: **{medians[side, best[side]][0] / medians[BASELINE, best[BASELINE]][0]:.2f}x** "
                  f"({best[side]} against the baseline's {best[BASELINE]})" for side in (COLD, WARM)]
    body = [
        f"Fine-tune 1 epoch on {trajectories} train-split trajectories of {' + '.join(DATASETS)} (key-hash budget), "
        "preset=cpu (80x60, T=10, batch 32 per process, 1 loader worker per process); layout PxT = P processes "
        "(torchrun DDP when P > 1) of T threads. Each round and layout runs the baseline, then today's trainer on "
        f"an empty frame cache ({COLD}: it decodes every PNG and fills the cache, what the first epoch of a run "
        f"does), then today's trainer again on that cache ({WARM}: what every later epoch, and every later run on "
        "the same shards and input size, does).", "",
        *table(["trainer", "layout", "windows / epoch", "windows/s per round", "windows/s (median)",
                "CPU-s per 1,000 windows (median)"], rows), "",
        "Speed-up, same layout: " + "; ".join(f"{layout}: {COLD} {ratio(COLD, layout)}, {WARM} {ratio(WARM, layout)}"
                                              for layout in layouts) + ".",
        "**Best layout against best layout:** " + "; ".join(best_lines) + ".",
    ]
    return Section("trainer", "Trainer throughput: current vs baseline (same shards, same config)", tuple(body))
