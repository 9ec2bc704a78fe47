"""End-to-end factory runs on small real slices: real PyBullet, real shards, real manifest."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import webdataset as wds

from common.errors import FactoryError
from common.paths import resolve_data_root
from factory.check.dataset import check_dataset
from factory.dataset.manifest import read_manifest
from factory.dataset.reader import iter_trajectories
from factory.dataset.samples import LABEL_FIELDS, META_EXT, PER_FRAME_FIELDS, SampleMeta
from factory.dataset.shards import iter_raw_samples
from factory.render.camera import CameraSpec
from factory.run.pipeline import build_population, run_factory
from factory.run.render_unit import near_plane_frames
from factory.scene.load import load_scene
from tests.factory.conftest import with_scene, write_plain_scene

HOTEL5 = ["+scene=hotel", "select.max_pedestrians=5", "unit_size=2"]


def _digests(out_dir: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out_dir.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def hotel5(tmp_path_factory) -> Path:
    from tests.factory.conftest import TINY_CAMERA, compose_factory

    out = tmp_path_factory.mktemp("hotel5") / "ds"
    report = run_factory(compose_factory([*TINY_CAMERA, *HOTEL5, f"out_dir={out}", "progress=false"]))
    assert report.pedestrians == 5
    assert check_dataset(out).ok, check_dataset(out).text()
    return out


def test_shards_decode_with_every_field(hotel5: Path, factory_cfg) -> None:
    cfg = factory_cfg(*HOTEL5)
    world, recorded, _ = build_population(cfg, load_scene(cfg.scene, resolve_data_root(cfg.data_root)))
    expected_frames = sum(len(t.track) for t in recorded)
    trajectories = list(iter_trajectories(hotel5))
    assert len(trajectories) == 5
    assert sum(t.depth_mm.shape[0] for t in trajectories) == expected_frames
    manifest = read_manifest(hotel5)
    assert manifest["totals"]["frames"] == expected_frames
    for traj in trajectories:
        n = traj.meta.n_frames
        assert traj.depth_mm.dtype == np.uint16 and traj.depth_mm.shape == (n, 48, 64)
        assert all(getattr(traj.meta, f).shape == (n,) for f in PER_FRAME_FIELDS)
        assert np.all(np.diff(traj.meta.frame) == 1)
        assert traj.depth_mm.max() <= 7000 and traj.depth_mm.min() > 0
        np.testing.assert_allclose(traj.meta.min_depth_m, traj.depth_mm.reshape(n, -1).min(1) / 1000.0)
        assert traj.meta.split in ("train", "test") and traj.meta.source == "real"


def test_meta_json_reencodes_to_the_same_bytes(hotel5: Path) -> None:
    """SampleMeta reads and writes meta.json losslessly, in the one canonical form (sorted keys, compact)."""
    shards = [hotel5 / s["name"] for s in read_manifest(hotel5)["shards"]]
    metas = [raw.payloads[META_EXT] for shard in shards for raw in iter_raw_samples(shard)]
    assert len(metas) == 5
    for data in metas:
        assert SampleMeta.from_json(data).to_json() == data
        parsed = json.loads(data)
        assert json.dumps(parsed, sort_keys=True, separators=(",", ":"), allow_nan=False).encode() == data
        # exactly SampleMeta's fields: the factory writes no labels (evaluate.rollouts with a label policy does)
        assert list(parsed) == sorted(set(SampleMeta.__dataclass_fields__) - set(LABEL_FIELDS))


def test_plain_webdataset_reads_the_shards(hotel5: Path) -> None:
    manifest = read_manifest(hotel5)
    urls = [str(hotel5 / s["name"]) for s in manifest["shards"]]
    import cv2

    seen = 0
    for sample in wds.WebDataset(urls, shardshuffle=False).decode():
        meta = sample["meta.json"]
        depth = cv2.imdecode(np.frombuffer(sample["depth.png16"], np.uint8), cv2.IMREAD_UNCHANGED)
        assert depth.shape == (meta["n_frames"] * meta["height_px"], meta["width_px"])
        seen += 1
    assert seen == 5


def test_two_workers_write_identical_bytes(hotel5: Path, factory_cfg) -> None:
    report = run_factory(factory_cfg(*HOTEL5, "workers=2", out="two"))
    assert _digests(report.out_dir) == _digests(hotel5)


def test_same_config_again_is_complete_and_other_config_refused(hotel5: Path, factory_cfg) -> None:
    from tests.factory.conftest import TINY_CAMERA, compose_factory

    again = run_factory(compose_factory([*TINY_CAMERA, *HOTEL5, f"out_dir={hotel5}", "progress=false"]))
    assert again.state == "already complete"
    with pytest.raises(FactoryError, match="camera.width_px"):
        run_factory(compose_factory(["camera.width_px=32", "camera.height_px=48", *HOTEL5, f"out_dir={hotel5}", "progress=false"]))


def test_walking_towards_someone_sees_them_get_nearer(tmp_path: Path, factory_cfg) -> None:
    # Pedestrian 1 walks +x from x=-4 towards pedestrian 2 standing still at x=+2 (both on y=0).
    times = np.arange(0.0, 3.01, 0.5)
    scene = write_plain_scene(
        tmp_path, {1: [(t, -4.0 + 1.0 * t, 0.0) for t in times], 2: [(t, 2.0, 0.0) for t in times]}
    )
    cfg = with_scene(factory_cfg("select.ped_ids=[1]"), scene, tmp_path)
    report = run_factory(cfg)
    (traj,) = list(iter_trajectories(report.out_dir))
    _, h, w = traj.depth_mm.shape
    # Rows around the horizon, centre columns: the other body, never the ground (> 7 m there).
    ahead_m = traj.depth_mm[:, h // 2 - 2 : h // 2 + 3, w // 2 - 1 : w // 2 + 1].min(axis=(1, 2)) / 1000.0
    gap = 2.0 - traj.meta.x_m
    seen = gap < 6.5
    assert seen.sum() > 10
    assert np.all(np.diff(ahead_m[seen]) < 0), "the other pedestrian must get nearer every frame"
    np.testing.assert_allclose(ahead_m[seen], gap[seen], atol=0.35)  # body half-depth ~0.1-0.3 m


def test_missing_scene_is_a_clear_error(factory_cfg) -> None:
    with pytest.raises(FactoryError, match=r"\+scene=NAME"):
        run_factory(factory_cfg())


def test_bad_camera_value_names_the_key_and_writes_nothing(factory_cfg, tmp_path: Path) -> None:
    cfg = factory_cfg("+scene=hotel", "camera.hfov_deg=-5", out="bad")
    with pytest.raises(FactoryError, match="camera.hfov_deg"):
        run_factory(cfg)
    assert not (tmp_path / "bad").exists()


def test_near_plane_frames_are_counted() -> None:
    camera = CameraSpec(width_px=4, height_px=3)
    depth = np.full((4, 3, 4), 7000, dtype=np.uint16)
    depth[1, 0, 0] = 50  # at camera.near_m = 0.05 m
    depth[2, 2, 3] = 51
    depth[3] = 50
    assert near_plane_frames(depth, camera) == 2


def test_a_run_counts_frames_at_the_near_plane(factory_cfg) -> None:
    # Hotel pedestrian 30 walks 0.18-0.27 m from a companion: every one of its 36 frames touches the
    # near plane (at 64x48 the few pixel rays miss the clipped body, at 160x120 they hit it).
    cfg = factory_cfg("+scene=hotel", "select.ped_ids=[30]", "camera.width_px=160", "camera.height_px=120")
    report = run_factory(cfg)
    assert report.near_plane_frames == read_manifest(report.out_dir)["warnings"]["frames_at_near_plane"] == 36
    assert "frames at the camera's near plane: 36" in report.summary()
