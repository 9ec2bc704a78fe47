"""Window formation: right frames, right next velocity, never across pedestrians — through the real pipeline."""

from __future__ import annotations

import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from factory.dataset.reader import iter_trajectories
from tests.factory.dataset_fixtures import downgrade_dataset
from tests.train.conftest import CLOSE_MM, MAX_RANGE_M, REAL_LAYOUT, code_mm, heading_of, velocity_of
from train.data import WindowSpec, WindowStream, make_loader, plan_epoch
from train.index import TrajectoryRef, scan_datasets
from train.inputs import PositionNormaliser
from train.windows import (
    TrajectoryArrays,
    _runs,
    batches,
    make_window,
    pack_batch,
    pooled_windows,
    trajectory_arrays,
    window_ends,
)

NATIVE_HW = (24, 32)


def test_window_ends_stop_before_the_last_frame_and_respect_padding() -> None:
    assert window_ends(6, 3, pad_start=False).tolist() == [2, 3, 4]
    assert window_ends(6, 3, pad_start=True).tolist() == [0, 1, 2, 3, 4]
    assert window_ends(3, 3, pad_start=False).tolist() == []  # T frames + a next one needed
    assert window_ends(1, 1, pad_start=True).tolist() == []  # no next frame at all
    assert window_ends(9, 3, pad_start=True, stride=3, offset=1).tolist() == [1, 4, 7]


def _arrays(n: int) -> TrajectoryArrays:
    return TrajectoryArrays(
        key="k", p=np.arange(n, dtype=np.float32)[:, None, None] * np.ones((1, 2, 2), np.float32),
        features=np.arange(n * 4, dtype=np.float32).reshape(n, 4),
        targets_mps=np.stack([np.arange(1, n + 1), -np.arange(1, n + 1)], axis=1).astype(np.float32),  # v_{t+1}
        min_p=np.arange(n, dtype=np.float32) / 10, frame=np.arange(50, 50 + n),
        change_mps=np.arange(n, dtype=np.float32) / 100,
    )


def test_make_window_takes_history_next_frame_and_next_velocity() -> None:
    w = make_window(_arrays(6), t=3, frames=3)
    assert w["frame"].tolist() == [51, 52, 53, 54]
    assert w["depth"][:, 0, 0].tolist() == [1.0, 2.0, 3.0]
    assert w["next_depth"][0, 0] == 4.0
    assert w["velocity"].tolist() == [4.0, -4.0]  # v_{t+1}, not v_t
    assert w["min_p"] == pytest.approx(0.3)  # min(p_t) of the last input frame
    assert w["velocity_change"] == pytest.approx(0.03)
    assert w["pos_goal"][:, 0].tolist() == [4.0, 8.0, 12.0]
    padded = make_window(_arrays(6), t=0, frames=3)
    assert padded["frame"].tolist() == [50, 50, 50, 51]
    with pytest.raises(IndexError):
        make_window(_arrays(6), t=5, frames=3)  # frame 5 has no next frame


def _five_pedestrians(n: int = 8) -> list[tuple[TrajectoryArrays, np.ndarray]]:
    base = _arrays(n)
    return [(TrajectoryArrays(f"p{i}", base.p + 10 * i, base.features, base.targets_mps, base.min_p,
                              frame=np.arange(n) + 100 * i, change_mps=base.change_mps), window_ends(n, 2, True)) for i in range(5)]


