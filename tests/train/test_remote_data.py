"""The trainer reads datasets at fsspec URLs (``memory://``, ``file://``) exactly as from local dirs.

The hand-built ``tiny_root`` datasets are uploaded as they are; the index (``data.root=URL`` and a
URL as a stage dataset) and the loader's windows must equal the local ones. ``memory://`` lives in
one process, so its loader runs with ``workers=0``; ``file://`` is read by a real loader worker.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path

import fsspec
import numpy as np
import pytest

from common import storage
from common.errors import ConfigError
from tests.train.conftest import TINY_TRAIN, compose_train
from train.data import WindowSpec, WindowStream, make_loader, plan_epoch
from train.index import StageData, TrajectoryRef, scan_datasets, stage_data
from train.inputs import PositionNormaliser

SPEC = WindowSpec(frames=3, pad_start=False, input_hw=(24, 32), pool="mean", coordinates="world", target_steps=1)


@pytest.fixture(scope="module")
def roots(tiny_root: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """{"local": tiny_root, "memory": URL, "file": URL}: the same datasets, uploaded file by file."""
    bucket = f"socnav-test-{uuid.uuid4().hex[:12]}"
    urls = {"local": str(tiny_root), "memory": f"memory://{bucket}/datasets",
            "file": f"file://{tmp_path_factory.mktemp('bucket')}/datasets"}
    for kind in ("memory", "file"):
        for dataset in sorted(tiny_root.iterdir()):
            for path in sorted(dataset.iterdir()):
                storage.put_file(path, f"{urls[kind]}/{dataset.name}/{path.name}")
    yield urls
    fsspec.filesystem("memory").rm(f"/{bucket}", recursive=True)


def _stage(root: str, dataset: str = "tiny-real") -> StageData:
    cfg = compose_train([*TINY_TRAIN, f"data.root={root}", f"stages.finetune.datasets=[{dataset}]"])
    return stage_data("finetune", cfg.stages.finetune, cfg.data)


def _content(refs: Sequence[TrajectoryRef]) -> list[tuple]:
    return [(r.key, r.url.rsplit("/", 1)[-1], r.n_frames, r.width_px, r.height_px, r.box_m) for r in refs]


@pytest.mark.parametrize("kind", ["memory", "file"])
def test_index_from_a_url_root_equals_the_local_one(roots: dict[str, str], kind: str) -> None:
    local, remote = _stage(roots["local"]), _stage(roots[kind])
    for split in ("train", "val", "everything"):
        assert _content(getattr(remote, split)) == _content(getattr(local, split)), split
    assert len(local.everything) == 7 and all(r.url.startswith(roots[kind]) for r in remote.everything)
    assert list(remote.manifests.values()) == list(local.manifests.values())
    assert list(remote.manifests) == [f"{roots[kind]}/tiny-real"] and remote.missing == ()
    by_url = _stage("/nonexistent", f"{roots[kind]}/tiny-real")
    assert _content(by_url.everything) == _content(local.everything)


def _windows(root: str, workers: int) -> list[tuple]:
    refs, _ = scan_datasets([storage.join(root, "tiny-real")], source="real", scenes=None)
    plan = plan_epoch(refs, SPEC, epoch=0, seed=0, stride=1, shuffle=False, world_size=1, workers=workers,
                      batch_size=1, drop_last=False)
    stream = WindowStream(plan, 0, SPEC, PositionNormaliser.from_points(r.box_m for r in refs), 0, 0, 0, drop_last=False)
    loader = make_loader(stream, workers=workers, pin_memory=False, prefetch_batches=2)
    return [(b["frame"].tolist(), b["frames"][b["index"]].numpy(), b["velocity"].numpy()) for b in loader]


@pytest.mark.parametrize(("kind", "workers"), [("memory", 0), ("file", 1)])
def test_loader_windows_from_a_url_equal_the_local_ones(roots: dict[str, str], kind: str, workers: int) -> None:
    expected, got = _windows(roots["local"], 0), _windows(roots[kind], workers)
    assert len(got) == len(expected) > 10
    for (frames_a, depth_a, vel_a), (frames_b, depth_b, vel_b) in zip(got, expected):
        assert frames_a == frames_b
        np.testing.assert_array_equal(depth_a, depth_b)
        np.testing.assert_array_equal(vel_a, vel_b)


def test_a_bad_url_names_the_setting() -> None:
    with pytest.raises(ConfigError, match=r"config 'data.root': nosuch://x: unknown storage protocol 'nosuch'"):
        _stage("nosuch://x")
    with pytest.raises(ConfigError, match=r"config 'stages.finetune.datasets': nosuch://y/tiny-real: unknown"):
        _stage("/tmp", "nosuch://y/tiny-real")
