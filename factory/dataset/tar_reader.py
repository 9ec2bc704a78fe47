"""A hand-written, read-only tar reader for checking shards: headers parsed block by block.

``tarfile`` raises on the first damaged byte and hides where; a checker needs to say what is
wrong and carry on. :func:`iter_tar_members` walks a shard's 512-byte blocks itself, yields each
member header (its payload is read only if asked for) and reports structural damage — truncation
inside a header, a member or the end-of-archive marker, a corrupt header, data hidden after the
marker — through a callback instead of raising. Every byte passes through :class:`TarStream`, so
the sha256 of the file comes out of the same single read. Nothing is ever extracted to disk.
"""

from __future__ import annotations

import hashlib
import re
import tarfile
from collections.abc import Callable, Iterator
from typing import BinaryIO, Final

READ_CHUNK_BYTES: Final = 16 << 20  # skip/rest reads; big reads keep sha256 at disk speed
BLOCK: Final = 512  # tar block size (POSIX ustar)
_ZERO_BLOCK: Final = bytes(BLOCK)
# Names of the non-regular member types, for messages ("member is a symlink").
MEMBER_KINDS: Final = {
    tarfile.DIRTYPE: "a directory", tarfile.SYMTYPE: "a symlink", tarfile.LNKTYPE: "a hard link",
    tarfile.CHRTYPE: "a character device", tarfile.BLKTYPE: "a block device", tarfile.FIFOTYPE: "a FIFO",
    tarfile.XHDTYPE: "a pax header", tarfile.XGLTYPE: "a pax header",
    tarfile.GNUTYPE_LONGNAME: "a GNU long-name header", tarfile.GNUTYPE_LONGLINK: "a GNU long-link header",
}


class TarStream:
    """Sequential reads of a shard that hash every byte (sha256) and report progress."""

    def __init__(self, handle: BinaryIO, size_bytes: int, on_bytes: Callable[[int], None]) -> None:
        self.handle, self.size, self.offset, self.on_bytes = handle, size_bytes, 0, on_bytes
        self.digest = hashlib.sha256()

    def read(self, n: int) -> bytes:
        data = self.handle.read(n)
        self.digest.update(data)
        self.offset += len(data)
        self.on_bytes(len(data))
        return data

    def skip(self, n: int) -> None:
        while n > 0 and (block := self.read(min(n, READ_CHUNK_BYTES))):
            n -= len(block)

    def rest(self) -> Iterator[bytes]:
        while block := self.read(READ_CHUNK_BYTES):
            yield block


class TarMember:
    """A member header; its payload is read only if :meth:`read` is called (at most once)."""

    def __init__(self, info: tarfile.TarInfo, stream: TarStream) -> None:
        self.info, self._stream, self.consumed = info, stream, 0

    def read(self) -> bytes:
        if self.consumed:
            raise RuntimeError(f"member {self.info.name!r} was already read")
        self.consumed = self.info.size
        return self._stream.read(self.info.size)


def iter_tar_members(stream: TarStream, problem: Callable[[str], None]) -> Iterator[TarMember]:
    """Yield a shard's members in order, reporting structural damage through ``problem``.

    Unread payloads are skipped (but hashed). Stops at the end-of-archive marker, at a corrupt
    header, or where the file is truncated.
    """
    count = 0
    while True:
        start = stream.offset
        header = stream.read(BLOCK)
        if len(header) < BLOCK:
            where = "inside a member header" if header else "without its end-of-archive marker"
            problem(f"truncated: the tar ends {where} at byte {stream.offset} (after {count} members)")
            return
        if header == _ZERO_BLOCK:
            _check_archive_end(stream, problem)
            return
        try:
            info = tarfile.TarInfo.frombuf(header, "utf-8", "surrogateescape")
        except tarfile.HeaderError as exc:
            problem(f"corrupt tar header at byte {start} ({exc}); the rest of the shard is unreadable")
            stream.skip(stream.size)
            return
        padded = -(-info.size // BLOCK) * BLOCK
        if stream.offset + padded > stream.size:
            problem(f"truncated: member {info.name!r} needs {padded} bytes, only "
                    f"{stream.size - stream.offset} remain")
            stream.skip(stream.size)
            return
        member = TarMember(info, stream)
        yield member
        stream.skip(padded - member.consumed)
        count += 1


def _check_archive_end(stream: TarStream, problem: Callable[[str], None]) -> None:
    second = stream.read(BLOCK)
    if len(second) < BLOCK:
        problem("truncated: the end-of-archive marker (two zero blocks) is incomplete")
    elif second != _ZERO_BLOCK:
        problem(f"a tar header follows an empty block at byte {stream.offset - 2 * BLOCK} (members hidden "
                "after the end-of-archive marker)")
    trailing = sum(len(block) - block.count(0) for block in stream.rest())
    if trailing:
        problem(f"{trailing} non-zero bytes after the end-of-archive marker")


def unsafe_name_reason(name: str) -> str | None:
    """Why a tar member name is unsafe to handle (``None`` if it is safe)."""
    if not name:
        return "empty name"
    if name.startswith(("/", "\\")) or re.match(r"[A-Za-z]:", name):
        return "absolute path"
    if ".." in name:
        return "contains '..'"
    if "\\" in name:
        return "contains a backslash"
    if any(ord(c) < 32 or ord(c) == 127 or 0xDC80 <= ord(c) <= 0xDCFF for c in name):
        return "control characters or invalid UTF-8"
    return None

