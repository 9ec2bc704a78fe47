"""Where and when a benchmark ran: CPU, cores, load, date, commit."""

from __future__ import annotations

import datetime as dt
import os
import platform
import subprocess
from dataclasses import dataclass
from pathlib import Path

from common.paths import REPO_ROOT


@dataclass(frozen=True)
class Machine:
    """Attributes:
    cpu_model: ``model name`` from /proc/cpuinfo (or ``platform.processor()``).
    nproc: CPUs this process may use.
    date: local date and time, ISO format, minutes.
    commit: ``git rev-parse --short HEAD`` (+ ``-dirty`` with uncommitted changes), or ``unknown``.
    """

    cpu_model: str
    nproc: int
    date: str
    commit: str

    def describe(self) -> str:
        return f"{self.cpu_model}, nproc {self.nproc}; {self.date}; commit {self.commit}"


def machine() -> Machine:
    return Machine(cpu_model=_cpu_model(), nproc=len(os.sched_getaffinity(0)),
                   date=dt.datetime.now().isoformat(timespec="minutes"), commit=_commit(REPO_ROOT))  # fmt: skip


def load_average() -> tuple[float, float, float]:
    """1, 5 and 15 minute load averages (runnable processes; > nproc means the CPUs are shared)."""
    return os.getloadavg()


def format_load(before: tuple[float, float, float], after: tuple[float, float, float]) -> str:
    return "load average (1/5/15 min) before {:.2f}/{:.2f}/{:.2f}, after {:.2f}/{:.2f}/{:.2f}".format(*before, *after)


def _cpu_model() -> str:
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown CPU"


def _commit(repo: Path) -> str:
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=repo, capture_output=True, text=True,
                              check=True, timeout=10).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo,
                               capture_output=True, text=True, check=True, timeout=10).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("-dirty" if dirty else "")
