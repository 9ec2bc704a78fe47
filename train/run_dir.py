"""A training run directory's life cycle, as the factory's ``out_dir``: fresh, resumable, complete — or refused.

A run writes its resolved config (``config.yaml``) before its first step. Re-running the same
command on the same directory resumes after the last completed epoch (``checkpoints/last.pt``) or, when
``results.json`` says the run finished, reports "already complete" and trains nothing; a different
config is refused with the keys that differ, unless ``overwrite=true``, which removes what a training
run writes there (nothing else) and starts fresh. Keys that change how a run executes but not what it
learns (:data:`EXECUTION_KEYS`) are left out of the comparison: a run may resume on other hardware,
with another number of loader workers or with its datasets moved (their content is compared through
the checkpoint's manifest hashes).
"""

from __future__ import annotations

import csv
import enum
import json
import logging
import shutil
from pathlib import Path
from typing import Any, Final

import yaml
from omegaconf import DictConfig, OmegaConf

from common.errors import ConfigError
from factory.dataset.outdir import describe_difference, flatten
from train.config import TrainConfig

log = logging.getLogger(__name__)
CONFIG_NAME: Final = "config.yaml"
RESULTS_NAME: Final = "results.json"
CHECKPOINT_DIR: Final = "checkpoints"
LOG_FILES: Final = ("metrics.csv", "steps.csv")
RUN_FILES: Final = (CONFIG_NAME, RESULTS_NAME, *LOG_FILES)  # what a training run writes, with checkpoints/ and tb/
RUN_DIRS: Final = (CHECKPOINT_DIR, "tb")
EXECUTION_KEYS: Final = (
    "resume", "overwrite", "stop_after_epochs", "device", "amp", "threads", "progress", "out_dir", "log_every",
    "data.root", "data.workers", "data.prefetch_batches", "data.frame_cache", "stages.pretrain.datasets",
    "stages.finetune.datasets",
)


class RunDirState(enum.Enum):
    FRESH = "fresh"
    RESUME = "resume"
    COMPLETE = "complete"


def content_config(cfg: DictConfig | dict[str, Any]) -> dict[str, Any]:
    """The flattened config without :data:`EXECUTION_KEYS` (what decides the weights a run learns)."""
    tree = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else cfg
    return {k: v for k, v in flatten(tree).items()
            if not any(k == e or k.startswith(e + ".") for e in EXECUTION_KEYS)}


def schema_defaults() -> dict[str, Any]:
    """The flattened defaults of the training schema: a run dir written before a setting existed is
    compared as if it had that setting's default (it trained with it)."""
    return flatten(OmegaConf.to_container(OmegaConf.structured(TrainConfig), throw_on_missing=False))


def _holds_run(out_dir: Path) -> bool:
    return any((out_dir / name).exists() for name in (*RUN_FILES, *RUN_DIRS))


def clear_run(out_dir: Path) -> None:
    """Remove what a training run writes in ``out_dir`` (config, results, logs, checkpoints, tb) — nothing else."""
    for name in RUN_FILES:
        (out_dir / name).unlink(missing_ok=True)
    for name in RUN_DIRS:
        shutil.rmtree(out_dir / name, ignore_errors=True)


def prepare_run_dir(cfg: DictConfig, out_dir: Path) -> RunDirState:
    """Decide what this invocation does with ``out_dir`` (clearing it on ``overwrite=true``).

    Raises:
        ConfigError: ``out_dir`` holds a run of another config, or training files without a config.
    """
    if cfg.overwrite and _holds_run(out_dir):
        log.info("overwrite=true: removing the training run in %s", out_dir)
        clear_run(out_dir)
    previous_path = out_dir / CONFIG_NAME
    if not previous_path.is_file():
        if _holds_run(out_dir):
            raise ConfigError("out_dir", f"{out_dir} holds training files but no {CONFIG_NAME}; use another "
                                         "out_dir, or overwrite=true to replace them")
        return RunDirState.FRESH
    previous = yaml.safe_load(previous_path.read_text()) or {}
    old, new = content_config(previous), content_config(cfg)
    old = {**{k: v for k, v in schema_defaults().items() if k in new and k not in old}, **old}
    if old != new:
        raise ConfigError("out_dir", f"{out_dir} holds a training run of another config ({describe_difference(old, new)});"
                                     " use another out_dir, or overwrite=true to replace it")
    if _finished(out_dir):
        return RunDirState.COMPLETE
    return RunDirState.RESUME if (out_dir / CHECKPOINT_DIR / "last.pt").is_file() else RunDirState.FRESH


def _finished(out_dir: Path) -> bool:
    path = out_dir / RESULTS_NAME
    return path.is_file() and bool(json.loads(path.read_text()).get("finished"))


def trim_logs(out_dir: Path, progress: dict[str, Any]) -> None:
    """Drop log rows written after the checkpoint a run resumes from (a run killed between writing an
    epoch's row and its checkpoint would otherwise log that epoch twice)."""
    done_epochs = {progress["stage"]: progress["epoch"], **{s: None for s in progress["completed_stages"]}}

    def kept(row: dict[str, str]) -> bool:
        if "epoch" in row:
            limit = done_epochs.get(row["stage"], 0)
            return limit is None or int(row["epoch"]) < limit
        return int(row["global_step"]) <= int(progress["global_step"])

    for name in LOG_FILES:
        path = out_dir / name
        if not path.is_file():
            continue
        with open(path, newline="") as handle:
            reader = csv.DictReader(handle)
            fields, rows = reader.fieldnames or [], list(reader)
        keep = [r for r in rows if kept(r)]
        if len(keep) != len(rows):
            with open(path, "w", newline="") as handle:
                writer = csv.DictWriter(handle, fieldnames=fields)
                writer.writeheader()
                writer.writerows(keep)
            log.info("resume: dropped %d row(s) of %s logged after the checkpoint", len(rows) - len(keep), name)
