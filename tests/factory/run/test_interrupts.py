"""What a user meets when a run is cut short or collides: real ``python -m factory.run`` processes.

- Two runs into one out_dir at once: the second is refused with one line (exit 2) and the first goes on.
- Ctrl-C (a real SIGINT to the run's process group, as a terminal sends it, workers included): one
  line, exit 130, no worker left; the same command then resumes.
- A full disk while the shards are assembled (``os.fsync`` of a final shard fails with ENOSPC, the
  way a disk that filled up reports it): one line naming out_dir, the rendered units kept, and the
  same command finishes the dataset byte-identical to an uninterrupted run.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from common.errors import FactoryError
from common.paths import REPO_ROOT
from factory.check.dataset import check_dataset
from factory.dataset.outdir import KILL_AT_ENV, PARTIAL_DIR
from factory.dataset.shards import TMP_SUFFIX
from tests.ctrl_c import ctrl_c, start, wait_until
from tests.factory.run.test_resume import (
    CLI_TIMEOUT_S,
    NEEDS_PROC,
    _alive,
    _children,
    assert_nothing_looks_complete,
    digests,
    resume,
    run_cli,
)

# Long enough (50 units of 2 Hotel pedestrians, ~10 s on 2 workers) that it is still rendering when
# the test acts on it after its first unit.
LONG = ["+scene=hotel", "select.max_pedestrians=100", "unit_size=2", "camera.width_px=32", "camera.height_px=24",
        "workers=2", "progress=false"]
# The lock test's first run must outlive the second one's start-up (Python, Hydra, the scene: seconds on a
# loaded machine): every Hotel pedestrian, killed by the test once the second run was refused.
LOCK_RUN = [*LONG[:1], "select.max_pedestrians=null", *LONG[2:]]
RESUME_LINE = "interrupted: re-run the same command to resume"


def start_long_run(out_dir: Path, log: Path, args: list[str] = LONG) -> subprocess.Popen:
    """``python -m factory.run <args>``, returned once its first unit is committed."""
    env = {k: v for k, v in os.environ.items() if k != KILL_AT_ENV}
    command = [sys.executable, "-m", "factory.run", *args, f"out_dir={out_dir}", f"hydra.run.dir={log.parent}"]
    process = start(command, REPO_ROOT, env, log)
    wait_until(process, log, lambda: bool(list(out_dir.glob(f"{PARTIAL_DIR}/unit-*.json"))), CLI_TIMEOUT_S)
    return process


@NEEDS_PROC
def test_a_second_run_into_the_same_out_dir_is_refused_while_the_first_runs(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    first = start_long_run(out, tmp_path / "first.log", LOCK_RUN)
    try:
        second = run_cli(out, args=LOCK_RUN)
        assert first.poll() is None, "the first run ended before the second one tried"
    finally:
        first.kill()
        first.wait(timeout=30)
    lines = [line for line in (second.stdout + second.stderr).splitlines() if "ERROR" in line or "Traceback" in line]
    assert second.returncode == 2, second.stdout + second.stderr
    assert len(lines) == 1 and lines[0].endswith(
        f"out_dir {out} is being written by another factory run right now; wait for it to finish (then run this "
        "command again) or use another out_dir"), lines


@NEEDS_PROC
def test_ctrl_c_prints_one_line_exits_130_and_the_run_resumes(tmp_path: Path) -> None:
    out, log = tmp_path / "ds", tmp_path / "run.log"
    process = start_long_run(out, log)
    workers = _children(process.pid)
    ctrl_c(process, log, RESUME_LINE)
    deadline = time.monotonic() + 15
    while any(map(_alive, workers)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert workers and not any(map(_alive, workers)), "worker processes outlived the interrupted run"
    assert_nothing_looks_complete(out)
    resumed = resume(out, args=LONG)
    assert resumed.state == "resumed" and resumed.resumed_units >= 1
    assert check_dataset(out).ok


def test_a_full_disk_while_assembling_is_one_line_and_the_run_resumes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    reference = tmp_path / "reference"
    run_cli(reference)
    out = tmp_path / "ds"
    real_fsync = os.fsync

    def full_disk(fd: int) -> None:
        """The OS refusing to flush a final shard (not a unit tar in .partial/, not the run state)."""
        path = Path(os.readlink(f"/proc/self/fd/{fd}"))
        if path.parent == out and path.name.endswith(".tar" + TMP_SUFFIX):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(FactoryError) as caught:
        resume(out)
    message = str(caught.value)
    assert "\n" not in message
    assert message == (f"out_dir {out}: cannot write the shards (No space left on device); the 3 rendered units are "
                       "kept: make room and run the same command again to finish")
    assert not list(out.glob("*" + TMP_SUFFIX)) and not (out / "manifest.json").exists()
    assert len(list(out.glob(f"{PARTIAL_DIR}/unit-*.json"))) == 3
    monkeypatch.setattr(os, "fsync", real_fsync)
    resumed = resume(out)
    assert resumed.state == "resumed" and resumed.resumed_units == 3 and resumed.rendered_frames == 0
    assert digests(out) == digests(reference)
