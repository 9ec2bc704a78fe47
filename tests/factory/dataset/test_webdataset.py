"""Depth that cannot be mis-decoded: the shards read with plain ``webdataset`` (no project code but the
handler), WebDataset's image decoders unable to touch the depth, and schema-1 shards still read.

- ``.decode(wds_decoder)`` gives each trajectory's depth as (n_frames, H, W) uint16 millimetres,
  ``.decode(wds_decoder_p)`` the paper's ``p`` as float32, both equal to the factory reader's.
- ``.decode("torchrgb")``, ``"torch"``, ``"l"``, ``"rgb"``, ``"pil"``, ``"l8"`` (which turn a 16-bit
  ``*.png`` into 8-bit grey or colour, all-1.0 or all-255) leave ``depth.png16`` as bytes.
- A dataset written before schema 2 (``depth.png``, no ``socnav-depth`` chunk) is read by the
  factory reader and passes ``factory.check``; the WebDataset handler refuses it with a pointer.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import webdataset as wds

from factory.check.dataset import check_dataset
from factory.dataset.manifest import read_manifest
from factory.dataset.reader import iter_trajectories, shard_urls, wds_decoder, wds_decoder_p
from factory.dataset.samples import DEPTH_EXT, LEGACY_DEPTH_EXT
from factory.dataset.shards import iter_raw_samples
from tests.factory.dataset_fixtures import TINY_CAMERA, build_dataset, downgrade_dataset

IMAGE_SPECS = ("torchrgb", "torch", "l", "rgb", "pil", "l8")  # WebDataset image decoders users reach for


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_dataset(tmp_path_factory.mktemp("wds") / "dataset")


@pytest.fixture(scope="module")
def old_dataset(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same dataset as the factory wrote it before schema 2."""
    return downgrade_dataset(Path(shutil.copytree(dataset, tmp_path_factory.mktemp("old") / "dataset")))


def by_key(dataset: Path) -> dict[str, np.ndarray]:
    return {t.key: t.depth_mm for t in iter_trajectories(dataset)}


def plain(dataset: Path, *handlers) -> list[dict]:
    return list(wds.WebDataset(shard_urls(dataset), shardshuffle=False).decode(*handlers))


def test_the_handlers_give_millimetres_and_p(dataset: Path) -> None:
    expected = by_key(dataset)
    samples = plain(dataset, wds_decoder)
    assert len(samples) == len(expected) == 9
    for sample in samples:
        depth, meta = sample[DEPTH_EXT], sample["meta.json"]
        assert depth.dtype == np.uint16 and depth.shape == (meta["n_frames"], meta["height_px"], meta["width_px"])
        np.testing.assert_array_equal(depth, expected[sample["__key__"]])
    for sample in plain(dataset, wds_decoder_p):
        p = sample[DEPTH_EXT]
        mm = expected[sample["__key__"]]
        assert p.dtype == np.float32 and p.shape == mm.shape
        np.testing.assert_array_equal(p, (mm / np.float32(TINY_CAMERA.max_range_m * 1000)).astype(np.float32))
        assert p.max() == 1.0 and np.array_equal(p == 1.0, mm == 7000), "exactly 1 where nothing was hit"


@pytest.mark.parametrize("spec", IMAGE_SPECS)
def test_image_decoders_leave_the_depth_alone(dataset: Path, spec: str) -> None:
    expected = by_key(dataset)
    raw = {s.key: s.payloads[DEPTH_EXT] for url in shard_urls(dataset) for s in iter_raw_samples(url)}
    for sample in plain(dataset, spec):
        assert sample[DEPTH_EXT] == raw[sample["__key__"]], f".decode({spec!r}) changed the depth member"
        assert isinstance(sample["meta.json"], dict)
    for sample in plain(dataset, spec, wds_decoder):  # with the handler beside an image decoder: still right
        np.testing.assert_array_equal(sample[DEPTH_EXT], expected[sample["__key__"]])


def test_schema_1_shards_are_still_read(dataset: Path, old_dataset: Path) -> None:
    member = next(iter_raw_samples(shard_urls(old_dataset)[0]))
    assert sorted(member.payloads) == [LEGACY_DEPTH_EXT, "meta.json"]
    assert read_manifest(old_dataset)["shards"] != read_manifest(dataset)["shards"], "the shards were rewritten"
    old, new = by_key(old_dataset), by_key(dataset)
    assert old.keys() == new.keys()
    for key, depth in old.items():
        np.testing.assert_array_equal(depth, new[key])
    assert {t.meta.schema for t in iter_trajectories(old_dataset)} == {1}
    report = check_dataset(old_dataset)
    assert report.ok, report.text()
    with pytest.raises(Exception) as caught:
        plain(old_dataset, wds_decoder)
    assert "read schema-1 shards with factory.dataset.reader.iter_trajectories" in repr(caught.value.__cause__)
