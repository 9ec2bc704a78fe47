"""``train(cfg)`` end to end on the hand-built datasets: outputs, stages, skips, errors, exact resume."""

from __future__ import annotations

import csv
import json
import logging
import shutil
from pathlib import Path

import pytest
import torch

from common.errors import ConfigError
from train.checkpoint import read_checkpoint
from train.config import validate_train_config
from train.index import scan_datasets
from train.inputs import PositionNormaliser
from train.trainer import train


def _rows(run: Path) -> list[dict[str, str]]:
    with open(run / "metrics.csv") as handle:
        return list(csv.DictReader(handle))


def test_both_stages_write_every_output(train_cfg, tiny_root: Path, tmp_path: Path) -> None:
    report = train(train_cfg("stages.pretrain.epochs=2"))
    run = tmp_path / "run"
    assert report.finished and report.policy_path == run / "checkpoints" / "policy.pt"
    assert {p.name for p in (run / "checkpoints").iterdir()} == {"last.pt", "pretrain.pt", "policy.pt"}
    assert (run / "config.yaml").read_text().count("tiny-synthetic") == 1
    assert any((run / "tb").iterdir())
    assert [(r["stage"], r["epoch"]) for r in _rows(run)] == [("pretrain", "0"), ("pretrain", "1"), ("finetune", "0")]
    assert all(float(r["train_loss"]) > 0 and int(r["train_windows"]) > 0 for r in _rows(run))
    ckpt = read_checkpoint(report.policy_path)
    torch.load(report.policy_path, weights_only=True)
    refs = [r for d in ("tiny-real", "tiny-synthetic") for r in scan_datasets([tiny_root / d], None, None)[0]]
    assert ckpt.normaliser == PositionNormaliser.from_points(r.box_m for r in refs)
    assert set(ckpt.manifests) == {str(tiny_root / "tiny-real"), str(tiny_root / "tiny-synthetic")}
    assert ckpt.config["stages"]["finetune"]["datasets"] == ["tiny-real"]
    assert ckpt.progress["stage"] == "finetune" and ckpt.optimizer is None
    # It records what it trained on: the train split of each dataset of each stage that ran.
    assert {(s.stage, Path(s.location).name, s.split, s.split_seed) for s in ckpt.seen} == {
        ("pretrain", "tiny-synthetic", "train", 0), ("finetune", "tiny-real", "train", 0)}
    assert {s.manifest_sha256 for s in ckpt.seen} == set(ckpt.manifests.values())
    results = json.loads((run / "results.json").read_text())
    assert results["stages"]["pretrain"]["status"] == results["stages"]["finetune"]["status"] == "done"


def _same(a: dict, b: dict, atol: float = 0.0) -> bool:
    return all(torch.allclose(a[k], b[k], rtol=0, atol=atol) for k in a)


def test_fine_tuning_starts_from_the_pretrained_weights(train_cfg, tmp_path: Path) -> None:
    ckpts = tmp_path / "run" / "checkpoints"
    train(train_cfg("stages.finetune.lr=1e-12"))  # fine-tuning barely moves the weights
    pre, policy = read_checkpoint(ckpts / "pretrain.pt").model, read_checkpoint(ckpts / "policy.pt").model
    assert _same(pre, policy, atol=1e-8) and not _same(pre, policy)
    fresh = train_cfg("stages.finetune.lr=1e-12", "experiment=noPreTrain", f"out_dir={tmp_path / 'fresh'}")
    train(fresh)
    assert not _same(pre, read_checkpoint(tmp_path / "fresh" / "checkpoints" / "policy.pt").model, atol=1e-3)


def test_pretraining_only_makes_the_policy_the_pretrained_model(train_cfg, tmp_path: Path) -> None:
    report = train(train_cfg("stages.finetune.epochs=0"))
    assert report.stages["finetune"]["status"] == "skipped: stages.finetune.epochs=0"
    ckpts = tmp_path / "run" / "checkpoints"
    assert _same(read_checkpoint(ckpts / "pretrain.pt").model, read_checkpoint(ckpts / "policy.pt").model)


