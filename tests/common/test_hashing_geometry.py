"""The shared hash and polyline helpers: fixed values (splits and gait phases depend on them)."""

from __future__ import annotations

import hashlib
import math

import pytest

from common.geometry import polyline_length_m
from common.hashing import sha256_file, unit_hash
from factory.sources.population import gait_offset_rad, split_of


def test_unit_hash_is_the_first_eight_sha256_bytes_over_two_to_the_64() -> None:
    digest = hashlib.sha256(b"val:hotel_real_000001").digest()
    assert unit_hash("val:hotel_real_000001") == int.from_bytes(digest[:8], "big") / 2.0**64 == 0.43847664424265753
    assert all(0.0 <= unit_hash(str(i)) < 1.0 for i in range(200))


def test_splits_and_gait_offsets_keep_their_values() -> None:
    # Values of the factory before the helpers moved to common.hashing: datasets keep their splits.
    assert [i for i in range(1, 60) if split_of("hotel", "real", i, 0, 0.1) == "test"] == [15, 17, 18, 33, 40, 51]
    assert gait_offset_rad("hotel_real_000001") == 6.108681832941113
    assert gait_offset_rad("hotel_real_000001") == 2.0 * math.pi * unit_hash("gait/hotel_real_000001")


def test_sha256_file(tmp_path) -> None:
    path = tmp_path / "f.bin"
    path.write_bytes(b"abc" * 1000)
    assert sha256_file(path, chunk_bytes=7) == hashlib.sha256(b"abc" * 1000).hexdigest()


def test_polyline_length() -> None:
    assert polyline_length_m([(0, 0), (3, 4), (3, 5)]) == pytest.approx(6.0)
    assert polyline_length_m([(1.0, 2.0)]) == 0.0 and polyline_length_m([]) == 0.0
