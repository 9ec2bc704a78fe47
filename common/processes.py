"""Worker process pools that a Ctrl-C stops cleanly.

Ctrl-C sends SIGINT to the terminal's whole foreground process group: the run's process and its
workers. Each worker would print its own ``KeyboardInterrupt`` traceback, and the pool would wait
for the units in flight before the run could exit. Here workers are started with SIGINT blocked
(:func:`spawning_workers`: a child inherits the signal mask of the thread that starts it, through
``exec`` too, so the mask holds from a worker's first instruction and the signal never reaches
it), and the run's process, which alone turns the interrupt into one line (:mod:`common.cli`),
stops them at once (:func:`stop_workers`). A Ctrl-C that arrives while workers are being started
waits, pending, and interrupts the run right after; :func:`run_in_pool` (submit everything, yield
results as they finish) stops the workers wherever the interrupt is raised, that moment included.
Whatever a worker was writing is a temporary file, removed or rewritten when the run is resumed.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import threading
from collections.abc import Callable, Iterable, Iterator, ValuesView
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, TypeVar

log = logging.getLogger(__name__)
Task = TypeVar("Task")


@contextlib.contextmanager
def spawning_workers() -> Iterator[None]:
    """Around the calls that start a pool's processes (``pool.submit``): they start with SIGINT blocked.

    The pool's own threads started here (its manager thread) block it too; this process's main
    thread takes a SIGINT that arrives meanwhile as soon as the block ends. Outside the main thread
    (which alone receives Python's KeyboardInterrupt) it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate ``pool``'s worker processes now and drop its queued work (an interrupted run does not
    wait for the tasks in flight)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # pid -> Process (CPython's)
    for process in processes:
        if process.is_alive():
            process.terminate()
    # The pool's manager thread now finds it broken and fails every pending future; waiting for it
    # (instead of cancelling them here, cancel_futures=True) avoids Python 3.11's race in which it fails a
    # future that was just cancelled and dies with InvalidStateError on the console.
    pool.shutdown(wait=True)
    log.debug("stopped %d worker process(es)", len(processes))


def run_in_pool(
    pool: ProcessPoolExecutor, submit: Callable[[Task], Future], tasks: Iterable[Task],
    order: Callable[[Task], Any] | None = None,
) -> Iterator[tuple[Task, Future, ValuesView[Task]]]:
    """Submit every task (workers start with SIGINT blocked) and yield ``(task, future, in_flight)`` as each
    finishes, those finished together sorted by ``order``; ``in_flight`` is a view of the tasks not yet
    yielded. A Ctrl-C anywhere in here, or the caller closing this generator, stops the workers at once
    (:func:`stop_workers`) — including a SIGINT that arrived while the workers were being started, which
    is raised the moment the block ends, possibly before any unit was yielded.
    """
    pending: dict[Future, Task] = {}
    try:
        with spawning_workers():
            for task in tasks:
                pending[submit(task)] = task
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=lambda f: order(pending[f])) if order else done:
                task = pending.pop(future)
                yield task, future, pending.values()
    except (KeyboardInterrupt, GeneratorExit):  # interrupted, or the caller stopped reading
        stop_workers(pool)
        raise
    finally:
        for future in pending:
            future.cancel()
