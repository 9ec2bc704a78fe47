"""Checkpoints round-trip bit-exactly through ``torch.load(weights_only=True)``; the policy API uses them."""

from __future__ import annotations

import io
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from common.errors import InputFileError
from train.checkpoint import (
    Checkpoint,
    PolicyInputs,
    SeenDataset,
    load_policy_model,
    read_checkpoint,
    save_checkpoint,
)
from train.inputs import PositionNormaliser, depth_mm_to_p, downscale_depth
from train.model import DeepSocNav, ModelSpec
from train.policy import DeepSocNavPolicy, predict_velocity

SPEC = ModelSpec(frames=3, in_height_px=12, in_width_px=16, conv_channels=(4, 8), conv_kernels=(3, 3),
                 conv_strides=(2, 2), pool_grid=(2, 2), frame_mlp=(16,), pos_mlp=(8,), lstm_hidden=16, lstm_layers=2,
                 velocity_mlp=(16,), depth_head=True, decoder_channels=(8, 4), frame_activation="relu",
                 pos_goal_history="all")
NORMALISER = PositionNormaliser(-3.0, 5.0, -10.0, 4.0)


INPUTS = PolicyInputs(frames=3, input_height_px=12, input_width_px=16, native_height_px=24, native_width_px=32,
                      max_range_m=7.0, pool="mean", pad_start=True, coordinates="world")
SEEN = (SeenDataset(stage="finetune", location="/x", manifest_sha256="ab" * 32, split="train", split_seed=0,
                    test_fraction=0.1, scenes=("hotel",)),)


def _record(model: DeepSocNav, optimizer: torch.optim.Optimizer | None = None) -> Checkpoint:
    return Checkpoint(
        model_spec=SPEC, model=model.state_dict(), inputs=INPUTS, normaliser=NORMALISER,
        config={"loss": {"k": 0.1}, "stages": {"pretrain": {"datasets": ["a"]}}}, manifests={"/x": "ab" * 32},
        seen=SEEN, progress={"stage": "finetune", "epoch": 2, "best_val": None},
        optimizer=None if optimizer is None else optimizer.state_dict())


def _trained(seed: int = 0) -> tuple[DeepSocNav, torch.optim.Optimizer]:
    torch.manual_seed(seed)
    model = DeepSocNav(SPEC)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    for _ in range(2):
        out = model(torch.rand(2, 3, 12, 16), torch.rand(2, 3, 4))
        (out["velocity"].sum() + out["next_depth"].mean()).backward()
        opt.step()
    return model, opt


def test_round_trip_is_bit_exact_and_weights_only(tmp_path: Path) -> None:
    model, opt = _trained()
    path = tmp_path / "c.pt"
    save_checkpoint(path, _record(model, opt))
    raw = torch.load(path, weights_only=True)  # raises on anything but tensors and plain types
    ckpt = read_checkpoint(path)
    restored = ckpt.build_model()
    for (name, a), (name_b, b) in zip(model.state_dict().items(), restored.state_dict().items()):
        assert name == name_b and a.dtype == b.dtype and torch.equal(a, b), name
    x, pg = torch.rand(3, 3, 12, 16), torch.rand(3, 3, 4)
    model.eval()
    assert torch.equal(model(x, pg)["velocity"], restored.eval()(x, pg)["velocity"])
    opt2 = torch.optim.Adam(restored.parameters(), lr=1e-3)
    opt2.load_state_dict(raw["optimizer"])
    for s1, s2 in zip(opt.state.values(), opt2.state.values()):
        assert all(torch.equal(s1[k], s2[k]) for k in ("exp_avg", "exp_avg_sq", "step"))
    assert ckpt.normaliser == NORMALISER and ckpt.inputs == INPUTS and ckpt.seen == SEEN
    assert ckpt.progress == {"stage": "finetune", "epoch": 2, "best_val": None} and ckpt.model_spec == SPEC
    assert raw["data"]["hash"] == ckpt.data_hash and raw["format_version"] == 2


