"""Silence C-level stdout/stderr (PyBullet prints straight to file descriptors 1 and 2)."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def quiet_fds(stdout: bool = True, stderr: bool = False) -> Iterator[None]:
    """Redirect the process-level stdout (and optionally stderr) to /dev/null.

    Python's ``sys.stdout`` is flushed first so nothing buffered is lost; the original file
    descriptors are restored on exit, even after an exception.
    """
    fds = ([1] if stdout else []) + ([2] if stderr else [])
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        for fd, copy in zip(fds, saved):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)
