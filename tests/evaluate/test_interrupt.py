"""Ctrl-C on a real evaluation (``python -m evaluate.run``, two worker processes): one line, exit 130, no
report, no worker left behind."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

from common.paths import REPO_ROOT
from evaluate.run import INTERRUPTED
from tests.ctrl_c import ctrl_c, start, wait_until
from tests.evaluate.conftest import TINY_CAMERA


def test_ctrl_c_on_an_evaluation_is_one_line(datasets_root: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    command = [sys.executable, "-m", "evaluate.run", *TINY_CAMERA, f"datasets.root={datasets_root}",
               "datasets.names=[hotel-real]", "workers=2", "report.videos=0", f"out_dir={out}",
               f"hydra.run.dir={tmp_path / 'hydra'}"]
    console = tmp_path / "console.txt"
    process = start(command, REPO_ROOT, {**os.environ, "PYTHONPATH": str(REPO_ROOT)}, console)
    wait_until(process, console, lambda: re.search(r"evaluate: .*\| [1-9]\d*/\d+", console.read_text()) is not None)
    ctrl_c(process, console, INTERRUPTED)  # an episode is done: the run and its two workers
    assert not (out / "report.md").exists()
