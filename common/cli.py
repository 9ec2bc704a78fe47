"""Shared behaviour of the ``@hydra.main`` entry points (factory, train, evaluate)."""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from typing import TypeVar

from common.errors import FactoryError

T = TypeVar("T")


def run_job(job: Callable[[], T], log: logging.Logger) -> T:
    """Run an entry point's work: a :class:`FactoryError` becomes one logged line and exit code 2."""
    try:
        return job()
    except FactoryError as exc:
        log.error("%s", exc)
        sys.exit(2)