@pytest.mark.parametrize("run_length", [1, 3])
def test_pooled_windows_yield_every_window_once_and_mix_pedestrians(run_length: int) -> None:
    out = list(pooled_windows(_five_pedestrians(), pool=3, rng=np.random.default_rng(0), run_length=run_length))
    got = Counter((int(a.frame[t]) // 100, t) for a, t in out)
    assert got == Counter({(i, t): 1 for i in range(5) for t in range(7)})
    first_ten = {int(a.frame[t]) // 100 for a, t in out[:10]}
    assert len(first_ten) >= 2
    if run_length > 1:  # runs of consecutive windows of one pedestrian come out together
        changes = [k for k in range(1, len(out)) if out[k][0] is not out[k - 1][0] or out[k][1] != out[k - 1][1] + 1]
        assert np.mean(np.diff([0, *changes, len(out)])) > 1.5


def test_runs_cut_a_trajectory_into_consecutive_pieces() -> None:
    for seed in range(5):
        runs = _runs(np.arange(2, 13), 4, np.random.default_rng(seed))
        assert sorted(t for run in runs for t in run) == list(range(2, 13))
        assert all(run == list(range(run[0], run[0] + len(run))) and len(run) <= 4 for run in runs)
        assert sum(len(run) < 4 for run in runs) <= 2  # only the first (random phase) and the last are short


def test_packed_batches_hold_each_frame_once_and_rebuild_every_window() -> None:
    """pack_batch's shared frames + indices give back make_window's arrays, padded starts included."""
    items = _five_pedestrians()
    windows = list(pooled_windows(items, pool=5, rng=np.random.default_rng(1), run_length=4))
    packed = list(batches(windows, frames=3, batch_size=6, drop_last=False))
    assert [len(b["velocity"]) for b in packed] == [6] * 5 + [5]
    for batch, group in zip(packed, [windows[i:i + 6] for i in range(0, len(windows), 6)]):
        needed = {(id(a), int(i)) for a, t in group for i in [*np.maximum(np.arange(t - 2, t + 1), 0), t + 1]}
        assert len(batch["frames"]) == len(needed)
        for b, (arrays, t) in enumerate(group):
            w = make_window(arrays, t, 3)
            np.testing.assert_array_equal(batch["frames"][batch["index"][b]], w["depth"])
            np.testing.assert_array_equal(batch["frames"][batch["next_index"][b]], w["next_depth"])
            for name in ("pos_goal", "velocity", "min_p", "velocity_change", "frame"):
                np.testing.assert_array_equal(batch[name][b], w[name])
    one = pack_batch([(items[0][0], 4), (items[0][0], 5)], frames=3)  # frames 2..6 of one pedestrian, once each
    assert one["frames"][:, 0, 0].tolist() == [2.0, 3.0, 4.0, 5.0, 6.0]


def _decode_ped(depth_frame_mm: float) -> tuple[int, int]:
    """Invert code_mm: (ped, frame index) from a frame's typical value."""
    value = int(round(depth_frame_mm)) - 1000
    return value // 200, (value % 200) // 10


@pytest.mark.parametrize("workers", [0, 2])
def test_pipeline_windows_are_right_and_complete(tiny_root: Path, workers: int) -> None:
    refs, _ = scan_datasets([tiny_root / "tiny-real"], source="real", scenes=None)
    assert sorted(r.key for r in refs) == [f"tiny_real_{p:06d}" for p in range(1, 8)]  # test split excluded
    spec = WindowSpec(frames=3, pad_start=False, input_hw=NATIVE_HW, pool="mean", coordinates="world", target_steps=1)
    plan = plan_epoch(refs, spec, epoch=0, seed=0, stride=1, shuffle=True, world_size=1, workers=workers,
                      batch_size=1, drop_last=False)
    normaliser = PositionNormaliser.from_points(r.box_m for r in refs)
    stream = WindowStream(plan, 0, spec, normaliser, shuffle_pool=3, seed=0, epoch=0, drop_last=False)
    seen = Counter()
    loader = make_loader(stream, workers=workers, pin_memory=False, prefetch_batches=2)
    for batch in loader:
        depth_mm = batch["frames"][batch["index"][0]].numpy() * MAX_RANGE_M * 1000  # (T, H, W)
        frames = batch["frame"][0].tolist()
        ped, t_last = _decode_ped(np.median(depth_mm[-1]))
        for k in range(3):  # every input frame is this pedestrian's frame t-2+k
            assert _decode_ped(np.median(depth_mm[k])) == (ped, t_last - 2 + k)
        assert frames == [100 * ped + t_last - 2 + k for k in range(4)]
        nxt_mm = batch["frames"][batch["next_index"][0]].numpy() * MAX_RANGE_M * 1000
        assert _decode_ped(np.median(nxt_mm)) == (ped, t_last + 1)
        np.testing.assert_allclose(batch["velocity"][0].numpy(), velocity_of(ped, t_last + 1), rtol=1e-6)
        close = t_last % 3 == 0
        assert float(batch["min_p"][0]) == pytest.approx((CLOSE_MM if close else code_mm(ped, t_last)) / 7000.0)
        seen[(ped, t_last)] += 1
    expected = {(p, t) for _, _, peds in REAL_LAYOUT[:2] for p, n in peds for t in range(2, n - 1)}
    assert seen == Counter({k: 1 for k in expected})


def test_pipeline_matches_the_factory_reader(tiny_root: Path) -> None:
    """Windows carry exactly the factory reader's normalised frames (downscaled by 2 here)."""
    refs, _ = scan_datasets([tiny_root / "tiny-real"], source="real", scenes=None)
    normaliser = PositionNormaliser.from_points(r.box_m for r in refs)
    traj = next(t for t in iter_trajectories(tiny_root / "tiny-real", split="train") if t.meta.ped_id == 5)
    arrays = trajectory_arrays(traj, normaliser, (12, 16), "mean", "world", 1)
    p = traj.depth_mm.astype(np.float32) / np.float32(traj.meta.max_range_m * 1000.0)  # the README's p
    np.testing.assert_allclose(arrays.p, p.reshape(-1, 12, 2, 16, 2).mean(axis=(2, 4)), atol=1e-6)
    assert arrays.min_p.tolist() == pytest.approx((traj.meta.min_depth_m / 7.0).tolist())
    w = make_window(arrays, 4, 3)
    np.testing.assert_allclose(w["pos_goal"][-1, :2], normaliser.normalise([traj.meta.x_m[4], traj.meta.y_m[4]]))
    np.testing.assert_allclose(w["pos_goal"][-1, 2:], normaliser.normalise(traj.meta.goal_m))


def test_refs_know_their_shard_and_extent(tiny_root: Path) -> None:
    refs, manifests = scan_datasets([tiny_root / "tiny-real"], source=None, scenes=["tiny"])
    assert len(manifests) == 1
    ref: TrajectoryRef = next(r for r in refs if r.key == "tiny_real_000002")
    assert Path(ref.url).name == "tiny-real-train-000000.tar" and ref.n_frames == 3
    assert ref.box_m == pytest.approx((-2.0, 7.0, -2.0, 2.1))  # x from -2 to the goal at 7, y from the goal at -2
    assert scan_datasets([tiny_root / "tiny-real"], source="synthetic", scenes=None)[0] == []
    assert scan_datasets([tiny_root / "tiny-real"], source=None, scenes=["other"])[0] == []


def _windows_in_a_sweep_job(root: str) -> int:
    """Run a 1-worker loader inside a joblib/loky job process (how `hydra/launcher=parallel` runs jobs)."""
    refs, _ = scan_datasets([Path(root) / "tiny-real"], source="real", scenes=None)
    spec = WindowSpec(frames=3, pad_start=False, input_hw=NATIVE_HW, pool="mean", coordinates="world", target_steps=1)
    plan = plan_epoch(refs, spec, epoch=0, seed=0, stride=1, shuffle=False, world_size=1, workers=1,
                      batch_size=4, drop_last=False)
    stream = WindowStream(plan, 0, spec, PositionNormaliser.from_points(r.box_m for r in refs), 3, 0, 0, drop_last=False)
    loader = make_loader(stream, workers=1, pin_memory=False, prefetch_batches=2)
    return sum(batch["velocity"].shape[0] for batch in loader)


def test_loader_workers_start_inside_a_joblib_sweep_job(tiny_root: Path) -> None:
    joblib = pytest.importorskip("joblib")  # the sweep extra's launcher runs every job in a loky process
    counts = joblib.Parallel(n_jobs=2, backend="loky")(joblib.delayed(_windows_in_a_sweep_job)(str(tiny_root))
                                                       for _ in range(2))
    expected = _windows_in_a_sweep_job(str(tiny_root))  # the same loader in this (plain) process
    assert expected > 0 and counts == [expected, expected]


def test_ego_coordinates_turn_goal_and_target_into_the_heading_frame(tiny_root: Path) -> None:
    """ego: per step the goal as seen from the agent in its own heading frame; the target v_{t+1} in the
    heading frame of t. Rotating back gives the world values exactly."""
    refs, _ = scan_datasets([tiny_root / "tiny-real"], source="real", scenes=None)
    normaliser = PositionNormaliser.from_points(r.box_m for r in refs)
    traj = next(t for t in iter_trajectories(tiny_root / "tiny-real", split="train") if t.meta.ped_id == 5)
    world = trajectory_arrays(traj, normaliser, NATIVE_HW, "mean", "world", 1)
    ego = trajectory_arrays(traj, normaliser, NATIVE_HW, "mean", "ego", 1)
    np.testing.assert_array_equal(ego.p, world.p)
    for t in (0, 3, len(ego.frame) - 2):
        heading = heading_of(5, t)
        turn = np.array([[np.cos(heading), -np.sin(heading)], [np.sin(heading), np.cos(heading)]])
        np.testing.assert_allclose(turn @ ego.targets_mps[t], velocity_of(5, t + 1), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(world.targets_mps[t], velocity_of(5, t + 1), rtol=1e-6)
        offset = np.subtract(traj.meta.goal_m, [traj.meta.x_m[t], traj.meta.y_m[t]])
        np.testing.assert_allclose(turn @ (10.0 * ego.features[t, :2]), offset, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(ego.features[t, 2:], offset / np.linalg.norm(offset) @ turn, rtol=1e-5, atol=1e-6)
        change = np.linalg.norm(np.subtract(velocity_of(5, t + 1), velocity_of(5, t)))  # ||v_{t+1} - v_t||
        assert world.change_mps[t] == pytest.approx(change, rel=1e-5, abs=1e-6)
        assert ego.change_mps[t] == pytest.approx(change, rel=1e-5, abs=1e-6)  # the same in the heading frame


def test_schema_1_shards_give_the_same_windows(tiny_root: Path, tmp_path: Path) -> None:
    """Datasets written before sample schema 2 (``depth.png``) train exactly as their schema-2 twins."""
    old = downgrade_dataset(Path(shutil.copytree(tiny_root / "tiny-real", tmp_path / "tiny-real")))

    def windows(dataset: Path) -> list[tuple]:
        refs, _ = scan_datasets([dataset], source="real", scenes=None)
        spec = WindowSpec(frames=3, pad_start=False, input_hw=NATIVE_HW, pool="mean", coordinates="world",
                          target_steps=1)
        plan = plan_epoch(refs, spec, epoch=0, seed=0, stride=1, shuffle=False, world_size=1, workers=1,
                          batch_size=1, drop_last=False)
        stream = WindowStream(plan, 0, spec, PositionNormaliser.from_points(r.box_m for r in refs), 0, 0, 0,
                              drop_last=False)
        loader = make_loader(stream, workers=1, pin_memory=False, prefetch_batches=2)  # a real loader worker
        return [(b["frame"].tolist(), b["frames"][b["index"]].numpy(), b["velocity"].numpy()) for b in loader]

    expected, got = windows(tiny_root / "tiny-real"), windows(old)
    assert len(got) == len(expected) > 10
    for (frames_a, depth_a, vel_a), (frames_b, depth_b, vel_b) in zip(got, expected):
        assert frames_a == frames_b
        np.testing.assert_array_equal(depth_a, depth_b)
        np.testing.assert_array_equal(vel_a, vel_b)


def test_ego_pace_arrays_carry_the_trajectorys_own_pace() -> None:
    from factory.dataset.samples import decode_sample
    from tests.train.conftest import trajectory
    from train.windows import arrays_from_input_depth

    key, payloads = trajectory("real", "train", 3, 12, 0)
    traj = decode_sample({"__key__": key, **payloads})
    p = np.zeros((12, 6, 8), np.float32)
    paced = arrays_from_input_depth(traj.meta, p, PositionNormaliser(-10, 10, -10, 10), "ego_pace", 1)
    np.testing.assert_allclose(paced.features[:, 3], np.hypot(0.1, 0.05) * 10 / 2, rtol=1e-6)  # 1.118 m/s / 2
    speed = arrays_from_input_depth(traj.meta, p, PositionNormaliser(-10, 10, -10, 10), "ego_speed", 1)
    np.testing.assert_allclose(paced.features[:, :3], speed.features[:, :3])
    np.testing.assert_array_equal(paced.targets_mps, speed.targets_mps)  # the same heading-frame target
