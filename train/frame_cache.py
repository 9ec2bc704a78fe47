"""A disk cache of decoded, downscaled depth: epochs after the first (and every later run on the same
shards at the same input size) read each trajectory's model-resolution frames instead of decoding its
16-bit PNGs again.

Decoding dominates the loader (PNG decode, millimetres -> ``p``, block pooling: BENCHMARKS.md), and the
result depends only on the shard's bytes, the trajectory and the input size and pooling, never on the
model, the seed or the coordinates: one cached entry serves every epoch, ablation and seed. An entry is
one uncompressed ``.npz`` per trajectory::

    <cache_dir>/frames/v1/<h>x<w>-<pool>/<shard sha256[:20]>/<key>.npz
        p     (N, h, w) float32  normalised depth at the model input size (train.inputs)
        meta  (bytes,)  uint8    the sample's meta.json, verbatim

It is keyed by the shard's sha256 from its dataset's manifest, so a re-rendered shard never reads a stale
entry; entries are written to a temporary name and renamed, so concurrent ranks and loader workers
never see half a file. Reading uses ``np.load(allow_pickle=False)``: nothing is unpickled.
``data.frame_cache=false`` turns it off; ``SOCNAV_CACHE_DIR`` moves it (``common.paths.cache_dir``).
"""

from __future__ import annotations

import logging
import os
import shutil
import uuid
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Optional

import numpy as np

from common.errors import InputFileError
from common.paths import cache_dir
from factory.dataset.samples import SampleMeta

log = logging.getLogger(__name__)
CACHE_VERSION: Final = "v1"  # bump when depth_mm_to_p / downscale_depth change what a frame becomes
FREE_SPACE_SHARE: Final = 0.5  # a cache may take at most this share of its file system's free space
_writes_failed = False  # set by the first failed write of this process (FrameCache.store)


@dataclass(frozen=True)
class FrameCache:
    """Where one input size's cached trajectories live.

    Attributes:
        root: ``<cache_dir>/frames/<version>/<h>x<w>-<pool>``.
        input_hw: (height, width) of the cached frames.
    """

    root: Path
    input_hw: tuple[int, int]

    @classmethod
    def for_input(cls, input_hw: tuple[int, int], pool: str, base: Optional[Path] = None) -> FrameCache:
        """The cache of ``input_hw`` (height, width) frames pooled with ``pool``, under ``base``
        (default ``common.paths.cache_dir()``)."""
        h, w = input_hw
        return cls((base if base is not None else cache_dir()) / "frames" / CACHE_VERSION / f"{h}x{w}-{pool}",
                   (int(h), int(w)))

    def path(self, shard_sha256: str, key: str) -> Path:
        return self.root / shard_sha256[:20] / f"{key}.npz"

    def has(self, shard_sha256: str, key: str) -> bool:
        return bool(shard_sha256) and self.path(shard_sha256, key).is_file()

    def load(self, shard_sha256: str, key: str, n_frames: int) -> tuple[np.ndarray, SampleMeta]:
        """``(p, meta)`` of a cached trajectory the index says has ``n_frames`` frames.

        Raises:
            InputFileError: the entry is unreadable, or is not ``key``'s ``n_frames`` frames at this input
                size (names the file).
        """
        path = self.path(shard_sha256, key)
        try:
            with np.load(path, allow_pickle=False) as entry:
                p, meta_bytes = entry["p"], entry["meta"].tobytes()
            meta = SampleMeta.from_json(meta_bytes)
        except (OSError, KeyError, TypeError, ValueError, zipfile.BadZipFile) as exc:
            raise InputFileError(path, f"unreadable frame-cache entry ({exc}); delete it, or set "
                                       "data.frame_cache=false") from None
        expected = (n_frames, *self.input_hw)
        if meta.key != key or p.dtype != np.float32 or p.shape != expected or meta.n_frames != n_frames:
            raise InputFileError(path, f"frame-cache entry holds {meta.key}: {p.dtype} {p.shape}, expected {key}: "
                                       f"float32 {expected}; delete it, or set data.frame_cache=false")
        return p, meta

    def store(self, shard_sha256: str, key: str, p: np.ndarray, meta_json: bytes) -> None:
        """Write one entry atomically (a no-op without a shard hash). A failed write (disk full, quota) is
        logged once per process and stops this process's writes: the cache only saves time."""
        global _writes_failed
        if not shard_sha256 or _writes_failed:
            return
        path = self.path(shard_sha256, key)
        tmp = path.with_name(f".{path.stem}.{uuid.uuid4().hex}.tmp.npz")  # unique across ranks and hosts
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savez(tmp, p=np.ascontiguousarray(p, dtype=np.float32), meta=np.frombuffer(meta_json, dtype=np.uint8))
            os.replace(tmp, path)
        except OSError as exc:
            _writes_failed = True
            log.warning("frame cache: cannot write %s (%s); this process decodes without caching from now on",
                        path, exc)
        finally:
            tmp.unlink(missing_ok=True)


def entry_bytes(n_frames: int, input_hw: tuple[int, int]) -> int:
    """Approximate size of one entry: its float32 frames (the meta is a few kB)."""
    return n_frames * input_hw[0] * input_hw[1] * 4


def open_frame_cache(enabled: bool, refs: Sequence, input_hw: tuple[int, int], pool: str,
                     base: Optional[Path] = None) -> Optional[FrameCache]:
    """The run's frame cache, or None when it is off or would not fit (said in the log, with the sizes).

    Args:
        enabled: ``data.frame_cache``.
        refs: every trajectory the run reads (``TrajectoryRef``: ``key``, ``shard_sha256``, ``n_frames``).
        input_hw: model input (height, width); pool: ``data.pool``.
        base: the cache dir (default ``common.paths.cache_dir()``).
    """
    if not enabled:
        return None
    try:
        cache = FrameCache.for_input(input_hw, pool, base)  # cache_dir() creates the base dir
    except OSError as exc:
        log.warning("frame cache off: cannot create the cache dir (%s); set SOCNAV_CACHE_DIR, or "
                    "data.frame_cache=false to silence this", exc)
        return None
    hashed = [r for r in refs if r.shard_sha256]
    missing = [r for r in hashed if not cache.has(r.shard_sha256, r.key)]
    need = sum(entry_bytes(r.n_frames, input_hw) for r in missing)
    total = sum(entry_bytes(r.n_frames, input_hw) for r in hashed)
    probe = next((p for p in (cache.root, *cache.root.parents) if p.exists()), Path("/"))
    free = shutil.disk_usage(probe).free
    if need > FREE_SPACE_SHARE * free:
        log.warning("frame cache off: %d trajectories would add %.1f GB at %dx%d to %s, which has %.1f GB free "
                    "(data.frame_cache=false silences this)", len(missing), need / 1e9, input_hw[1], input_hw[0],
                    cache.root, free / 1e9)
        return None
    try:
        cache.root.mkdir(parents=True, exist_ok=True)
        probe_file = cache.root / f".write-test.{os.getpid()}"
        probe_file.write_bytes(b"")
        probe_file.unlink()
    except OSError as exc:
        log.warning("frame cache off: cannot write to %s (%s); set SOCNAV_CACHE_DIR, or data.frame_cache=false "
                    "to silence this", cache.root, exc)
        return None
    unhashed = len(refs) - len(hashed)
    log.info("frame cache %s: %d of %d trajectories cached, %.2f GB when complete%s", cache.root,
             len(hashed) - len(missing), len(hashed), total / 1e9,
             f" ({unhashed} without a shard hash in their manifest are decoded every time)" if unhashed else "")
    return cache
