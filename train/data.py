"""The WebDataset pipeline: factory shards -> shuffled T-frame windows -> batches, per rank and worker.

Each epoch is *planned* from the trajectory index before any depth is read
(:func:`plan_epoch`): shard order is shuffled with ``(seed, epoch)``, each trajectory gets its
window ends (with a random phase when ``train_stride > 1``), and the resulting sequence is cut into
one contiguous, window-balanced chunk per consumer (``world_size x workers``). A consumer streams
only the shards its chunk touches, through ``webdataset`` (``SimpleShardList`` ->
``tarfile_to_samples`` -> key filter -> decode -> windows; shards at fsspec URLs are opened with
``fsspec.open(url, "rb")``), and decodes only its own trajectories,
so shards are split across ranks and loader workers even when there are fewer shards than
consumers. A consumer yields whole batches of ``batch_size`` windows packed with shared frames
(:func:`train.windows.pack_batch`), drawn in runs of ``run_length`` consecutive windows of one pedestrian. Every rank runs the same number of optimiser steps (:attr:`EpochPlan.steps`), computed
from the plan, so DDP ranks never wait for one another at the end of an epoch.
"""

from __future__ import annotations

import itertools
import multiprocessing
import multiprocessing.context
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np
import torch
import webdataset as wds
from torch.utils.data import DataLoader, IterableDataset, get_worker_info
from webdataset.tariterators import group_by_keys, tar_file_expander

from common.errors import InputFileError
from common.storage import is_remote, open_binary
from factory.dataset.samples import META_EXT, SampleMeta, decode_sample
from train.frame_cache import FrameCache
from train.index import TrajectoryRef, unit_hash
from train.inputs import PositionNormaliser, input_depth
from train.windows import (
    Batch,
    TrajectoryArrays,
    arrays_from_input_depth,
    batches,
    ordered_windows,
    pooled_windows,
    window_ends,
)


@dataclass(frozen=True)
class WindowSpec:
    """How trajectories become windows (the same for every consumer).

    Attributes:
        frames: T.
        pad_start: windows may end before frame T-1 (padded with frame 0).
        input_hw: (height, width) model input size.
        pool: downscaling, ``mean`` | ``min``.
        coordinates: ``world`` | ``ego`` | ``ego_speed`` | ``ego_pace`` features and targets (:mod:`train.inputs`).
        target_steps: k, the target is the mean of the next k velocities (1 = ``v_{t+1}``).
    """

    frames: int
    pad_start: bool
    input_hw: tuple[int, int]
    pool: str
    coordinates: str
    target_steps: int


@dataclass(frozen=True)
class Planned:
    """A trajectory and the window ends it contributes to this epoch."""

    ref: TrajectoryRef
    ends: np.ndarray


@dataclass(frozen=True)
class EpochPlan:
    """One epoch of one split for every consumer.

    Attributes:
        chunks: ``chunks[rank][worker]`` -> trajectories of that consumer, in stream order.
        batch_size: windows per batch.
        steps: full batches every rank runs (the minimum over ranks; 0 = nothing to train on).
    """

    chunks: tuple[tuple[tuple[Planned, ...], ...], ...]
    batch_size: int
    steps: int

    def windows(self, rank: int) -> int:
        """Windows planned for ``rank`` (all its workers)."""
        return sum(len(p.ends) for chunk in self.chunks[rank] for p in chunk)


def _phase(seed: int, epoch: int, key: str, stride: int) -> int:
    return 0 if stride == 1 else int(unit_hash(f"phase:{seed}:{epoch}:{key}") * stride)


def _cut(planned: Sequence[Planned], parts: int) -> list[list[Planned]]:
    """Contiguous chunks of about equal window counts (each trajectory goes where its middle falls)."""
    chunks: list[list[Planned]] = [[] for _ in range(parts)]
    total = sum(len(p.ends) for p in planned) or 1
    before = 0
    for item in planned:
        middle = before + len(item.ends) / 2.0
        chunks[min(parts - 1, int(middle * parts / total))].append(item)
        before += len(item.ends)
    return chunks


