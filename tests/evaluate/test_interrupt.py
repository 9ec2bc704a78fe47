"""Ctrl-C on a real evaluation (``python -m evaluate.run``, two worker processes): one line, exit 130, no
report, no worker left behind."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from common.paths import REPO_ROOT
from evaluate.run import INTERRUPTED
from tests.evaluate.conftest import TINY_CAMERA


def test_ctrl_c_on_an_evaluation_is_one_line(datasets_root: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    command = [sys.executable, "-m", "evaluate.run", *TINY_CAMERA, f"datasets.root={datasets_root}",
               "datasets.names=[hotel-real]", "workers=2", "report.videos=0", f"out_dir={out}",
               f"hydra.run.dir={tmp_path / 'hydra'}"]
    console = tmp_path / "console.txt"
    with open(console, "w") as handle:
        process = subprocess.Popen(command, cwd=REPO_ROOT, env={**os.environ, "PYTHONPATH": str(REPO_ROOT)},
                                   stdout=handle, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while not re.search(r"evaluate: .*\| [1-9]\d*/\d+", console.read_text()):  # an episode is done
            assert process.poll() is None and time.monotonic() < deadline, console.read_text()
            time.sleep(0.05)
        os.killpg(process.pid, signal.SIGINT)  # Ctrl-C: the run and its workers
        returncode = process.wait(timeout=60)
    finally:
        process.kill()
    output = console.read_text()
    assert returncode == 130, output
    assert output.splitlines()[-1] == INTERRUPTED and output.count(INTERRUPTED) == 1, output
    assert "Traceback" not in output and "KeyboardInterrupt" not in output, output
    assert not (out / "report.md").exists()
