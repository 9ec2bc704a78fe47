"""Ctrl-C on a real training run (``python -m train.run``, loader workers included): one line, exit 130,
its ``run.log`` inside its ``out_dir`` and nothing outside it; the same command then resumes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from common.paths import REPO_ROOT
from tests.ctrl_c import ctrl_c, start, wait_until
from tests.train.conftest import TINY_TRAIN

RESUME_LINE = "interrupted: re-run the same command to resume"


def test_ctrl_c_on_a_training_run_is_one_line_and_it_resumes(tiny_root: Path, tmp_path: Path) -> None:
    out, launch = tmp_path / "run", tmp_path / "launch"
    launch.mkdir()
    command = [sys.executable, "-m", "train.run", *TINY_TRAIN, "data.workers=1", f"data.root={tiny_root}",
               "stages.pretrain.datasets=[tiny-synthetic]", "stages.finetune.datasets=[tiny-real]",
               "stages.pretrain.epochs=500", f"out_dir={out}"]
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    console = tmp_path / "console.txt"
    process = start(command, launch, env, console)
    wait_until(process, console, (out / "checkpoints" / "last.pt").is_file)  # an epoch is done: it is training
    ctrl_c(process, console, RESUME_LINE)  # the run and its loader worker
    assert (out / "run.log").is_file() and "DeepSocNav" in (out / "run.log").read_text()
    assert list(launch.iterdir()) == [], "Hydra wrote outside the run's out_dir"
    # The same run (data.workers and stop_after_epochs say how it executes, not what it learns).
    resumed = subprocess.run([*command, "data.workers=0", "stop_after_epochs=1"], cwd=launch, env=env,
                             capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert "resuming from" in resumed.stdout and "stopped, resumable" in resumed.stdout, resumed.stdout
