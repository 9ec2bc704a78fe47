"""Benchmarks owned by other packages: loader windows/s, training samples/s, evaluator steps/s.

The suite does not measure the trainer or the evaluator itself: each provides a hook in its own
``bench`` module (``train/bench.py`` serves ``loader`` and ``train``, ``evaluate/bench.py`` serves
``evaluate``)::

    def bench_suite_rows(quick: bool) -> list[tuple[str, float, str]]:
        '''(metric, value, note) rows, e.g. ("loader windows/s", 812.0, "hotel_full, 80x60, 2 workers").'''

Metric names start with the entry's first word (``loader``, ``training``, ``evaluator``); a hook
serving two entries is called once per run. A package whose module has no such hook (or cannot be
imported: its error is logged) is reported as "not available" and nothing fails.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from bench.report import Section, table

log = logging.getLogger(__name__)
HOOK = "bench_suite_rows"
_RESULTS: dict[tuple[str, bool], list[tuple[str, float, str]]] = {}


@dataclass(frozen=True)
class Pending:
    """Attributes:
    name: benchmark name on the command line.
    module: where the hook is looked up.
    metrics: what the entry measures (shown while it is not available).
    """

    name: str
    module: str
    metrics: str


ENTRIES = (
    Pending("loader", "train.bench", "loader windows/s"),
    Pending("train", "train.bench", "training samples/s"),
    Pending("evaluate", "evaluate.bench", "evaluator steps/s"),
)


def section(entry: Pending, quick: bool) -> Section:
    """Run the entry's hook if its package provides one; else a 'not available' line."""
    hook = _find_hook(entry.module)
    if hook is None:
        line = f"{entry.metrics}: not available (no importable `{entry.module}.{HOOK}(quick)`; see bench/pending.py)."
        return Section(entry.name, entry.metrics, (line,))
    key = (entry.module, quick)
    if key not in _RESULTS:  # one hook serves several entries (loader and training): run it once
        _RESULTS[key] = list(hook(quick))
    prefix = entry.metrics.split()[0]
    rows = [[metric, value, note] for metric, value, note in _RESULTS[key] if metric.startswith(prefix)]
    return Section(entry.name, entry.metrics, tuple(table(["metric", "value", "note"], rows)))


def _find_hook(module: str) -> Callable[[bool], list[tuple[str, float, str]]] | None:
    """The module's hook, without importing modules that do not define one (torch is slow to import)."""
    spec = importlib.util.find_spec(module.rsplit(".", 1)[0])
    if spec is None or spec.submodule_search_locations is None:
        return None
    source = Path(list(spec.submodule_search_locations)[0]) / f"{module.rsplit('.', 1)[1]}.py"
    if not source.is_file() or f"def {HOOK}(" not in source.read_text():
        return None
    try:
        return getattr(importlib.import_module(module), HOOK, None)
    except ImportError as exc:
        log.warning("%s defines %s but cannot be imported: %s", module, HOOK, exc)
        return None