def test_version_1_files_load_with_unknown_seen_datasets(tmp_path: Path) -> None:
    """Checkpoints written before ``data.seen`` existed still load; what they trained on is unknown."""
    payload = _record(_trained()[0]).to_payload()
    payload["format_version"] = 1
    del payload["data"]["seen"]
    torch.save(payload, tmp_path / "v1.pt")
    ckpt = read_checkpoint(tmp_path / "v1.pt")
    assert ckpt.seen is None and ckpt.inputs == INPUTS
    payload["format_version"] = 3
    torch.save(payload, tmp_path / "v3.pt")
    with pytest.raises(InputFileError, match="format_version 3"):
        read_checkpoint(tmp_path / "v3.pt")


def test_foreign_or_torn_files_are_refused(tmp_path: Path) -> None:
    torn = tmp_path / "torn.pt"
    model, _ = _trained()
    save_checkpoint(torn, _record(model))
    torn.write_bytes(torn.read_bytes()[:1000])
    with pytest.raises(InputFileError, match="torn.pt"):
        read_checkpoint(torn)
    pickled = tmp_path / "code.pt"
    buffer = io.BytesIO()
    pickle.dump({"format": "socnav-deepsocnav-checkpoint", "x": np.arange(3)}, buffer, protocol=2)  # not weights-only
    pickled.write_bytes(buffer.getvalue())
    with pytest.raises(InputFileError):
        read_checkpoint(pickled)
    with pytest.raises(InputFileError, match="no such checkpoint"):
        read_checkpoint(tmp_path / "missing.pt")


def test_policy_pads_history_like_training_and_matches_the_model(tmp_path: Path) -> None:
    model, _ = _trained(1)
    path = tmp_path / "policy.pt"
    save_checkpoint(path, _record(model))
    loaded, normaliser, cfg = load_policy_model(path)
    assert not loaded.training and normaliser == NORMALISER and cfg["loss"]["k"] == 0.1
    inputs = read_checkpoint(path).inputs
    assert inputs.input_hw == (12, 16) and inputs.frames == 3 and inputs.max_range_m == 7.0

    policy = DeepSocNavPolicy.load(path)
    rng = np.random.default_rng(0)
    frames_mm = rng.integers(300, 7000, size=(4, 24, 32)).astype(np.uint16)
    xy = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.05], [0.3, 0.1]])
    goal = np.array([4.0, 1.0])
    p = [policy.prepare_depth(f) for f in frames_mm]
    np.testing.assert_allclose(p[0], downscale_depth(depth_mm_to_p(frames_mm[0], 7.0), (12, 16)))
    first = policy.step(p[0], xy[0], goal)
    # Step one == an explicit window of frame 0 repeated T times (training's pad_start).
    depth = torch.from_numpy(np.stack([p[0]] * 3))[None]
    feats = torch.from_numpy(NORMALISER.features(np.stack([xy[0]] * 3), goal))[None]
    with torch.no_grad():
        np.testing.assert_array_equal(first, loaded(depth, feats)["velocity"][0].numpy())
    for k in (1, 2, 3):
        v = policy.step(p[k], xy[k], goal)
    np.testing.assert_array_equal(v, predict_velocity(loaded, NORMALISER, np.stack(p[1:]), xy[1:], goal))
    assert v.shape == (2,) and v.dtype == np.float32
    policy.reset()
    np.testing.assert_array_equal(policy.step(p[0], xy[0], goal), first)
    with pytest.raises(ValueError, match="trained on"):
        policy.prepare_depth(frames_mm[0, :12])


