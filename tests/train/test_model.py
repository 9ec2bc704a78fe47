"""The network: shapes, the noAux and T1 ablations as composed from the real config, and learning."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from train.data import WindowSpec, WindowStream, make_loader, plan_epoch
from train.inputs import PositionNormaliser
from train.loss import deepsocnav_loss
from train.model import DeepSocNav, ModelSpec
from train.setup import index_run, model_spec


@pytest.mark.parametrize("hw", [(60, 80), (24, 32), (13, 17)])
def test_outputs_have_the_input_resolution(hw: tuple[int, int]) -> None:
    model = DeepSocNav(ModelSpec(frames=4, in_height_px=hw[0], in_width_px=hw[1]))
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
    wspec = WindowSpec(cfg.data.frames, cfg.data.pad_start, run.input_hw, cfg.data.pool)
    data = run.stages["finetune"]
    plan = plan_epoch(data.train, wspec, epoch=0, seed=0, stride=1, shuffle=False, world_size=1, workers=0,
                      batch_size=4, drop_last=False)
    stream = WindowStream(plan, 0, wspec, PositionNormaliser.from_points(run.boxes), 0, 0, 0)
    batch = next(iter(make_loader(stream, 4, 0, False, False, 2)))
    assert batch["depth"].shape == (4, 1, 24, 32) and batch["pos_goal"].shape == (4, 1, 4)
    assert (batch["frame"][:, 1] - batch["frame"][:, 0]).tolist() == [1, 1, 1, 1]  # input t, target t+1


def test_overfitting_a_tiny_batch_cuts_the_loss_tenfold(train_cfg) -> None:
    torch.manual_seed(0)
    cfg = train_cfg()
    run = index_run(cfg)
    model = DeepSocNav(model_spec(cfg, run))
    wspec = WindowSpec(cfg.data.frames, cfg.data.pad_start, run.input_hw, cfg.data.pool)
    plan = plan_epoch(run.stages["finetune"].train, wspec, epoch=0, seed=0, stride=1, shuffle=True, world_size=1,
                      workers=0, batch_size=8, drop_last=True)
    stream = WindowStream(plan, 0, wspec, PositionNormaliser.from_points(run.boxes), 4, 0, 0)
    batch = next(iter(make_loader(stream, 8, 0, True, False, 2)))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(300):
        out = model(batch["depth"], batch["pos_goal"])
        loss = deepsocnav_loss(out["velocity"], batch["velocity"], out["next_depth"], batch["next_depth"],
                               batch["min_p"], k=0.1, beta=0.07, c=2.0).total
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert np.mean(losses[-5:]) < np.mean(losses[:5]) / 10, (losses[:5], losses[-5:])
