"""The frame cache: a warm cache gives the bytes a cold one and no cache give, without reading the shards."""

from __future__ import annotations

import csv
import logging
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from common.errors import InputFileError
from tests.train.conftest import REAL_LAYOUT, write_dataset
from train.data import WindowSpec, WindowStream, make_loader, plan_epoch
from train.frame_cache import FrameCache, open_frame_cache
from train.index import scan_datasets
from train.inputs import PositionNormaliser
from train.trainer import train

INPUT_HW = (12, 16)  # half the tiny shards' 24x32: the cache holds the pooled frames
SPEC = WindowSpec(frames=3, pad_start=True, input_hw=INPUT_HW, pool="mean", coordinates="ego", target_steps=2)


def _batches(dataset: Path, cache: FrameCache | None, workers: int = 0, refs=None,
             plan_workers: int | None = None) -> list[dict[str, np.ndarray]]:
    """The batches of one epoch, read by ``workers`` loader workers from a plan cut for ``plan_workers``
    (default ``workers``) consumers."""
    refs = refs or scan_datasets([dataset], source="real", scenes=None)[0]
    plan = plan_epoch(refs, SPEC, epoch=0, seed=3, stride=1, shuffle=True, world_size=1,
                      workers=workers if plan_workers is None else plan_workers, batch_size=4, drop_last=False)
    stream = WindowStream(plan, 0, SPEC, PositionNormaliser.from_points(r.box_m for r in refs), shuffle_pool=3,
                          seed=3, epoch=0, run_length=2, drop_last=False, cache=cache)
    loader = make_loader(stream, workers=workers, pin_memory=False, prefetch_batches=2)
    return [{k: v.numpy() for k, v in batch.items()} for batch in loader]


def _assert_same(a: list[dict[str, np.ndarray]], b: list[dict[str, np.ndarray]]) -> None:
    assert len(a) == len(b) > 0
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for key in x:
            assert x[key].dtype == y[key].dtype and np.array_equal(x[key], y[key]), key


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    return write_dataset(tmp_path / "tiny-real", REAL_LAYOUT)


@pytest.mark.parametrize("workers", [0, 1])
def test_warm_cache_gives_the_same_batches_without_reading_the_shards(dataset: Path, tmp_path: Path,
                                                                      workers: int) -> None:
    cache = FrameCache.for_input(INPUT_HW, "mean", tmp_path / "cache")
    refs, _ = scan_datasets([dataset], source="real", scenes=None)  # the index (meta.json only) is read once
    uncached = _batches(dataset, None, workers, refs)
    assert not cache.root.exists()
    cold = _batches(dataset, cache, workers, refs)
    entries = sorted(cache.root.rglob("*.npz"))
    assert len(entries) == 7  # every train-split pedestrian of REAL_LAYOUT, nothing else (no temporary files)
    assert not list(cache.root.rglob("*.tmp*"))
    for shard in dataset.glob("*.tar"):  # a warm cache must not need them: make them unreadable garbage
        shard.write_bytes(b"not a tar")
    warm = _batches(dataset, cache, workers, refs)
    _assert_same(uncached, cold)
    _assert_same(uncached, warm)


def test_an_epoch_read_in_process_gives_the_batches_of_its_loader_workers_in_their_order(dataset: Path,
                                                                                        tmp_path: Path) -> None:
    refs, _ = scan_datasets([dataset], source="real", scenes=None)
    by_workers = _batches(dataset, None, workers=2, refs=refs)
    in_process = _batches(dataset, None, workers=0, refs=refs, plan_workers=2)
    one_chunk = _batches(dataset, None, workers=0, refs=refs)
    _assert_same(by_workers, in_process)
    assert [len(b["index"]) for b in by_workers] == [len(b["index"]) for b in in_process]
    assert len(one_chunk) < len(by_workers) or any(  # a one-chunk plan is another epoch: the test can fail
        not np.array_equal(a["frames"], b["frames"]) for a, b in zip(one_chunk, by_workers))


def test_entries_are_per_shard_hash_and_input_size(dataset: Path, tmp_path: Path) -> None:
    refs, _ = scan_datasets([dataset], source="real", scenes=None)
    assert all(len(r.shard_sha256) == 64 for r in refs)
    base = tmp_path / "cache"
    _batches(dataset, FrameCache.for_input(INPUT_HW, "mean", base))
    other = FrameCache.for_input((6, 8), "mean", base)
    assert not any(other.has(r.shard_sha256, r.key) for r in refs)
    one = refs[0]
    p, meta = FrameCache.for_input(INPUT_HW, "mean", base).load(one.shard_sha256, one.key, one.n_frames)
    assert p.shape == (one.n_frames, *INPUT_HW) and p.dtype == np.float32 and meta.key == one.key
    assert not FrameCache.for_input(INPUT_HW, "mean", base).has("", one.key)  # no hash, no entry