def plan_epoch(
    refs: Sequence[TrajectoryRef], spec: WindowSpec, *, epoch: int, seed: int, stride: int, shuffle: bool,
    world_size: int, workers: int, batch_size: int, drop_last: bool,
) -> EpochPlan:
    """Assign trajectories and their window ends of one epoch to every (rank, worker).

    Args:
        refs: the split's trajectories in index order (shard by shard).
        spec: window formation.
        epoch, seed: make the shard order and stride phases reproducible.
        stride: keep every ``stride``-th window end (phase drawn per trajectory and epoch).
        shuffle: shuffle shard order (training); validation keeps index order.
        world_size, workers: ranks and DataLoader workers per rank (0 workers = 1 consumer).
        batch_size: windows per batch.
        drop_last: training drops each worker's last partial batch; validation keeps it.
    """
    urls = list(dict.fromkeys(r.url for r in refs))
    if shuffle:
        np.random.default_rng([seed, epoch]).shuffle(urls)
    rank_of_url = {u: i for i, u in enumerate(urls)}
    ordered = sorted(refs, key=lambda r: rank_of_url[r.url])  # stable: stored order within a shard
    planned = [
        Planned(r, window_ends(r.n_frames, spec.frames, spec.pad_start, stride, _phase(seed, epoch, r.key, stride)))
        for r in ordered
    ]
    per_rank = max(workers, 1)
    flat = _cut([p for p in planned if len(p.ends)], world_size * per_rank)
    chunks = tuple(tuple(tuple(flat[r * per_rank + w]) for w in range(per_rank)) for r in range(world_size))

    def batches(chunk: tuple[Planned, ...]) -> int:
        n = sum(len(p.ends) for p in chunk)
        return n // batch_size if drop_last else -(-n // batch_size)

    steps = min(sum(batches(c) for c in rank_chunks) for rank_chunks in chunks)
    return EpochPlan(chunks=chunks, batch_size=batch_size, steps=steps)


class WindowStream(IterableDataset):
    """Batches of one rank's share of an :class:`EpochPlan`; each DataLoader worker streams its chunk.

    Args:
        plan: the epoch plan (its ``batch_size`` windows per batch).
        rank: this process's rank.
        spec: window formation.
        normaliser: coordinate normalisation.
        shuffle_pool: trajectories held for shuffling; ``0`` = ordered windows (validation).
        seed: shuffle seed (combined with the epoch, rank and worker).
        epoch: epoch number.
        run_length: consecutive windows of one pedestrian drawn together (shuffled streams only).
        drop_last: drop each worker's last partial batch (training).
        cache: read and fill this frame cache (:mod:`train.frame_cache`); None decodes every time.
    """

    def __init__(
        self, plan: EpochPlan, rank: int, spec: WindowSpec, normaliser: PositionNormaliser,
        shuffle_pool: int, seed: int, epoch: int, run_length: int = 1, drop_last: bool = True,
        cache: Optional[FrameCache] = None,
    ) -> None:
        super().__init__()
        self.plan, self.rank, self.spec, self.normaliser = plan, rank, spec, normaliser
        self.shuffle_pool, self.seed, self.epoch = shuffle_pool, seed, epoch
        self.run_length, self.drop_last, self.cache = run_length, drop_last, cache

    def chunk(self, worker: int) -> tuple[Planned, ...]:
        return self.plan.chunks[self.rank][worker]

    def _arrays(self, meta: SampleMeta, p: np.ndarray) -> TrajectoryArrays:
        s = self.spec
        return arrays_from_input_depth(meta, p, self.normaliser, s.coordinates, s.target_steps)

    def _decoded(self, url: str, keys: dict[str, str]) -> Iterator[tuple[str, SampleMeta, np.ndarray]]:
        """``(key, meta, p)`` of the samples ``keys`` (key -> shard sha256) of one shard, in stored order;
        each is written to the frame cache (when there is one) as it is decoded."""
        pipeline = wds.DataPipeline(
            wds.SimpleShardList([url]),
            *((_fsspec_streams, tar_file_expander, group_by_keys) if is_remote(url) else (wds.tarfile_to_samples(),)),
            wds.select(lambda s: s["__key__"] in keys),
        )
        for sample in pipeline:
            traj = decode_sample(sample)  # either sample schema (its members, keyed by extension)
            p = input_depth(traj.depth_mm, float(traj.meta.max_range_m), self.spec.input_hw, self.spec.pool)
            if self.cache is not None:
                self.cache.store(keys[sample["__key__"]], sample["__key__"], p, sample[META_EXT])
            yield sample["__key__"], traj.meta, p

    def _trajectories(self, chunk: tuple[Planned, ...]) -> Iterator[tuple[TrajectoryArrays, np.ndarray]]:
        """This chunk's trajectories and their window ends, in chunk order (shard by shard, stored order
        within a shard): read from the frame cache where it has them, decoded from the shards otherwise."""
        for url, group in itertools.groupby(chunk, key=lambda p: p.ref.url):
            planned = list(group)
            cache = self.cache
            missing = {p.ref.key: p.ref.shard_sha256 for p in planned
                       if cache is None or not cache.has(p.ref.shard_sha256, p.ref.key)}
            decoded = self._decoded(url, missing) if missing else None
            try:
                for item in planned:
                    key = item.ref.key
                    if key in missing:
                        got, meta, p = next(decoded, (None, None, None))
                        if got != key:
                            where = "absent from the shard" if got is None else f"found {got} in its place"
                            raise InputFileError(url, f"sample {key}: {where}; the shard changed after it was indexed")
                    else:
                        p, meta = cache.load(item.ref.shard_sha256, key, item.ref.n_frames)
                    yield self._arrays(meta, p), item.ends
            finally:
                if decoded is not None:
                    decoded.close()  # the shard's file now, not when the generator is collected

    def __iter__(self) -> Iterator[Batch]:
        """In a DataLoader worker: that worker's chunk. In the training process itself (no workers):
        every chunk of the rank, round-robin, skipping the exhausted ones -- the order in which a
        DataLoader with one worker per chunk delivers them, so a run reads the same batches whether
        its loader has workers or not."""
        info = get_worker_info()
        if info is not None:
            return self.worker_batches(info.id)
        return round_robin([self.worker_batches(w) for w in range(len(self.plan.chunks[self.rank]))])

    def worker_batches(self, worker: int) -> Iterator[Batch]:
        """The batches of chunk ``worker`` of this rank."""
        chunk = self.chunk(worker)
        if not chunk:
            return iter(())
        items = self._trajectories(chunk)
        if self.shuffle_pool == 0:
            windows = ordered_windows(items)
        else:
            rng = np.random.default_rng([self.seed, self.epoch, self.rank, worker])
            windows = pooled_windows(items, self.shuffle_pool, rng, self.run_length)
        return batches(windows, self.spec.frames, self.plan.batch_size, self.drop_last)

    def cached(self) -> bool:
        """Every trajectory of this rank's share is in the frame cache (reading it decodes nothing)."""
        return self.cache is not None and all(
            self.cache.has(p.ref.shard_sha256, p.ref.key) for chunk in self.plan.chunks[self.rank] for p in chunk)


