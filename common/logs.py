"""Logging set-up for entry points and worker processes (library code only uses getLogger)."""

from __future__ import annotations

import logging
import warnings


def configure_worker_logging(level: int = logging.WARNING) -> None:
    """Worker processes: warnings and errors only, so the main progress bar stays readable."""
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    warnings.filterwarnings("ignore", category=UserWarning, module="pybullet")
