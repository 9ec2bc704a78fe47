"""Run work units: inline (workers=1) or in a pool of worker processes, one PyBullet client each.

Results arrive as units finish; the caller needs no order (outputs are per unit). A unit that raises
fails the run with the unit and its error named; a worker process that dies (killed, segfault)
fails it with the units that were in flight. Workers die with the run: a run killed outright
(SIGKILL, the OOM killer) leaves no orphaned worker rendering into its ``.partial/`` (where it
would race the resumed run) or idling forever; a run interrupted (Ctrl-C) stops them at once, and
they never print a traceback of their own (:mod:`common.processes`).
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Final

from common.errors import FactoryError
from common.processes import run_in_pool
from factory.run.render_unit import WorldSpec, init_worker, run_unit_in_worker, run_units_inline
from factory.run.units import WorkUnit, longest_first

log = logging.getLogger(__name__)
_PR_SET_PDEATHSIG: Final = 1  # prctl option, <linux/prctl.h>
_PARENT_POLL_S: Final = 1.0  # watchdog period where prctl is unavailable


class UnitFailed(FactoryError):
    """A work unit raised or its worker died."""


def run_local(
    spec: WorldSpec, units: Sequence[WorkUnit], partial_dir: Path, workers: int
) -> Iterator[tuple[WorkUnit, dict[str, Any]]]:
    """Yield ``(unit, record)`` for every unit, rendering with ``workers`` processes."""
    if not units:
        return
    if workers == 1:
        unit = None
        try:
            for unit, record in run_units_inline(spec, units, partial_dir):
                yield unit, record
        except FactoryError:
            raise
        except Exception as exc:  # noqa: BLE001 - name the unit, keep the cause
            raise UnitFailed(f"{_next_unit(units, unit).describe()} failed: {type(exc).__name__}: {exc}") from exc
        return
    context = multiprocessing.get_context("spawn")  # never fork a process that may hold a client
    with ProcessPoolExecutor(
        max_workers=min(workers, len(units)), mp_context=context, initializer=_init_pool_worker,
        initargs=(spec, os.getpid()),
    ) as pool:
        def submit(unit: WorkUnit) -> Future:
            return pool.submit(run_unit_in_worker, unit, partial_dir)

        # closing: a unit's failure stops the workers before the pool's exit would wait for the rest
        with contextlib.closing(run_in_pool(pool, submit, longest_first(units), order=lambda u: u.index)) as finished:
            for unit, future, in_flight in finished:
                yield unit, _result(future, unit, in_flight)


def _init_pool_worker(spec: WorldSpec, parent_pid: int) -> None:
    """Pool initializer: tie this worker's life to the run's process, then build its world."""
    die_with_parent(parent_pid)
    init_worker(spec)


def die_with_parent(parent_pid: int) -> None:
    """Make this process exit when ``parent_pid`` (its parent) dies, however it dies.

    Linux: the kernel sends SIGKILL on the parent's death (``prctl(PR_SET_PDEATHSIG)``; strictly, when
    the thread that started this process ends — :func:`run_local` starts workers from the calling
    thread, which outlives the pool); elsewhere a daemon thread polls the parent pid. Exits at once
    if the parent is already gone.
    """
    armed = False
    if sys.platform.startswith("linux"):
        try:
            armed = ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
        except (OSError, AttributeError) as exc:
            log.debug("prctl unavailable (%s): polling the parent instead", exc)
    if os.getppid() != parent_pid:  # died before prctl took effect
        os._exit(1)
    if not armed:
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True, name="parent-watch").start()


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(_PARENT_POLL_S)
    os._exit(1)


def _result(future: Future, unit: WorkUnit, in_flight: Iterable[WorkUnit]) -> dict[str, Any]:
    try:
        return future.result()
    except BrokenProcessPool as exc:
        in_flight = ", ".join(str(u.index) for u in sorted([unit, *in_flight], key=lambda u: u.index)[:8])
        raise UnitFailed(f"a worker process died while rendering (units in flight include {in_flight}): {exc}") from exc
    except FactoryError as exc:
        raise UnitFailed(f"{unit.describe()} failed: {exc}") from exc
    except Exception as exc:  # noqa: BLE001
        raise UnitFailed(f"{unit.describe()} failed: {type(exc).__name__}: {exc}") from exc


def _next_unit(units: Sequence[WorkUnit], last_done: WorkUnit | None) -> WorkUnit:
    return units[0] if last_done is None else units[min(units.index(last_done) + 1, len(units) - 1)]