def round_robin(streams: Sequence[Iterator[Batch]]) -> Iterator[Batch]:
    """One item of each stream in turn, dropping a stream once it is exhausted."""
    active = list(streams)
    while active:
        for stream in list(active):
            item = next(stream, None)
            if item is None:
                active.remove(stream)
            else:
                yield item


def _fsspec_streams(shards: Iterable[dict]) -> Iterator[dict]:
    """WebDataset's url opener for fsspec URLs: each shard opened with ``fsspec.open(url, "rb")``, closed
    when the next one is asked for (webdataset's own opener knows no ``s3://`` or ``memory://``)."""
    for shard in shards:
        with open_binary(shard["url"]) as stream:
            yield {**shard, "stream": stream}


def _init_worker(_: int) -> None:
    """Loader workers: one thread each, so the model keeps the cores."""
    torch.set_num_threads(1)
    cv2.setNumThreads(1)


def loader_context() -> multiprocessing.context.BaseContext:
    """The loader workers' start method: forkserver (workers start from a clean process, never from a
    fork of one holding threads and locks; a fork after Ray/PyBullet/OpenMP threads can deadlock).

    A forkserver child re-applies the parent's *default* start method; inside a Hydra joblib sweep job
    that default is loky's, which the child does not know ("cannot find context for 'loky'"), so a
    non-standard default is reset to forkserver first.
    """
    if multiprocessing.get_start_method(allow_none=True) not in (None, "fork", "spawn", "forkserver"):
        multiprocessing.set_start_method("forkserver", force=True)
    return multiprocessing.get_context("forkserver")


def make_loader(stream: WindowStream, workers: int, pin_memory: bool, prefetch_batches: int) -> DataLoader:
    """A DataLoader over a :class:`WindowStream` (its batches, dicts of arrays, become dicts of tensors)."""
    if workers > len(stream.plan.chunks[stream.rank]):
        raise ValueError("plan has fewer worker chunks than loader workers")
    return DataLoader(
        stream, batch_size=None, num_workers=workers, pin_memory=pin_memory,
        worker_init_fn=_init_worker if workers else None,
        prefetch_factor=prefetch_batches if workers else None, persistent_workers=False,
        multiprocessing_context=loader_context() if workers else None,
    )
