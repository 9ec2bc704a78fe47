"""Final shards from completed units: homogeneous in (source, split), in unit order, size-capped.

Shard names are ``<scene>-<source>-<split>-<k:06d>.tar``; a new shard starts when the current one
reaches ``maxcount`` samples or would pass ``maxsize`` bytes (a single larger sample is kept whole,
never split). No empty shards: a shard file exists only once it has a sample.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any, Final

from common.hashing import sha256_file
from factory.dataset.outdir import crash_point
from factory.dataset.shards import RawSample, ShardFile, iter_raw_samples

_TAR_BLOCK: Final = 512  # tar header / padding granularity


def _member_bytes(sample: RawSample) -> int:
    return sum(_TAR_BLOCK + -(-len(data) // _TAR_BLOCK) * _TAR_BLOCK for data in sample.payloads.values())


class _GroupWriter:
    """Writes one (source, split) group's samples into successive shards."""

    def __init__(self, out_dir: Path, prefix: str, maxcount: int, maxsize: int) -> None:
        self.out_dir, self.prefix, self.maxcount, self.maxsize = out_dir, prefix, maxcount, maxsize
        self.shard: ShardFile | None = None
        self.entry: dict[str, Any] = {}
        self.entries: list[dict[str, Any]] = []

    def add(self, sample: RawSample, record: dict[str, Any]) -> None:
        size = _member_bytes(sample)
        if self.shard is not None and (
            self.shard.samples >= self.maxcount or self.shard.bytes_written + size > self.maxsize
        ):
            self.close()
        if self.shard is None:
            name = f"{self.prefix}-{len(self.entries):06d}.tar"
            self.shard = ShardFile(self.out_dir / name)
            self.entry = {"name": name, "samples": 0, "frames": 0}
        self.shard.write_sample(sample.key, sample.payloads)
        self.entry["samples"] += 1
        self.entry["frames"] += record["frames"]

    def close(self) -> None:
        if self.shard is None:
            return
        crash_point("shard_tmp")  # test hook (factory.dataset.outdir): the .tmp written, not yet committed
        self.shard.commit()
        crash_point("shard")  # test hook: the shard renamed into place
        path = self.shard.path
        self.entry.update(bytes=path.stat().st_size, sha256=sha256_file(path))
        self.entries.append(self.entry)
        self.shard = None

    def abort(self) -> None:
        if self.shard is not None:
            self.shard.abort()


def assemble_shards(
    out_dir: Path,
    scene: str,
    unit_parts: Iterable[tuple[Path, dict[str, Any]]],
    maxcount: int,
    maxsize: int,
) -> list[dict[str, Any]]:
    """Copy the samples of completed unit tars (given in unit order) into the final shards.

    Args:
        unit_parts: (unit tar path, unit record) pairs, in unit order.

    Returns:
        Manifest shard entries ``{name, scene, source, split, samples, frames, bytes, sha256}``.
    """
    writers: dict[tuple[str, str], _GroupWriter] = {}
    try:
        for tar_path, record in unit_parts:
            by_key = {s["key"]: s for s in record["samples"]}
            for sample in iter_raw_samples(tar_path):
                info = by_key[sample.key]
                group = (info["source"], info["split"])
                if group not in writers:
                    writers[group] = _GroupWriter(out_dir, f"{scene}-{group[0]}-{group[1]}", maxcount, maxsize)
                writers[group].add(sample, info)
        for writer in writers.values():
            writer.close()
    except BaseException:
        for writer in writers.values():
            writer.abort()
        raise
    entries = []
    for (source, split), writer in writers.items():
        entries.extend({**e, "scene": scene, "source": source, "split": split} for e in writer.entries)
    return sorted(entries, key=lambda e: e["name"])
