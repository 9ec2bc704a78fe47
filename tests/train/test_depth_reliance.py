"""train.depth_reliance on tiny trained checkpoints: a blind policy measures blind, a seeing one does not."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from common.errors import ConfigError
from train.checkpoint import Checkpoint, read_checkpoint
from train.config import validate_train_config
from train.depth_reliance import depth_reliance, paint_person_ahead, with_person_approached, with_views_of
from train.model import scan_rows
from train.trainer import train

REPO_ROOT = Path(__file__).resolve().parents[2]
ONE_STAGE = ("stages.pretrain.enabled=false", "data.val_fraction=0.5")


def _trained(train_cfg, *overrides: str) -> Checkpoint:
    return read_checkpoint(train(train_cfg(*ONE_STAGE, *overrides)).policy_path)


def _blinded(ckpt: Checkpoint) -> Checkpoint:
    """The same checkpoint with the frame embedding's last layer zeroed: its output is 0 for every frame."""
    zeroed = {k: torch.zeros_like(v) if k.startswith("frame_encoder.mlp.0.") else v for k, v in ckpt.model.items()}
    return dataclasses.replace(ckpt, model=zeroed)


def test_a_blind_policy_measures_blind_and_a_seeing_one_does_not(train_cfg) -> None:
    ckpt = _trained(train_cfg)
    seeing = depth_reliance(ckpt)
    assert seeing.windows > 0 and seeing.windows % 4 == 0  # full batches of data.batch_size=4
    assert seeing.velocity_change_mps > 0 and seeing.lv_views_swapped != seeing.lv_as_seen
    assert seeing.frame_units == 16 and seeing.dead_frame_units < 16
    blind = depth_reliance(_blinded(ckpt))
    assert blind.velocity_change_mps == 0.0 and blind.dead_frame_units == blind.frame_units == 16
    assert blind.lv_views_swapped == blind.lv_as_seen == blind.lv_open_view
    assert seeing.person_ahead_change_mps > 0 and blind.person_ahead_change_mps == 0.0
    assert blind.person_ahead_speed_change_mps == 0.0
    assert blind.windows == seeing.windows and blind.left_out == seeing.left_out


def test_swapping_views_keeps_positions_goal_and_targets() -> None:
    own = {"frames": torch.zeros(3, 2, 2), "index": torch.tensor([[0], [1]]), "next_index": torch.tensor([1, 2]),
           "pos_goal": torch.ones(2, 1, 4), "velocity": torch.ones(2, 2), "min_p": torch.ones(2)}
    other = {**own, "frames": torch.ones(4, 2, 2), "index": torch.tensor([[3], [2]]), "next_index": torch.tensor([0, 1]),
             "pos_goal": torch.zeros(2, 1, 4), "velocity": torch.zeros(2, 2)}
    mixed = with_views_of(own, other)
    assert mixed["frames"] is other["frames"] and mixed["index"] is other["index"]
    assert mixed["pos_goal"] is own["pos_goal"] and mixed["velocity"] is own["velocity"]


def test_the_probe_person_covers_the_pixels_a_person_1_m_ahead_would() -> None:
    """Paper camera at 80x60 (tan 67.5 deg = 2.414 across 40 columns each side, 1.811 across 30 rows): a
    0.5 m wide, 1.75 m tall box 1 m ahead spans columns 36-43 (|tan| <= 0.25) and rows 28-56 (row
    centres at 1.74 m down to 0.01 m; row 27's is at 1.751 m); nearer surfaces stay, farther ones are replaced by p = 1/7."""
    camera = {"hfov_deg": 135.0, "eye_height_m": 1.6, "max_range_m": 7.0}
    frames = torch.ones(2, 60, 80)
    frames[1, 40, 40] = 0.05  # something nearer than the person stays
    painted = paint_person_ahead(frames, camera)
    changed = (painted[0] < 1).nonzero()
    assert changed[:, 0].unique().tolist() == list(range(28, 57))
    assert changed[:, 1].unique().tolist() == list(range(36, 44))
    assert len(changed) == 29 * 8 and torch.allclose(painted[0][painted[0] < 1], torch.tensor(1 / 7))
    assert float(painted[1, 40, 40]) == pytest.approx(0.05) and float(frames[0, 40, 40]) == 1.0  # input untouched
    # approached: two windows of T = 2 sharing frame 1; the person is 1.13 m away in step 0, 1 m in step 1
    batch = {"frames": torch.ones(3, 60, 80), "index": torch.tensor([[0, 1], [1, 2]]), "next_index": torch.tensor([2, 0])}
    seen = with_person_approached(batch, camera)
    assert seen["frames"].shape == (6, 60, 80) and seen["index"].tolist() == [[0, 1], [2, 3]]
    assert seen["next_index"].tolist() == [4, 5] and bool((seen["frames"][4:] == 1).all())  # targets kept
    assert [float(seen["frames"][i].min()) for i in range(4)] == pytest.approx([1.13 / 7, 1 / 7] * 2)


def test_no_validation_split_is_one_line(train_cfg) -> None:
    ckpt = read_checkpoint(train(train_cfg("stages.pretrain.enabled=false", "data.val_fraction=0")).policy_path)
    with pytest.raises(ConfigError, match="data.val_fraction"):
        depth_reliance(ckpt)