def test_missing_synthetic_data_skips_pretraining_loudly(train_cfg, caplog) -> None:
    with caplog.at_level(logging.WARNING):
        report = train(train_cfg("stages.pretrain.datasets=[nowhere-synthetic]"))
    assert "PRE-TRAINING SKIPPED" in caplog.text and "nowhere-synthetic" in caplog.text
    assert report.stages["pretrain"]["status"].startswith("skipped: no synthetic")
    assert report.stages["finetune"]["status"] == "done"


def test_no_pretrain_experiment_skips_it_by_config(train_cfg) -> None:
    report = train(train_cfg("experiment=noPreTrain"))
    assert report.stages["pretrain"]["status"].startswith("skipped: disabled")


def test_missing_real_data_is_a_config_error(train_cfg) -> None:
    with pytest.raises(ConfigError, match="stages.finetune.datasets"):
        train(train_cfg("stages.finetune.datasets=[nowhere-real]"))


def test_bad_input_size_names_the_key(train_cfg) -> None:
    with pytest.raises(ConfigError, match="data.input_width_px"):
        train(train_cfg("data.input_width_px=10", "data.input_height_px=7"))


def test_interrupted_and_resumed_equals_uninterrupted(train_cfg, tmp_path: Path) -> None:
    stages = ["stages.pretrain.epochs=2", "stages.finetune.epochs=2"]
    straight = train(train_cfg(*stages, f"out_dir={tmp_path / 'straight'}"))
    first = train(train_cfg(*stages, "stop_after_epochs=1"))
    assert not first.finished and not (tmp_path / "run" / "checkpoints" / "policy.pt").exists()
    train(train_cfg(*stages, "stop_after_epochs=2", "resume=auto"))  # ends exactly at the stage boundary
    train(train_cfg(*stages, "resume=auto"))
    a = read_checkpoint(straight.policy_path).model
    b = read_checkpoint(tmp_path / "run" / "checkpoints" / "policy.pt").model
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert [r["train_loss"] for r in _rows(tmp_path / "run")] == [r["train_loss"] for r in _rows(tmp_path / "straight")]


def test_the_same_trajectory_twice_is_a_config_error(train_cfg, tiny_root: Path, tmp_path: Path) -> None:
    shutil.copytree(tiny_root / "tiny-real", tmp_path / "copy")
    with pytest.raises(ConfigError, match=r"stages.finetune.datasets.*tiny_real_000001 is in two datasets"):
        train(train_cfg(f"stages.finetune.datasets=[tiny-real,{tmp_path / 'copy'}]"))


def test_ego_experiment_trains_and_records_its_coordinates(train_cfg) -> None:
    report = train(train_cfg("experiment=ego", "stages.pretrain.enabled=false"))
    ckpt = read_checkpoint(report.policy_path)
    assert ckpt.inputs.coordinates == "ego" and ckpt.config["data"]["coordinates"] == "ego"
    with pytest.raises(ConfigError, match="data.coordinates"):
        train(train_cfg("data.coordinates=polar"))


def test_the_paper_loss_sums_the_depth_error_over_the_image(train_cfg, tmp_path: Path) -> None:
    """loss.depth_reduction=sum (eq. 3's squared norm) makes LD the pixel mean times the pixel count (32x24)."""
    mean = train(train_cfg("stages.pretrain.enabled=false", f"out_dir={tmp_path / 'mean'}"))
    total = train(train_cfg("stages.pretrain.enabled=false", "loss.depth_reduction=sum", f"out_dir={tmp_path / 'sum'}"))
    first = [_rows(r.out_dir)[0] for r in (mean, total)]
    ratio = float(first[1]["val_ld"]) / float(first[0]["val_ld"])
    assert 0.5 * 32 * 24 < ratio < 2 * 32 * 24  # same data, same seed: LD differs by ~ the pixel count
    steps = list(csv.DictReader(open(total.out_dir / "steps.csv")))
    assert steps and {"lv", "ld", "k_ld", "windows_seen"} <= set(steps[0])
    assert float(steps[0]["k_ld"]) == pytest.approx(0.1 * float(steps[0]["ld"]))