def test_a_damaged_entry_is_an_error_naming_it(dataset: Path, tmp_path: Path) -> None:
    cache = FrameCache.for_input(INPUT_HW, "mean", tmp_path / "cache")
    _batches(dataset, cache)
    victim = sorted(cache.root.rglob("*.npz"))[0]
    victim.write_bytes(victim.read_bytes()[:100])
    with pytest.raises(InputFileError, match=f"{re.escape(str(victim))}.*unreadable frame-cache entry.*data.frame_cache=false"):
        _batches(dataset, cache)


def test_a_cache_that_would_not_fit_is_turned_off_and_says_so(dataset: Path, tmp_path: Path,
                                                             caplog: pytest.LogCaptureFixture) -> None:
    refs, _ = scan_datasets([dataset], source="real", scenes=None)
    huge = [type(r)(**{**r.__dict__, "n_frames": 10**12}) for r in refs]
    with caplog.at_level(logging.INFO, logger="train.frame_cache"):
        assert open_frame_cache(True, huge, INPUT_HW, "mean", tmp_path / "cache") is None
        assert "frame cache off" in caplog.text and "GB free" in caplog.text
        assert open_frame_cache(False, refs, INPUT_HW, "mean", tmp_path / "cache") is None
        cache = open_frame_cache(True, refs, INPUT_HW, "mean", tmp_path / "cache")
    assert cache is not None and "0 of 7 trajectories cached" in caplog.text
    not_a_dir = tmp_path / "a-file"  # unwritable even for root: the cache dir would have to live inside a file
    not_a_dir.write_text("")
    with caplog.at_level(logging.INFO, logger="train.frame_cache"):
        assert open_frame_cache(True, refs, INPUT_HW, "mean", not_a_dir) is None
    assert "cannot write to" in caplog.text


def _losses(out_dir: Path) -> list[tuple[str, str, str]]:
    with open(out_dir / "metrics.csv") as handle:
        return [(row["train_loss"], row["val_loss"], row["train_windows"]) for row in csv.DictReader(handle)]


def test_training_with_the_cache_learns_exactly_what_it_learns_without(train_cfg, tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch,
                                                                      caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setenv("SOCNAV_CACHE_DIR", str(tmp_path / "cache"))
    runs = {}
    for name, overrides in (("off", ["data.frame_cache=false"]), ("cold", []), ("warm", []),
                            ("warm-workers", ["data.in_process_when_cached=false"])):
        out = tmp_path / name
        with caplog.at_level(logging.INFO, logger="train.trainer"):
            caplog.clear()
            train(train_cfg("data.input_width_px=16", "data.input_height_px=12", "data.workers=2", f"out_dir={out}",
                            *overrides))
        runs[name] = _losses(out)
        assert ("read in the training process" in caplog.text) == (name == "warm"), name
        if name == "off":
            assert not (tmp_path / "cache" / "frames").exists()
    assert len(list((tmp_path / "cache" / "frames").rglob("*.npz"))) > 0
    assert runs["off"] == runs["cold"] == runs["warm"] == runs["warm-workers"]
    shutil.rmtree(tmp_path / "cache")


def test_a_failed_write_is_logged_once_and_training_data_are_unchanged(dataset: Path, tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch,
                                                                     caplog: pytest.LogCaptureFixture) -> None:
    import train.frame_cache as frame_cache

    def disk_full(*_, **__):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(frame_cache.np, "savez", disk_full)
    monkeypatch.setattr(frame_cache, "_writes_failed", False)
    cache = FrameCache.for_input(INPUT_HW, "mean", tmp_path / "cache")
    with caplog.at_level(logging.WARNING, logger="train.frame_cache"):
        _assert_same(_batches(dataset, None), _batches(dataset, cache))
    assert caplog.text.count("cannot write") == 1 and "No space left" in caplog.text
    assert not list(cache.root.rglob("*.npz"))


def test_an_entry_of_another_length_is_refused(dataset: Path, tmp_path: Path) -> None:
    refs, _ = scan_datasets([dataset], source="real", scenes=None)
    cache = FrameCache.for_input(INPUT_HW, "mean", tmp_path / "cache")
    _batches(dataset, cache, refs=refs)
    one = refs[0]
    with pytest.raises(InputFileError, match=r"expected .*float32 \(99, 12, 16\)"):
        cache.load(one.shard_sha256, one.key, 99)