def test_leaky_frame_encoder_trains_and_the_command_line_reports_it(train_cfg, tmp_path: Path) -> None:
    ckpt = _trained(train_cfg, "model.frame_activation=leaky_relu")
    assert ckpt.model_spec.frame_activation == "leaky_relu"
    assert any(isinstance(m, torch.nn.LeakyReLU) for m in ckpt.build_model().frame_encoder.modules())
    path = tmp_path / "run" / "checkpoints" / "policy.pt"
    out = subprocess.run([sys.executable, "-m", "train.depth_reliance", str(path), "--json", str(tmp_path / "r.json")],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "views swapped" in out.stdout and "units never active" in out.stdout
    assert json.loads((tmp_path / "r.json").read_text())["frame_units"] == 16
    missing = subprocess.run([sys.executable, "-m", "train.depth_reliance", str(tmp_path / "nope.pt")],
                             cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1 and "nope.pt" in missing.stderr


def test_an_unknown_frame_activation_is_refused(train_cfg) -> None:
    with pytest.raises(ConfigError, match="model.frame_activation"):
        validate_train_config(train_cfg("model.frame_activation=tanh"))


def test_old_checkpoints_read_as_relu(train_cfg) -> None:
    ckpt = _trained(train_cfg)
    spec = ckpt.model_spec.to_dict()
    del spec["frame_activation"]
    assert type(ckpt.model_spec).from_dict(spec).frame_activation == "relu"


def test_a_layer_normalised_frame_embedding_trains_reloads_and_is_measured(train_cfg) -> None:
    ckpt = _trained(train_cfg, "experiment=egoKeyframeNorm")
    assert ckpt.model_spec.frame_norm == "layer"
    encoder = ckpt.build_model().frame_encoder
    assert isinstance(encoder.mlp[-1], torch.nn.LayerNorm) and not isinstance(encoder.mlp[-2], torch.nn.ReLU)
    frames = torch.rand(5, 1, ckpt.model_spec.in_height_px, ckpt.model_spec.in_width_px)
    with torch.no_grad():
        embedded = encoder(frames)
    torch.testing.assert_close(embedded.mean(dim=1), torch.zeros(5), atol=1e-2, rtol=0)  # zero mean per frame...
    assert (embedded > 0).any(dim=0).sum() > 0  # ...so some units fire; unlike a ReLU's, none is off for good
    report = depth_reliance(ckpt)
    assert report.frame_units == ckpt.model_spec.frame_mlp[-1]
    spec = ckpt.model_spec.to_dict()
    del spec["frame_norm"]
    assert type(ckpt.model_spec).from_dict(spec).frame_norm == "none"  # checkpoints from before it
    with pytest.raises(ConfigError, match="model.frame_norm"):
        validate_train_config(train_cfg("model.frame_norm=batch"))



def _velocity(ckpt: Checkpoint, frames: torch.Tensor, pos_goal: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return ckpt.build_model().eval()(frames, pos_goal)["velocity"]


def test_a_policy_trained_on_blank_views_cannot_see_and_reloads_blind(train_cfg, tmp_path: Path) -> None:
    blind = _trained(train_cfg, "experiment=egoPaceBlind")
    seeing = _trained(train_cfg, "experiment=egoPace", f"out_dir={tmp_path / 'seeing'}")
    spec = blind.model_spec
    assert spec.views == "blank" and spec.to_dict()["views"] == "blank" and seeing.model_spec.views == "depth"
    shape = (3, spec.frames, spec.in_height_px, spec.in_width_px)
    dark, lit, pos_goal = torch.zeros(shape), torch.rand(shape), torch.rand(3, spec.frames, 4)
    torch.testing.assert_close(_velocity(blind, lit, pos_goal), _velocity(blind, dark, pos_goal), rtol=0, atol=0)
    assert not torch.equal(_velocity(seeing, lit, pos_goal), _velocity(seeing, dark, pos_goal))
    assert depth_reliance(blind).velocity_change_mps == 0.0
    values = spec.to_dict()
    del values["views"]
    assert type(spec).from_dict(values).views == "depth"  # checkpoints from before it
    with pytest.raises(ConfigError, match="model.views"):
        validate_train_config(train_cfg("model.views=none"))


def test_a_scan_view_policy_sees_only_its_band_of_rows(train_cfg) -> None:
    """views=scan: no CNN; the velocity changes with the band rows' per-column minimum and nothing else."""
    ckpt = _trained(train_cfg, "model.views=scan")
    spec = ckpt.model_spec
    assert spec.views == "scan" and not any(k.startswith("frame_encoder.cnn") for k in ckpt.model)
    rows = scan_rows(spec.in_height_px, spec.scan_band)
    assert (rows.start, rows.stop) == (12, 14)  # 24 rows: the horizon row 12 and the one below it
    shape = (3, spec.frames, spec.in_height_px, spec.in_width_px)
    torch.manual_seed(0)
    frames, pos_goal = torch.rand(shape), torch.rand(3, spec.frames, 4)
    outside, inside = frames.clone(), frames.clone()
    outside[..., : rows.start, :] = torch.rand_like(outside[..., : rows.start, :])
    outside[..., rows.stop :, :] = 0.0
    inside[..., rows, :] = torch.rand_like(inside[..., rows, :])
    as_seen = _velocity(ckpt, frames, pos_goal)
    torch.testing.assert_close(_velocity(ckpt, outside, pos_goal), as_seen, rtol=0, atol=0)
    assert not torch.equal(_velocity(ckpt, inside, pos_goal), as_seen)
    report = depth_reliance(ckpt)
    assert report.frame_units == 16 and report.windows > 0
    values = spec.to_dict()
    del values["scan_band"]
    assert type(spec).from_dict(values).scan_band == (0.5, 0.5625)  # checkpoints from before it
    with pytest.raises(ConfigError, match="model.scan_band"):
        validate_train_config(train_cfg("model.scan_band=[0.6,0.5]"))
