"""Read a factory dataset: per-pedestrian frame sequences, filtered from the manifest.

>>> for traj in iter_trajectories("outputs/datasets/hotel-real", split="train"):
...     traj.depth_mm.shape, traj.meta.x_m.shape   # (N, H, W), (N,)

A dataset may also be an fsspec URL (``s3://bucket/datasets/hotel-real``, ``file://...``): its
manifest and shards are then read with ``fsspec.open(url, "rb")`` (see :mod:`common.storage`).

Never unpickles: samples are PNG + JSON only (see :mod:`factory.dataset.samples`).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from common.storage import Location, base_name, is_remote, join
from factory.dataset.manifest import MANIFEST_NAME, read_manifest
from factory.dataset.samples import Trajectory, decode_sample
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
