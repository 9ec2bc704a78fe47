"""common.processes.run_in_pool: a Ctrl-C stops real worker processes at once, wherever it lands.

The case that made ``python -m factory.run`` hang on Ctrl-C now and then (about 1 run in 4 of
tests/factory/run/test_interrupts.py on a loaded 2-core machine): the SIGINT arrives while the workers
are still being started. It waits, blocked, and is raised the moment the block ends — before the loop
that stopped workers on an interrupt had begun, so the pool went on to render every unit.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path

import pytest

from common.processes import run_in_pool

TASKS = 8
TASK_S = 0.5  # all eight take ~2 s on two workers; an interrupted pool stops after the first few


def _mark_and_wait(marker: Path) -> str:
    marker.write_text("started")
    time.sleep(TASK_S)
    return marker.name


@pytest.fixture
def interruptible() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt here even in a suite started in the background (SIGINT ignored)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _pool() -> ProcessPoolExecutor:
    return ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"))


def test_every_task_is_yielded_once_in_order_of_its_batch(tmp_path: Path) -> None:
    markers = [tmp_path / f"task-{i}" for i in range(TASKS)]
    with _pool() as pool:
        results = [(task.name, future.result(), len(in_flight))
                   for task, future, in_flight in run_in_pool(pool, lambda m: pool.submit(_mark_and_wait, m), markers,
                                                              order=lambda m: m.name)]
    assert sorted(name for name, _, _ in results) == [m.name for m in markers]
    assert all(name == result for name, result, _ in results)
    assert [left for _, _, left in results] == list(range(TASKS - 1, -1, -1))


def test_a_ctrl_c_while_the_workers_start_stops_them_at_once(tmp_path: Path, interruptible: None) -> None:
    markers = [tmp_path / f"task-{i}" for i in range(TASKS)]
    workers: list[multiprocessing.process.BaseProcess] = []

    def submit_then_ctrl_c(pool: ProcessPoolExecutor, marker: Path) -> Future:
        future = pool.submit(_mark_and_wait, marker)
        if marker == markers[-1]:
            workers.extend(multiprocessing.active_children())
            os.kill(os.getpid(), signal.SIGINT)  # pending while SIGINT is blocked, raised as the block ends
        return future

    with _pool() as pool, pytest.raises(KeyboardInterrupt):
        for _ in run_in_pool(pool, lambda m: submit_then_ctrl_c(pool, m), markers):
            pass
    assert len(workers) == 2 and not any(worker.is_alive() for worker in workers)
    started = [m for m in markers if m.exists()]
    assert len(started) < TASKS, "the interrupted pool ran every task"


def test_a_caller_that_stops_reading_stops_the_workers(tmp_path: Path) -> None:
    markers = [tmp_path / f"task-{i}" for i in range(TASKS)]
    with _pool() as pool:
        finished = run_in_pool(pool, lambda m: pool.submit(_mark_and_wait, m), markers)
        next(finished)
        workers = multiprocessing.active_children()
        finished.close()  # GeneratorExit in the generator, as when a caller's loop raised
    assert len(workers) == 2 and not any(worker.is_alive() for worker in workers)
    assert len([m for m in markers if m.exists()]) < TASKS
