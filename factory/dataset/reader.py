"""Read a factory dataset: per-pedestrian frame sequences, filtered from the manifest.

>>> for traj in iter_trajectories("outputs/datasets/hotel-real", split="train"):
...     traj.depth_mm.shape, traj.meta.x_m.shape   # (N, H, W), (N,)

A dataset may also be an fsspec URL (``s3://bucket/datasets/hotel-real``, ``file://...``): its
manifest and shards are then read with ``fsspec.open(url, "rb")`` (see :mod:`common.storage`).
Both sample schemas are read (:mod:`factory.dataset.samples`).

With plain WebDataset, :func:`wds_decoder` (millimetres) or :func:`wds_decoder_p` (the paper's ``p``)
is the handler to pass to ``.decode(...)``:

>>> for sample in wds.WebDataset(shard_urls("outputs/datasets/hotel-real", split="train")).decode(wds_decoder):
...     sample["depth.png16"].shape, sample["meta.json"]["n_frames"]   # (N, H, W) uint16, N

Never unpickles: samples are PNG + JSON only (see :mod:`factory.dataset.samples`).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from common.storage import Location, base_name, is_remote, join
from factory.dataset.manifest import MANIFEST_NAME, read_manifest
from factory.dataset.samples import DEPTH_EXT, LEGACY_DEPTH_EXT, Trajectory, decode_depth, decode_sample
from factory.dataset.shards import iter_raw_samples


def dataset_dir(path: Location) -> Location:
    """A dataset directory from a directory or a ``manifest.json`` path (a URL stays a URL)."""
    if is_remote(path):
        url = path.rstrip("/")
        return url[: -len(MANIFEST_NAME) - 1] if base_name(url) == MANIFEST_NAME else url
    path = Path(path)
    return path.parent if path.is_file() else path


def select_shards(
    manifest: dict[str, Any], split: str | None = None, source: str | None = None, scene: str | None = None
) -> list[dict[str, Any]]:
    """Manifest shard entries matching the filters (``None`` = any), in name order."""
    return [
        s
        for s in manifest["shards"]
        if (split is None or s["split"] == split)
        and (source is None or s["source"] == source)
        and (scene is None or s["scene"] == scene)
    ]


def shard_urls(path: Location, **filters: str | None) -> list[str]:
    """Paths (or URLs) of the selected shards of a dataset (for WebDataset pipelines)."""
    root = dataset_dir(path)
    return [str(join(root, s["name"])) for s in select_shards(read_manifest(root), **filters)]


def iter_trajectories(
    path: Location, split: str | None = None, source: str | None = None, scene: str | None = None
) -> Iterator[Trajectory]:
    """Yield every matching pedestrian trajectory, shard by shard, in stored order."""
    for url in shard_urls(path, split=split, source=source, scene=scene):
        for raw in iter_raw_samples(url):
            yield decode_sample(raw.payloads)


def _depth_member(key: str, data: bytes) -> tuple[np.ndarray, float] | None:
    """The decoded depth member a WebDataset handler was given, or None for another member."""
    if key.endswith("." + LEGACY_DEPTH_EXT):
        raise ValueError(f"{key.lstrip('.')} is a schema-1 member (no frame count of its own): read schema-1 shards "
                         "with factory.dataset.reader.iter_trajectories, or decode it with the meta.json's n_frames")
    return decode_depth(data) if key.endswith("." + DEPTH_EXT) else None


def wds_decoder(key: str, data: bytes) -> np.ndarray | None:
    """WebDataset handler: ``.decode(wds_decoder)`` turns ``depth.png16`` into (n_frames, H, W) uint16 millimetres.

    Every other member is left to WebDataset's own handlers (``meta.json`` becomes a dict), also when
    image handlers are given too (``.decode("torchrgb", wds_decoder)``: they never claim ``depth.png16``).

    Raises:
        ValueError: a schema-1 ``depth.png`` (WebDataset wraps it in a ``DecodingError``).
    """
    decoded = _depth_member(key, data)
    return None if decoded is None else decoded[0]


def wds_decoder_p(key: str, data: bytes) -> np.ndarray | None:
    """WebDataset handler like :func:`wds_decoder`, giving the paper's normalised depth instead:
    ``p = depth_mm / (max_range_m * 1000)``, (n_frames, H, W) float32 in [0, 1], exactly 1 where nothing was hit."""
    decoded = _depth_member(key, data)
    if decoded is None:
        return None
    depth_mm, max_range_m = decoded
    return (depth_mm / np.float32(max_range_m * 1000.0)).astype(np.float32)
