"""Verify a dataset (``python -m factory.check``, see ``__main__``): every shard walked, every sample checked.

The dataset may be local or at an fsspec URL (``s3://...``, ``gs://...``, ``file://...``): shards
are then streamed with ``fsspec.open(url, "rb")``, never written to disk.

Checks (every problem is listed, with its shard, sample key or member, and what is wrong):

* **Files** (also with ``--fast``): the manifest is valid (entries, names, per-group numbering,
  totals equal to the sum of its entries); every listed shard exists with its byte size and sha256;
  no unlisted ``*.tar``, no leftover ``*.tmp`` or ``.partial/``.
* **Tar structure**: headers are parsed here block by block (nothing is extracted), so truncation
  (inside a header, a member or the end-of-archive marker) and data hidden after the marker are
  reported, not raised. Only regular files with safe names; no duplicate keys within or across
  shards; members of a sample consecutive; only ``depth.png16`` (a schema-1 sample: ``depth.png``)
  and ``meta.json`` members. Any other member (``.pyd``, ``.pickle``, ``.pth``...) is reported and
  never read, let alone loaded.
* **Samples** (:mod:`factory.dataset.samples` is the schema): exactly the documented fields with their
  types and lengths, finite numbers (``json.loads`` accepts NaN and Infinity, so they are looked
  for), valid and consistent scene/source/split/outcome/key, contiguous frames with
  ``t_s == frame / rate_hz``; the PNG's chunk CRCs and header (16-bit greyscale of shape
  ``(n_frames * height_px, width_px)``; schema 2: its ``socnav-depth`` chunk agrees with the meta)
  are checked before it is decoded once, then the depth is
  range-checked (``depth_mm <= max_range_m * 1000``, i.e. ``p <= 1``) and ``min_depth_m`` compared
  with it. Per-shard sample and frame counts must equal the manifest's; with the manifest's own
  totals check this proves the per-scene/source/split totals.

One shard (``python -m factory.check x.tar``, :func:`check_shard`): its structure and samples, and
against its manifest entry when the manifest beside it lists it.

Exit status: 0 clean, 1 problems found (listed on stdout), 2 usage error (no such path, not a
dataset). ``--workers`` threads decode PNGs (or hash shards with ``--fast``) side by side; the
report is the same, in the same order, for any number of workers.

Where the rules live: :mod:`factory.dataset.tar_reader` (tar blocks and headers), :mod:`factory.check.sample`
(one sample's content), :mod:`factory.check.manifest` (manifest and directory),
:mod:`factory.check.report` (the report); this module walks the shards; ``__main__`` is the command line.
"""

from __future__ import annotations

import logging
import sys
import tarfile
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from tqdm import tqdm

from common import storage
from common.errors import InputFileError
from common.hashing import sha256_file
from common.storage import Location
from factory.check.manifest import (
    directory_problems,
    expectation,
    listed_entry,
    load_manifest,
    locate,
    manifest_entries,
    shard_name_entry,
)
from factory.check.report import CheckReport, ShardTally, count_problems, short_repr
from factory.check.sample import Expectation, check_sample
from factory.dataset.samples import MEMBER_EXTS
from factory.dataset.shards import split_member_name
from factory.dataset.tar_reader import (
    MEMBER_KINDS,
    READ_CHUNK_BYTES,
    TarMember,
    TarStream,
    iter_tar_members,
    unsafe_name_reason,
)

log = logging.getLogger(__name__)

EXIT_OK: Final = 0
EXIT_PROBLEMS: Final = 1
EXIT_USAGE: Final = 2
HASH_CHUNK_BYTES: Final = READ_CHUNK_BYTES  # --fast hashing reads; big reads keep sha256 at disk speed
PROGRESS_MIN_BYTES: Final = 64 << 20  # smaller datasets check in about a second: no bar


# ---- one shard ------------------------------------------------------------------------------------


