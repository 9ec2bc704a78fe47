"""A real run, started as a user's terminal starts it, and a real Ctrl-C (SIGINT to its process group)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable, Sequence
from pathlib import Path


def _as_a_terminal_starts_it() -> None:
    """In the child, before exec: SIGINT at its default, as a shell gives a foreground job. A test suite
    started in the background (``nohup ... &``, some CI runners) has SIGINT ignored, which every child
    would inherit, so the Ctrl-C under test would be ignored too."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(command: Sequence[str], cwd: Path, env: dict[str, str], console: Path) -> subprocess.Popen:
    """``command`` in a session of its own (its process group is what Ctrl-C hits), output into ``console``."""
    with open(console, "w") as handle:
        return subprocess.Popen(list(command), cwd=cwd, env=env, stdout=handle, stderr=subprocess.STDOUT,
                                start_new_session=True, preexec_fn=_as_a_terminal_starts_it)


def wait_until(process: subprocess.Popen, console: Path, ready: Callable[[], bool], timeout_s: float = 300) -> None:
    """Return once ``ready()``; fail (and kill the run) if it ends or ``timeout_s`` passes first."""
    deadline = time.monotonic() + timeout_s
    while not ready():
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            raise AssertionError(f"the run ended or stalled before the point to interrupt:\n{console.read_text()}")
        time.sleep(0.02)


def ctrl_c(process: subprocess.Popen, console: Path, line: str) -> str:
    """Interrupt the run as a terminal does; it must print ``line`` as its last and only such line, exit 130,
    and print no traceback (nor its workers). Returns its console output."""
    try:
        os.killpg(process.pid, signal.SIGINT)
        returncode = process.wait(timeout=120)
    finally:
        process.kill()
    output = console.read_text()
    assert returncode == 130, output
    assert output.splitlines()[-1] == line and output.count(line) == 1, output
    assert "Traceback" not in output and "KeyboardInterrupt" not in output, output
    return output