def test_an_ego_policy_feeds_ego_features_and_answers_in_the_world_frame(tmp_path: Path) -> None:
    from dataclasses import replace

    from train.inputs import ego_features

    model, _ = _trained(2)
    path = tmp_path / "ego.pt"
    save_checkpoint(path, replace(_record(model), inputs=replace(INPUTS, coordinates="ego")))
    policy = DeepSocNavPolicy.load(path)
    assert policy.inputs.coordinates == "ego"
    frame = policy.prepare_depth(np.full((24, 32), 3000, np.uint16))
    with pytest.raises(ValueError, match="heading_rad"):
        policy.step(frame, np.zeros(2), np.array([4.0, 1.0]))
    xy, goal, heading = np.array([1.0, 2.0]), np.array([4.0, 1.0]), 0.7
    got = policy.step(frame, xy, goal, heading)
    features = torch.from_numpy(ego_features(np.stack([xy] * 3), np.full(3, heading), goal))[None]
    with torch.no_grad():
        ego_v = policy.model(torch.from_numpy(np.stack([frame] * 3))[None], features)["velocity"][0].numpy()
    turn = np.array([[np.cos(heading), -np.sin(heading)], [np.sin(heading), np.cos(heading)]])
    np.testing.assert_allclose(got, turn @ ego_v, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(got), np.linalg.norm(ego_v), rtol=1e-5)
    save_checkpoint(path, replace(_record(model), inputs=replace(INPUTS, coordinates="ego_speed")))
    speedy = DeepSocNavPolicy.load(path)
    with pytest.raises(ValueError, match="velocity_mps"):
        speedy.step(frame, xy, goal, heading)
    assert speedy.step(frame, xy, goal, heading, np.array([1.0, 0.5])).shape == (2,)
    save_checkpoint(path, replace(_record(model), inputs=replace(INPUTS, coordinates="ego_pace")))
    paced = DeepSocNavPolicy.load(path)
    with pytest.raises(ValueError, match="pace_mps"):
        paced.step(frame, xy, goal, heading)
    slow, fast = (DeepSocNavPolicy.load(path).step(frame, xy, goal, heading, pace_mps=pace) for pace in (0.5, 1.8))
    assert not np.allclose(slow, fast)  # the pace enters the network


def test_ego_features_are_the_goal_seen_from_the_agent() -> None:
    from train.inputs import ego_features

    ahead = ego_features(np.array([[0.0, 0.0]]), np.array([np.pi / 2]), np.array([0.0, 5.0]))  # facing +y, goal +y
    np.testing.assert_allclose(ahead[0], [0.5, 0.0, 1.0, 0.0], atol=1e-6)
    left = ego_features(np.array([[1.0, 1.0]]), np.array([0.0]), np.array([1.0, 3.0]))  # facing +x, goal on the left
    np.testing.assert_allclose(left[0], [0.0, 0.2, 0.0, 1.0], atol=1e-6)


def test_an_exported_policy_acts_exactly_like_its_checkpoint(tmp_path: Path) -> None:
    import subprocess
    import sys

    model, opt = _trained(3)
    save_checkpoint(tmp_path / "full.pt", _record(model, opt))
    done = subprocess.run([sys.executable, "-m", "train.export", str(tmp_path / "full.pt"), str(tmp_path / "small.pt")],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    small = read_checkpoint(tmp_path / "small.pt")
    assert not small.model_spec.depth_head and small.optimizer is None and small.seen == SEEN
    assert not any(k.startswith("depth_head.") for k in small.model)
    assert (tmp_path / "small.pt").stat().st_size < (tmp_path / "full.pt").stat().st_size
    full_policy, small_policy = DeepSocNavPolicy.load(tmp_path / "full.pt"), DeepSocNavPolicy.load(tmp_path / "small.pt")
    rng = np.random.default_rng(3)
    for k in range(4):
        frame = full_policy.prepare_depth(rng.integers(300, 7000, size=(24, 32)).astype(np.uint16))
        xy = np.array([0.1 * k, 0.0])
        np.testing.assert_array_equal(full_policy.step(frame, xy, np.array([4.0, 1.0])),
                                      small_policy.step(frame, xy, np.array([4.0, 1.0])))
    bad = subprocess.run([sys.executable, "-m", "train.export", str(tmp_path / "none.pt"), str(tmp_path / "x.pt")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "no such checkpoint" in bad.stderr and not (tmp_path / "x.pt").exists()
