"""The network: shapes, the noAux and T1 ablations as composed from the real config, and learning."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from common.errors import ConfigError
from train.config import ModelConfig, validate_train_config
from train.data import WindowStream, make_loader, plan_epoch
from train.inputs import PositionNormaliser
from train.loss import deepsocnav_loss
from train.model import DeepSocNav, ModelSpec
from train.setup import index_run, model_spec, window_spec


@pytest.mark.parametrize("hw", [(60, 80), (24, 32), (13, 17)])
def test_outputs_have_the_input_resolution(hw: tuple[int, int]) -> None:
    model = DeepSocNav(ModelSpec.from_config(OmegaConf.structured(ModelConfig), frames=4, in_hw=hw))  # default sizes
    out = model(torch.rand(2, 4, *hw), torch.rand(2, 4, 4))
    assert out["velocity"].shape == (2, 2)
    assert out["next_depth"].shape == (2, *hw)
    assert 0 <= out["next_depth"].min() and out["next_depth"].max() <= 1


def test_no_aux_builds_no_depth_head(train_cfg) -> None:
    cfg = train_cfg("experiment=noAux")
    assert cfg.loss.k == 0.0
    spec = model_spec(cfg, index_run(cfg))
    model = DeepSocNav(spec)
    assert not spec.depth_head and model.depth_head is None
    assert not any(name.startswith("depth_head") for name, _ in model.named_parameters())
    with_head = DeepSocNav(model_spec(train_cfg(), index_run(train_cfg())))
    assert sum(p.numel() for p in with_head.parameters()) > sum(p.numel() for p in model.parameters())
    assert model(torch.rand(2, spec.frames, 24, 32), torch.rand(2, spec.frames, 4))["next_depth"] is None


def test_t1_windows_and_model_see_one_frame(train_cfg) -> None:
    cfg = train_cfg("experiment=T1")
    run = index_run(cfg)
    spec = model_spec(cfg, run)
    assert spec.frames == 1
    wspec = window_spec(cfg, run)
    data = run.stages["finetune"]
    plan = plan_epoch(data.train, wspec, epoch=0, seed=0, stride=1, shuffle=False, world_size=1, workers=0,
                      batch_size=4, drop_last=False)
    stream = WindowStream(plan, 0, wspec, PositionNormaliser.from_points(run.boxes), 0, 0, 0, drop_last=False)
    batch = next(iter(make_loader(stream, 0, False, 2)))
    assert batch["frames"][batch["index"]].shape == (4, 1, 24, 32) and batch["pos_goal"].shape == (4, 1, 4)
    assert (batch["frame"][:, 1] - batch["frame"][:, 0]).tolist() == [1, 1, 1, 1]  # input t, target t+1


def test_overfitting_a_tiny_batch_cuts_the_loss_tenfold(train_cfg) -> None:
    torch.manual_seed(0)
    cfg = train_cfg()
    run = index_run(cfg)
    model = DeepSocNav(model_spec(cfg, run))
    wspec = window_spec(cfg, run)
    plan = plan_epoch(run.stages["finetune"].train, wspec, epoch=0, seed=0, stride=1, shuffle=True, world_size=1,
                      workers=0, batch_size=8, drop_last=True)
    stream = WindowStream(plan, 0, wspec, PositionNormaliser.from_points(run.boxes), 4, 0, 0)
    batch = next(iter(make_loader(stream, 0, False, 2)))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(300):
        out = model(batch["frames"], batch["pos_goal"], batch["index"])
        loss = deepsocnav_loss(out["velocity"], batch["velocity"], out["next_depth"], batch["frames"][batch["next_index"]],
                               batch["min_p"], k=0.1, beta=0.07, c=2.0, depth_reduction="mean").total
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert np.mean(losses[-5:]) < np.mean(losses[:5]) / 10, (losses[:5], losses[-5:])


def _plain_forward(model: DeepSocNav, depth: torch.Tensor, pos_goal: torch.Tensor) -> dict[str, torch.Tensor]:
    """The network written out plainly, as the trainer computed it before its speed-ups: every window's T
    frames through the CNN + MLP (NCHW), and the decoder as nearest 2x upsampling followed by a 3x3 conv."""
    b, t, h, w = depth.shape
    encoder, decoder = model.frame_encoder, model.depth_head
    embedded = encoder.mlp(encoder.cnn(depth.reshape(b * t, 1, h, w)).flatten(1)).view(b, t, -1)
    out, _ = model.lstm(torch.cat([embedded, model.pos_encoder(pos_goal)], dim=-1))
    state = out[:, -1]
    grid = decoder.project(state).view(-1, decoder.first, *decoder.base)
    for i, conv in enumerate(decoder.stages):
        grid = conv(torch.nn.functional.interpolate(grid, scale_factor=2, mode="nearest"))
        grid = torch.relu(grid) if i < len(decoder.stages) - 1 else grid
    return {"velocity": model.velocity_head(state), "next_depth": torch.sigmoid(grid[:, 0, :h, :w])}


@pytest.mark.parametrize("depth_reduction", ["mean", "sum"])
def test_shared_frame_training_step_equals_the_plain_one(train_cfg, depth_reduction: str) -> None:
    """Loss and every gradient of the trainer's fast path (shared frames, channels_last, phase-conv decoder)
    equal the plain per-window computation on one real packed batch, up to float rounding."""
    torch.manual_seed(0)
    cfg = train_cfg("model.decoder_channels=[8,4,4]")
    run = index_run(cfg)
    model = DeepSocNav(model_spec(cfg, run))
    wspec = window_spec(cfg, run)
    plan = plan_epoch(run.stages["finetune"].train, wspec, epoch=0, seed=0, stride=1, shuffle=True, world_size=1,
                      workers=0, batch_size=12, drop_last=True)
    stream = WindowStream(plan, 0, wspec, PositionNormaliser.from_points(run.boxes), 4, 0, 0, run_length=4)
    batch = next(iter(make_loader(stream, 0, False, 2)))
    assert len(batch["frames"]) < batch["index"].numel()  # frames really are shared
    depth, next_depth = batch["frames"][batch["index"]], batch["frames"][batch["next_index"]]

    def loss_and_grads(out: dict[str, torch.Tensor]) -> tuple[torch.Tensor, list[torch.Tensor]]:
        model.zero_grad()
        terms = deepsocnav_loss(out["velocity"], batch["velocity"], out["next_depth"], next_depth, batch["min_p"],
                                k=0.1, beta=0.07, c=2.0, depth_reduction=depth_reduction)
        terms.total.backward()
        return terms.total.detach(), [p.grad.clone() for p in model.parameters()]

    fast_loss, fast_grads = loss_and_grads(model(batch["frames"], batch["pos_goal"], batch["index"]))
    plain_loss, plain_grads = loss_and_grads(_plain_forward(model, depth, batch["pos_goal"]))
    torch.testing.assert_close(fast_loss, plain_loss, rtol=1e-5, atol=1e-6)
    for (name, _), fast, plain in zip(model.named_parameters(), fast_grads, plain_grads):
        torch.testing.assert_close(fast, plain, rtol=1e-4, atol=1e-6, msg=name)
    per_window = model(depth, batch["pos_goal"])  # the policy's call: (B, T, H, W) frames, no index
    torch.testing.assert_close(per_window["velocity"], model(batch["frames"], batch["pos_goal"], batch["index"])["velocity"])


def test_checkpoints_of_the_first_decoder_layout_still_load() -> None:
    spec = ModelSpec(frames=2, in_height_px=12, in_width_px=16, conv_channels=(4,), conv_kernels=(3,), conv_strides=(2,),
                     pool_grid=(2, 2), frame_mlp=(8,), pos_mlp=(4,), lstm_hidden=8, lstm_layers=1, velocity_mlp=(4,),
                     depth_head=True, decoder_channels=(4, 2), frame_activation="relu", pos_goal_history="all")
    model = DeepSocNav(spec)
    old = {k.replace("depth_head.stages.1.", "depth_head.stages.4.").replace("depth_head.stages.0.",
                                                                            "depth_head.stages.1."): v
           for k, v in model.state_dict().items()}
    assert "depth_head.stages.4.weight" in old and "depth_head.stages.0.weight" not in old
    restored = DeepSocNav(spec)
    restored.load_state_dict(old)
    for a, b in zip(model.state_dict().values(), restored.state_dict().values()):
        assert torch.equal(a, b)


@pytest.mark.parametrize("history", ["all", "last"])
def test_pos_goal_history_last_hides_every_earlier_step(history: str) -> None:
    spec = ModelSpec(frames=4, in_height_px=12, in_width_px=16, conv_channels=(4,), conv_kernels=(3,), conv_strides=(2,),
                     pool_grid=(2, 2), frame_mlp=(8,), pos_mlp=(4,), lstm_hidden=8, lstm_layers=1, velocity_mlp=(4,),
                     depth_head=False, decoder_channels=(4,), frame_activation="relu", pos_goal_history=history)
    torch.manual_seed(0)
    model = DeepSocNav(spec).eval()
    frames, pos_goal = torch.rand(3, 4, 12, 16), torch.rand(3, 4, 4)
    earlier, last = pos_goal.clone(), pos_goal.clone()
    earlier[:, :-1] += 1.0
    last[:, -1] += 1.0
    with torch.no_grad():
        out = {name: model(frames, x)["velocity"] for name, x in (("same", pos_goal), ("earlier", earlier), ("last", last))}
    assert not torch.allclose(out["same"], out["last"])
    assert torch.equal(out["same"], out["earlier"]) == (history == "last")


def test_pos_goal_dropout_hides_position_and_goal_of_some_windows_in_training_only(train_cfg) -> None:
    """With p = 0.5 about half of a batch's windows lose every step's position/goal features while training
    (their velocity no longer depends on them), none in eval mode; bad p names model.pos_goal_dropout."""
    spec = ModelSpec(frames=3, in_height_px=12, in_width_px=16, conv_channels=(4,), conv_kernels=(3,), conv_strides=(2,),
                     pool_grid=(2, 2), frame_mlp=(8,), pos_mlp=(4,), lstm_hidden=8, lstm_layers=1, velocity_mlp=(4,),
                     depth_head=False, decoder_channels=(4,), frame_activation="relu", pos_goal_history="all",
                     pos_goal_dropout=0.5)
    torch.manual_seed(0)
    model = DeepSocNav(spec)
    frames, pos_goal = torch.rand(400, 3, 12, 16), torch.rand(400, 3, 4)
    zeros = torch.zeros_like(pos_goal)
    with torch.no_grad():
        torch.manual_seed(1)
        trained = model.train()(frames, pos_goal)["velocity"]
        torch.manual_seed(1)
        trained_again = model(frames, pos_goal + 1.0)["velocity"]
        blind_to_goal = model.eval()(frames, zeros)["velocity"]
        seen = model(frames, pos_goal)["velocity"]
    dropped = torch.isclose(trained, blind_to_goal, atol=1e-6).all(dim=1)
    assert 140 < int(dropped.sum()) < 260  # ~200 of 400 windows, the same ones on both draws
    torch.testing.assert_close(trained_again[dropped], blind_to_goal[dropped])
    assert not torch.isclose(trained_again[~dropped], trained[~dropped], atol=1e-6).all(dim=1).any()
    torch.testing.assert_close(seen[~dropped], trained[~dropped])  # eval mode drops nothing
    assert not torch.isclose(seen, blind_to_goal, atol=1e-6).all(dim=1).any()
    assert ModelSpec.from_dict({k: v for k, v in spec.to_dict().items() if k != "pos_goal_dropout"}).pos_goal_dropout == 0
    with pytest.raises(ConfigError, match="model.pos_goal_dropout"):
        validate_train_config(train_cfg("model.pos_goal_dropout=1.0"))


def test_the_paper_preset_composes_and_takes_an_optimiser_step_on_cpu() -> None:
    """preset=paper is the GPU path (320x240 native inputs, the deeper CNN and decoder, 15 + 10 epochs):
    its composed config builds the network and one real training step runs here, on a packed batch."""
    from tests.train.conftest import compose_train
    from train.loop import LossParams, batch_loss

    cfg = compose_train(["preset=paper"])
    assert cfg.data.input_width_px is None and cfg.stages.pretrain.epochs == 15 and cfg.stages.finetune.epochs == 10
    torch.manual_seed(0)
    model = DeepSocNav(ModelSpec.from_config(cfg.model, frames=cfg.data.frames, in_hw=(240, 320)))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.stages.pretrain.lr, fused=True)
    t, b = cfg.data.frames, 2
    index = torch.arange(b)[:, None] + torch.arange(t)[None]  # two overlapping windows of one pedestrian
    batch = {"frames": torch.rand(t + b, 240, 320), "index": index, "next_index": index[:, -1] + 1,
             "pos_goal": torch.rand(b, t, 4), "velocity": torch.randn(b, 2), "min_p": torch.rand(b)}
    params = LossParams(cfg.loss.k, cfg.loss.beta_m / 7.0, cfg.loss.c, cfg.loss.depth_reduction)
    terms = batch_loss(model, batch, params, torch.device("cpu"), amp=False)
    assert model(batch["frames"], batch["pos_goal"], batch["index"])["next_depth"].shape == (b, 240, 320)
    before = [p.detach().clone() for p in model.parameters()]
    opt.zero_grad()
    terms.total.backward()
    opt.step()
    assert torch.isfinite(terms.total) and any(not torch.equal(a, p) for a, p in zip(before, model.parameters()))