class ShardScanner:
    """Groups a shard's members into samples and checks them (see module docstring).

    Content checks run in ``pool`` when given (``cv2.imdecode`` releases the GIL), at most
    ``ahead`` samples ahead of the reader. Every problem goes through one ordered queue, so the
    report lists them in the same order whether or not a pool is used.

    Args:
        shard: shard file name (for problems).
        expect: what its samples must say.
        owners: key -> shard that first held it, shared across the dataset's shards.
        report: where problems go.
        pool: threads for the content checks; ``None`` = check inline.
        ahead: samples in flight at most (bounds memory).
    """

    def __init__(self, shard: str, expect: Expectation, owners: dict[str, str], report: CheckReport,
                 pool: ThreadPoolExecutor | None = None, ahead: int = 0) -> None:
        self.shard, self.expect, self.owners, self.report, self.pool = shard, expect, owners, report, pool
        self.ahead = ahead
        self.tally = ShardTally()
        self.seen: dict[str, set[str]] = {}  # key -> extensions met so far in this shard
        self.key: str | None = None
        self.exts: set[str] = set()
        self.payloads: dict[str, bytes] = {}
        self.pending: deque[tuple[str | None, Future | tuple[int | None, list[str]]]] = deque()

    def problem(self, key: str | None, message: str) -> None:
        """Report a problem of this shard, in order after the content checks still pending."""
        self._queue(key, (None, [message]))

    def add(self, member: TarMember) -> None:
        """Take the next member (its payload is read only if it is a documented one)."""
        name, kind = member.info.name, member.info.type
        if kind not in (tarfile.REGTYPE, tarfile.AREGTYPE):
            what = MEMBER_KINDS.get(kind, f"tar type {kind!r}")
            self.problem(name, f"member is {what}; only regular files are allowed (not read)")
            return
        reason = unsafe_name_reason(name)
        if reason:
            self.problem(name, f"unsafe member name ({reason}); not read")
            return
        key, ext = split_member_name(name)
        if key != self.key:
            self.finish()
            self.key = key
        if ext in self.exts:
            self.problem(key, f"duplicate member {name!r} within one sample (not read)")
            return
        self.exts.add(ext)
        if ext not in MEMBER_EXTS:
            self.problem(key, f"forbidden member {name!r}: extension {ext!r} is not one of "
                         f"{', '.join(MEMBER_EXTS)} (never read or decoded)")
            return
        self.payloads[ext] = member.read()

    def finish(self) -> None:
        """Close the current sample: duplicate-key checks, then its content check (queued)."""
        key, exts, payloads = self.key, self.exts, self.payloads
        self.key, self.exts, self.payloads = None, set(), {}
        if key is None or not payloads:
            return
        previous = self.seen.get(key)
        if previous is not None:
            self.problem(key, "duplicate key: a second sample with this key in the shard" if previous & exts
                         else "members of this sample are not consecutive (the key reappears after another key)")
            previous |= exts
        else:
            self.seen[key] = set(exts)
            first = self.owners.setdefault(key, self.shard)
            if first != self.shard:
                self.problem(key, f"duplicate key: also in shard {first}")
        self.tally.samples += 1
        if self.pool is None:
            self._queue(key, check_sample(key, payloads, self.expect))
        else:
            self._queue(key, self.pool.submit(check_sample, key, payloads, self.expect))

    def close(self) -> None:
        """Finish the last sample and wait for every pending content check."""
        self.finish()
        while self.pending:
            self._record(*self.pending.popleft())

    def _queue(self, key: str | None, result: Future | tuple[int | None, list[str]]) -> None:
        if not self.pending and not isinstance(result, Future):
            self._record(key, result)
            return
        self.pending.append((key, result))
        while self.pending and (not isinstance(self.pending[0][1], Future) or self._in_flight() > self.ahead):
            self._record(*self.pending.popleft())  # waits for the oldest check when too many are in flight

    def _in_flight(self) -> int:
        return sum(isinstance(result, Future) for _, result in self.pending)

    def _record(self, key: str | None, result: Future | tuple[int | None, list[str]]) -> None:
        frames, problems = result.result() if isinstance(result, Future) else result
        for message in problems:
            self.report.add(self.shard, key, message)
        self.tally.frames += frames or 0


def scan_shard(path: Location, size_bytes: int, scanner: ShardScanner, on_bytes: Callable[[int], None]) -> str:
    """Read a shard (local path or URL) once: structure and samples checked through ``scanner``; returns
    its sha256."""
    with storage.open_binary(path, buffering=1 << 20) as handle:
        stream = TarStream(handle, size_bytes, on_bytes)
        for member in iter_tar_members(stream, lambda message: scanner.problem(None, message)):
            scanner.add(member)
        scanner.close()
        stream.skip(size_bytes)  # safety net: hash to EOF whatever the reader stopped at
        return stream.digest.hexdigest()


# ---- dataset --------------------------------------------------------------------------------------


@dataclass
class _Run:
    """State shared by the shards of one check."""

    root: Location
    manifest: dict[str, Any]
    fast: bool
    report: CheckReport
    bar: tqdm
    pool: ThreadPoolExecutor | None
    ahead: int
    owners: dict[str, str] = field(default_factory=dict)  # key -> first shard holding it
    hashes: dict[str, Future] = field(default_factory=dict)  # --fast with a pool: name -> sha256 being computed