def test_the_second_variant_trains_with_speed_inputs_and_targets_ahead(train_cfg) -> None:
    report = train(train_cfg("experiment=egoSpeedAhead", "stages.pretrain.enabled=false"))
    ckpt = read_checkpoint(report.policy_path)
    assert ckpt.inputs.coordinates == "ego_speed" and ckpt.config["data"]["target_steps"] == 5


def test_the_pace_variant_trains_on_each_trajectorys_own_pace(train_cfg) -> None:
    report = train(train_cfg("experiment=egoPace", "stages.pretrain.enabled=false"))
    ckpt = read_checkpoint(report.policy_path)
    assert ckpt.inputs.coordinates == "ego_pace" and ckpt.config["loss"]["keyframe_mps"] == 0.02


def test_the_third_variant_trains_reactive_in_the_heading_frame(train_cfg) -> None:
    report = train(train_cfg("experiment=egoT1", "stages.pretrain.enabled=false"))
    ckpt = read_checkpoint(report.policy_path)
    assert ckpt.inputs.coordinates == "ego" and ckpt.model_spec.frames == 1


def test_the_fourth_variant_sees_its_goal_at_the_last_step_only(train_cfg) -> None:
    report = train(train_cfg("experiment=egoPosLast", "stages.pretrain.enabled=false"))
    ckpt = read_checkpoint(report.policy_path)
    assert ckpt.inputs.coordinates == "ego" and ckpt.model_spec.pos_goal_history == "last"
    assert ckpt.model_spec.frames == 10


def test_an_unknown_pos_goal_history_is_refused(train_cfg) -> None:
    with pytest.raises(ConfigError, match="model.pos_goal_history"):
        validate_train_config(train_cfg("model.pos_goal_history=first"))


def test_the_keyframe_variant_trains_and_weights_its_batches(train_cfg) -> None:
    """experiment=egoKeyframe trains end to end, and its loss settings weight a batch by its windows'
    course changes (the tiny fixture's changes are all equal, so the weights are checked on a batch
    whose changes differ)."""
    from train.loop import LossParams, batch_loss
    from train.model import DeepSocNav

    report = train(train_cfg("experiment=egoKeyframe", "stages.pretrain.enabled=false"))
    ckpt = read_checkpoint(report.policy_path)
    assert ckpt.inputs.coordinates == "ego" and ckpt.config["loss"]["keyframe_mps"] == 0.02
    torch.manual_seed(0)
    model = DeepSocNav(ckpt.model_spec)
    h, w = ckpt.model_spec.in_height_px, ckpt.model_spec.in_width_px
    t, b = ckpt.model_spec.frames, 3
    index = torch.arange(b)[:, None] + torch.arange(t)[None]
    batch = {"frames": torch.rand(t + b, h, w), "index": index, "next_index": index[:, -1] + 1,
             "pos_goal": torch.rand(b, t, 4), "velocity": torch.randn(b, 2), "min_p": torch.ones(b),
             "velocity_change": torch.tensor([0.0, 0.0, 0.5])}
    with torch.no_grad():
        plain, keyed = (batch_loss(model, batch, LossParams(0.1, 0.07, 2.0, "mean", kf), torch.device("cpu"), amp=False)
                        for kf in (None, 0.02))
    assert keyed.velocity.item() != pytest.approx(plain.velocity.item(), rel=1e-3)


def test_a_non_positive_keyframe_scale_is_refused(train_cfg) -> None:
    with pytest.raises(ConfigError, match="loss.keyframe_mps"):
        validate_train_config(train_cfg("loss.keyframe_mps=0"))
