"""What a dataset check finds: :class:`Problem` lines collected in a :class:`CheckReport`.

A :class:`Problem` names where it is (shard file, sample key or member name) and what is wrong,
in one line; :class:`CheckReport` collects them and prints the report. :func:`count_problems`
compares what was read from a shard with what the manifest claims. The rules that find the
problems live in :mod:`factory.check.sample` (one sample), :mod:`factory.check.manifest` (the
manifest and the directory) and :mod:`factory.check` (tar structure, the whole dataset).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


def short_repr(value: Any, limit: int = 40) -> str:
    """``repr`` cut to ``limit`` characters (problem lines stay one short line)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a dataset.

    Attributes:
        shard: shard file name (or ``manifest.json`` / another file name); ``None`` = the dataset.
        key: sample key or tar member name; ``None`` when the problem is about the whole file.
        message: what is wrong, one line.
    """

    shard: str | None
    key: str | None
    message: str

    def __str__(self) -> str:
        where = self.shard or "dataset"
        if self.key is not None:
            where += f" [{self.key}]"
        return f"{where}: {self.message}"


@dataclass
class ShardTally:
    """What a full check read from one shard.

    Attributes:
        samples: samples found (member groups with at least one documented member).
        frames: sum of ``n_frames`` over samples whose ``meta.json`` is valid.
    """

    samples: int = 0
    frames: int = 0


@dataclass
class CheckReport:
    """Outcome of :func:`factory.check.dataset.check_dataset`.

    Attributes:
        root: dataset directory (a Path, or the URL of a remote dataset).
        fast: True for the file-level check only (manifest, sizes, hashes).
        problems: every problem found, in discovery order.
        shards: shards listed in the manifest that were examined.
        samples / frames: totals read from the shards (full check only).
        bytes: shard bytes hashed.
        elapsed_s: wall time of the check, seconds.
        note: what could not be checked (one shard no manifest lists), shown after the summary.
    """

    root: Path | str
    fast: bool
    problems: list[Problem] = field(default_factory=list)
    shards: int = 0
    samples: int = 0
    frames: int = 0
    bytes: int = 0
    elapsed_s: float = 0.0
    note: str = ""

    @property
    def ok(self) -> bool:
        return not self.problems

    def add(self, shard: str | None, key: str | None, message: str) -> None:
        """Record one problem."""
        self.problems.append(Problem(shard, key, message))

    def summary(self) -> str:
        """One line: verdict, what was checked, throughput."""
        kind = "fast check (manifest, sizes, hashes)" if self.fast else "full check"
        rate = self.bytes / 1e6 / self.elapsed_s if self.elapsed_s > 0 else 0.0
        what = f"{self.shards} shards, {self.bytes / 1e6:.1f} MB ({rate:.0f} MB/s)"
        if not self.fast:
            fps = self.frames / self.elapsed_s if self.elapsed_s > 0 else 0.0
            what += f", {self.samples} samples, {self.frames} frames ({fps:.0f} frames/s)"
        verdict = "OK" if self.ok else f"FAILED with {len(self.problems)} problem(s)"
        note = f" ({self.note})" if self.note else ""
        return f"{verdict}: {self.root} — {kind} of {what} in {self.elapsed_s:.2f} s{note}"

    def text(self) -> str:
        """The printed report: the summary line, then one line per problem."""
        return "\n".join([self.summary(), *(f"  {p}" for p in self.problems)]) + "\n"


def count_problems(entry: dict[str, Any], tally: ShardTally) -> list[str]:
    """Differences between a shard's manifest entry and what was read from it.

    Args:
        entry: the manifest shard entry (``samples``, ``frames``).
        tally: what the full check counted in the shard.
    """
    out = []
    for field_name in ("samples", "frames"):
        claimed, found = entry.get(field_name), getattr(tally, field_name)
        if claimed != found:
            out.append(f"manifest says {claimed} {field_name}, the shard holds {found}")
    return out

