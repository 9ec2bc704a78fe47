"""Deterministic, crash-safe WebDataset tar shards.

Members are written in sample order with fixed metadata (mtime 0, uid/gid 0, mode 0444), so the
same samples always give the same bytes. A shard is written to ``<name>.tmp`` and renamed into
place only when complete, so a killed run never leaves a file that looks complete but is not.
"""

from __future__ import annotations

import contextlib
import io
import os
import tarfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Final

from common.storage import TMP_SUFFIX, Location, is_remote, open_binary

_MEMBER_MODE: Final = 0o444


def _tarinfo(name: str, size: int) -> tarfile.TarInfo:
    info = tarfile.TarInfo(name)
    info.size = size
    info.mtime = 0
    info.mode = _MEMBER_MODE
    info.uid = info.gid = 0
    info.uname = info.gname = ""
    return info


class ShardFile:
    """A tar shard being written; becomes visible under its final name only on :meth:`commit`.

    Args:
        path: final path of the shard.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.tmp_path = self.path.with_name(self.path.name + TMP_SUFFIX)
        self._file: BinaryIO = open(self.tmp_path, "wb")
        self._tar = tarfile.open(fileobj=self._file, mode="w", format=tarfile.USTAR_FORMAT)
        self.samples = 0

    def write_sample(self, key: str, payloads: dict[str, bytes]) -> None:
        """Append one sample: a member ``<key>.<ext>`` per payload, extensions sorted."""
        for ext in sorted(payloads):
            data = payloads[ext]
            self._tar.addfile(_tarinfo(f"{key}.{ext}", len(data)), io.BytesIO(data))
        self.samples += 1

    @property
    def bytes_written(self) -> int:
        return self._file.tell()

    def commit(self) -> None:
        """Finish the tar, fsync and atomically rename it to its final name."""
        self._tar.close()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        os.replace(self.tmp_path, self.path)

    def abort(self) -> None:
        """Discard the partial file (also when closing it fails, e.g. on a full disk)."""
        try:
            with contextlib.suppress(OSError):  # a full disk takes no end-of-archive blocks either
                self._tar.close()
            with contextlib.suppress(OSError):
                self._file.close()
        finally:
            self.tmp_path.unlink(missing_ok=True)


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a fsynced temporary file and an atomic rename."""
    tmp = path.with_name(path.name + TMP_SUFFIX)
    with open(tmp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


@dataclass(frozen=True)
class RawSample:
    """A sample as stored: its key and ``{extension: bytes}`` payloads."""

    key: str
    payloads: dict[str, bytes]


def split_member_name(name: str) -> tuple[str, str]:
    """``"hotel_real_000001.depth.png"`` -> ``("hotel_real_000001", "depth.png")`` (WebDataset rule:
    the key ends at the first dot of the base name)."""
    base = name.rsplit("/", 1)[-1]
    prefix = name[: len(name) - len(base)]
    key, _, ext = base.partition(".")
    return prefix + key, ext


def iter_raw_samples(source: Location | BinaryIO) -> Iterator[RawSample]:
    """Group a tar's regular-file members into samples by key, in file order (nothing extracted).

    ``source``: a local path, an fsspec URL (opened with ``fsspec.open(url, "rb")``) or a binary file
    object. Members of one sample must be consecutive, as WebDataset requires.
    """
    if is_remote(source):
        with open_binary(source) as handle:
            yield from iter_raw_samples(handle)
        return
    tar = tarfile.open(source, mode="r|") if isinstance(source, (str, Path)) else tarfile.open(fileobj=source, mode="r|")
    with tar:
        key: str | None = None
        payloads: dict[str, bytes] = {}
        for member in tar:
            if not member.isfile():
                continue
            member_key, ext = split_member_name(member.name)
            if key is not None and member_key != key:
                yield RawSample(key, payloads)
                payloads = {}
            key = member_key
            handle = tar.extractfile(member)
            payloads[ext] = handle.read() if handle is not None else b""
        if key is not None:
            yield RawSample(key, payloads)