def _check_shard_file(run: _Run, entry: dict[str, Any], listed: bool = True) -> None:
    """Check one shard; ``listed``: against its manifest entry (size, sha256, counts), else on its own."""
    name, report = entry["name"], run.report
    path = storage.join(run.root, name)
    try:
        size, regular = storage.stat(path)
    except FileNotFoundError:
        report.add(name, None, "missing: listed in the manifest but not in the dataset directory")
        return
    if not regular:
        report.add(name, None, "not a regular file (symlink, directory...)")
        return
    report.shards += 1
    report.bytes += size
    if listed and size != entry.get("bytes"):
        report.add(name, None, f"size is {size} bytes, manifest says {short_repr(entry.get('bytes'))}")
    try:
        if run.fast:
            digest = run.hashes[name].result() if name in run.hashes else sha256_file(path, HASH_CHUNK_BYTES)
            run.bar.update(size)
        else:
            scanner = ShardScanner(name, expectation(run.manifest, entry), run.owners, report, run.pool, run.ahead)
            digest = scan_shard(path, size, scanner, run.bar.update)
            report.samples += scanner.tally.samples
            report.frames += scanner.tally.frames
            for message in count_problems(entry, scanner.tally) if listed else ():
                report.add(name, None, message)
    except OSError as exc:
        report.add(name, None, f"cannot be read ({exc.strerror or exc})")
        return
    if listed and digest != entry.get("sha256"):
        claimed = short_repr(entry.get("sha256"), 70)
        report.add(name, None, f"sha256 mismatch: the file's is {digest}, the manifest says {claimed}")


def _regular_sizes(root: Location, entries: list[dict[str, Any]]) -> dict[str, int]:
    """{name: size} of the listed shards that are regular files (not symlinks) in the dataset."""
    sizes = {}
    for entry in entries:
        try:
            size, regular = storage.stat(storage.join(root, entry["name"]))
        except OSError:
            continue
        if regular:
            sizes[entry["name"]] = size
    return sizes


def check_shard(path: str | Path, workers: int = 1) -> CheckReport:
    """Verify one shard file (local or a URL): its tar structure and every sample (full check).

    If the ``manifest.json`` beside it lists it, the shard is checked against that entry as in
    :func:`check_dataset` (size, sha256, sample and frame counts, the manifest config's camera and
    rate); otherwise its samples must only agree with its name (``<scene>-<source>-<split>-<k>.tar``),
    and the report says what could not be checked. Dataset-wide rules (the other shards, totals,
    leftovers) are :func:`check_dataset`'s.

    Raises:
        InputFileError: no such shard file.
    """
    started = time.perf_counter()
    root, name = storage.parent(path), storage.base_name(path)
    if not storage.is_file(path):
        raise InputFileError(path, "no such shard file")
    report = CheckReport(root=str(path), fast=False)
    manifest, entry = listed_entry(root, name)
    listed = entry is not None
    if entry is None:
        report.note = "no manifest beside it lists it: its size, sha256 and counts are not checked"
        entry = shard_name_entry(name, report)
    pool = ThreadPoolExecutor(workers, thread_name_prefix="check") if workers > 1 else None
    try:
        with tqdm(disable=True) as bar:
            run = _Run(root, manifest, False, report, bar, pool, ahead=2 * workers if pool else 0)
            _check_shard_file(run, entry, listed)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    report.elapsed_s = time.perf_counter() - started
    return report


def check_dataset(path: str | Path, fast: bool = False, progress: bool = False, workers: int = 1) -> CheckReport:
    """Verify a dataset directory (or its ``manifest.json``); see the module docstring.

    Args:
        path: dataset directory or manifest path, or an fsspec URL of either (read through fsspec).
        fast: manifest and file-level checks with hashes only (no tar parsing or decoding).
        progress: show a tqdm bar over bytes on stderr (datasets >= 64 MiB, interactive only).
        workers: threads decoding samples (full check) or hashing shards (``fast``); 1 = all in this thread.

    Raises:
        InputFileError: the path does not exist or is not a dataset.
    """
    started = time.perf_counter()
    root, manifest_path = locate(path)
    report = CheckReport(root=root, fast=fast)
    manifest = load_manifest(manifest_path, report)
    entries = manifest_entries(manifest, report) if manifest is not None else []
    directory_problems(root, {e["name"] for e in entries} if manifest is not None else None, report)
    sizes = _regular_sizes(root, entries)
    total_bytes = sum(sizes.values())
    show = progress and total_bytes >= PROGRESS_MIN_BYTES
    pool = ThreadPoolExecutor(workers, thread_name_prefix="check") if workers > 1 else None
    try:
        with tqdm(total=total_bytes, unit="B", unit_scale=True, desc="check", file=sys.stderr, dynamic_ncols=True,
                  disable=None if show else True) as bar:  # None: tqdm hides itself when stderr is not a tty
            run = _Run(root, manifest or {}, fast, report, bar, pool, ahead=2 * workers if pool else 0)
            if fast and pool is not None:  # hashlib releases the GIL: hash shards side by side
                run.hashes = {name: pool.submit(sha256_file, storage.join(root, name), HASH_CHUNK_BYTES)
                              for name in sizes}
            for entry in entries:
                _check_shard_file(run, entry)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    report.elapsed_s = time.perf_counter() - started
    log.debug("%s", report.summary())
    return report
