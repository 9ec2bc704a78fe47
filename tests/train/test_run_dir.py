"""A training run directory behaves like the factory's out_dir: resume or 'already complete', refuse another
config with the keys that differ, replace on overwrite=true; 'best' and 'stopped' say what happened."""

from __future__ import annotations

import csv
import json
import logging
import subprocess
import sys
from pathlib import Path

import pytest

from common.errors import ConfigError
from common.paths import REPO_ROOT
from tests.train.conftest import TINY_TRAIN
from train.trainer import train


def _rows(run: Path, name: str = "metrics.csv") -> list[dict[str, str]]:
    with open(run / name, newline="") as handle:
        return list(csv.DictReader(handle))


def _snapshot(run: Path) -> dict[str, bytes]:
    return {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.rglob("*")) if p.is_file()}


def test_the_same_command_again_is_already_complete(train_cfg, tmp_path: Path, caplog) -> None:
    train(train_cfg())
    run = tmp_path / "run"
    before = _snapshot(run)
    with caplog.at_level(logging.INFO, logger="train"):
        again = train(train_cfg("threads=1", "data.workers=0"))  # execution keys may differ
    assert again.finished and again.policy_path == run / "checkpoints" / "policy.pt"
    assert "already complete" in caplog.text
    assert _snapshot(run) == before  # nothing retrained, rewritten or appended


def test_another_config_is_refused_with_the_keys_that_differ(train_cfg, tmp_path: Path) -> None:
    train(train_cfg("stages.pretrain.epochs=2", "stop_after_epochs=1"))
    config = (tmp_path / "run" / "config.yaml").read_text()
    with pytest.raises(ConfigError, match=r"out_dir.*another config.*stages.finetune.lr: 0.0001 -> 0.01.*overwrite"):
        train(train_cfg("stages.pretrain.epochs=2", "stages.finetune.lr=0.01", "resume=auto"))
    assert (tmp_path / "run" / "config.yaml").read_text() == config  # not rewritten with an lr never trained at


def test_a_run_dir_from_before_a_setting_resumes_as_if_it_had_the_default(train_cfg, tmp_path: Path) -> None:
    """A config.yaml written before ``model.pos_goal_history`` existed trained with its default: same run."""
    train(train_cfg())
    path = tmp_path / "run" / "config.yaml"
    older = path.read_text().replace("  pos_goal_history: all\n", "")
    assert older != path.read_text()
    path.write_text(older)
    assert train(train_cfg()).finished  # "already complete", not refused
    with pytest.raises(ConfigError, match=r"model.pos_goal_history: 'all' -> 'last'"):
        train(train_cfg("model.pos_goal_history=last"))


def test_the_command_line_refusal_leaves_the_run_dir_as_it_was(tiny_root: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    args = [sys.executable, "-m", "train.run", *TINY_TRAIN, f"data.root={tiny_root}", f"out_dir={run}",
            "stages.pretrain.datasets=[tiny-synthetic]", "stages.finetune.datasets=[tiny-real]"]
    first = subprocess.run(args, cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-3000:]
    before = {k: v for k, v in _snapshot(run).items() if k != "run.log"}
    refused = subprocess.run([*args, "stages.finetune.lr=0.01"], cwd=REPO_ROOT, capture_output=True, text=True,
                             timeout=300)
    assert refused.returncode == 2 and "stages.finetune.lr: 0.0001 -> 0.01" in refused.stdout + refused.stderr
    assert {k: v for k, v in _snapshot(run).items() if k != "run.log"} == before  # no .hydra/ copy rewritten
    assert not (run / ".hydra").exists()


def test_overwrite_replaces_the_run(train_cfg, tmp_path: Path) -> None:
    train(train_cfg())
    rows = len(_rows(tmp_path / "run"))
    report = train(train_cfg("stages.finetune.lr=0.01", "overwrite=true"))
    assert report.finished and len(_rows(tmp_path / "run")) == rows  # fresh rows only, no duplicates
    assert "lr: 0.01" in (tmp_path / "run" / "config.yaml").read_text()


def test_resume_drops_rows_logged_after_its_checkpoint(train_cfg, tmp_path: Path) -> None:
    """A run killed between an epoch's log row and its checkpoint must not log that epoch twice."""
    stages = ["stages.pretrain.epochs=2", "stages.finetune.epochs=1"]
    train(train_cfg(*stages, "stop_after_epochs=1"))
    run = tmp_path / "run"
    ghost = {**_rows(run)[-1], "epoch": "1"}  # as if pretrain epoch 1 was logged, then the process died
    with open(run / "metrics.csv", "a", newline="") as handle:
        csv.DictWriter(handle, fieldnames=list(ghost)).writerow(ghost)
    train(train_cfg(*stages))
    assert [(r["stage"], r["epoch"]) for r in _rows(run)] == [("pretrain", "0"), ("pretrain", "1"), ("finetune", "0")]
    steps = [int(r["global_step"]) for r in _rows(run, "steps.csv")]
    assert steps == sorted(set(steps))


def test_resume_from_another_run_needs_a_fresh_dir(train_cfg, tmp_path: Path) -> None:
    train(train_cfg("stages.finetune.epochs=2", "stop_after_epochs=2"))
    with pytest.raises(ConfigError, match="resume.*already holds a resumable run"):
        train(train_cfg("stages.finetune.epochs=2", f"resume={tmp_path / 'run'}"))
    other = train(train_cfg("stages.finetune.epochs=2", f"resume={tmp_path / 'run'}", f"out_dir={tmp_path / 'b'}"))
    assert other.finished


def test_without_validation_no_best_is_claimed(train_cfg, tmp_path: Path, caplog) -> None:
    with caplog.at_level(logging.INFO, logger="train"):
        report = train(train_cfg("data.val_fraction=0.0"))
    assert "no validation windows" in caplog.text and "*best*" not in caplog.text
    results = json.loads((tmp_path / "run" / "results.json").read_text())
    assert all(stage["best_val"] is None for stage in results["stages"].values())
    assert report.finished and report.policy_path.is_file()


def test_a_stopped_run_says_how_to_continue(train_cfg, tmp_path: Path) -> None:
    report = train(train_cfg("stop_after_epochs=1"))
    assert not report.finished and not report.policy_path.exists()
    assert "trained ->" not in report.summary() and "re-run the same command" in report.summary()
    assert train(train_cfg()).finished  # the same command without the slice finishes it
