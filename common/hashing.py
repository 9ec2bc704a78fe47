"""Stable hashes: of files (content sha256) and of strings to [0, 1) (seeded splits, subsets, phases).

Both are platform independent (sha256), so a trajectory's split, a subset's members and a body's
gait offset never depend on the machine, the Python version or the process.
"""

from __future__ import annotations

import hashlib
from typing import Final

from common.storage import Location, open_binary

_UNIT_SCALE: Final = 2.0**64  # the first 8 digest bytes as an unsigned integer, scaled to [0, 1)


def unit_hash(text: str) -> float:
    """A stable pseudo-random number in [0, 1) from a string: sha256's first 8 bytes / 2**64."""
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big") / _UNIT_SCALE


def sha256_file(path: Location, chunk_bytes: int = 1 << 22) -> str:
    """Hex sha256 of a file (local path or fsspec URL), read in 4 MiB chunks."""
    digest = hashlib.sha256()
    with open_binary(path) as handle:
        while block := handle.read(chunk_bytes):
            digest.update(block)
    return digest.hexdigest()
