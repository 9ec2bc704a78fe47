"""One training epoch and one validation pass (device placement, autocast, clipping, progress)."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Final, Optional

import torch
from torch import nn
from tqdm import tqdm

from train.loss import LossTerms, deepsocnav_loss

BATCH_KEYS: Final = ("frames", "index", "next_index", "pos_goal", "velocity", "min_p")  # what a step uses
KEYFRAME_KEY: Final = "velocity_change"  # used too with loss.keyframe_mps


@dataclass(frozen=True)
class LossParams:
    """``k``, ``beta`` (p units), ``c``, the depth term's pixel reduction and the keyframe scale (m/s, None =
    off) of :func:`train.loss.deepsocnav_loss`."""

    k: float
    beta: float
    c: float
    depth_reduction: str
    keyframe_mps: Optional[float] = None


@dataclass
class Totals:
    """Sums over windows (for means across batches and ranks)."""

    loss: float = 0.0
    lv: float = 0.0
    ld: float = 0.0
    windows: int = 0

    def add(self, terms: LossTerms, n: int) -> None:
        self.loss += float(terms.total.detach()) * n
        self.lv += float(terms.velocity.detach()) * n
        self.ld += float(terms.depth.detach()) * n
        self.windows += n

    def as_list(self) -> list[float]:
        return [self.loss, self.lv, self.ld, float(self.windows)]

    @classmethod
    def from_list(cls, values: list[float]) -> Totals:
        return cls(values[0], values[1], values[2], int(values[3]))

    def means(self) -> tuple[float, float, float]:
        n = self.windows or 1
        return (self.loss / n, self.lv / n, self.ld / n) if self.windows else (float("nan"),) * 3


def autocast_context(device: torch.device, enabled: bool) -> contextlib.AbstractContextManager:
    """float16 autocast on CUDA, bfloat16 on CPU, or nothing."""
    if not enabled:
        return contextlib.nullcontext()
    dtype = torch.float16 if device.type == "cuda" else torch.bfloat16
    return torch.autocast(device_type=device.type, dtype=dtype)


def forward_with_loss(model: nn.Module, batch: dict[str, torch.Tensor], params: LossParams, device: torch.device,
                      amp: bool) -> tuple[dict[str, Optional[torch.Tensor]], LossTerms]:
    """Forward one packed batch (:func:`train.windows.pack_batch`): the model's outputs and the loss terms."""
    b = {k: batch[k].to(device, non_blocking=True) for k in BATCH_KEYS}
    change = batch[KEYFRAME_KEY].to(device, non_blocking=True) if params.keyframe_mps is not None else None
    with autocast_context(device, amp):
        out = model(b["frames"], b["pos_goal"], b["index"])
    return out, deepsocnav_loss(out["velocity"], b["velocity"], out["next_depth"], b["frames"][b["next_index"]],
                                b["min_p"], params.k, params.beta, params.c, params.depth_reduction,
                                change, params.keyframe_mps)


def batch_loss(model: nn.Module, batch: dict[str, torch.Tensor], params: LossParams, device: torch.device,
               amp: bool) -> LossTerms:
    """The loss terms of one packed batch (:func:`forward_with_loss`)."""
    return forward_with_loss(model, batch, params, device, amp)[1]


def train_epoch(
    model: nn.Module, batches: Iterable[dict[str, torch.Tensor]], steps: int, optimizer: torch.optim.Optimizer,
    scaler: Optional[torch.amp.GradScaler], params: LossParams, device: torch.device, amp: bool,
    grad_clip_norm: Optional[float], desc: str, progress: bool, on_step: Callable[[int, LossTerms], None],
) -> tuple[Totals, float]:
    """Run exactly ``steps`` optimiser steps (every DDP rank runs the same number).

    Returns:
        (this rank's loss sums, seconds spent).
    """
    model.train()
    totals = Totals()
    start = time.perf_counter()
    bar = tqdm(total=steps, desc=desc, disable=not progress, leave=False, dynamic_ncols=True)
    it = iter(batches)
    for step in range(steps):
        batch = next(it)
        optimizer.zero_grad(set_to_none=True)
        terms = batch_loss(model, batch, params, device, amp)
        if scaler is not None:
            scaler.scale(terms.total).backward()
            scaler.unscale_(optimizer)
        else:
            terms.total.backward()
        if grad_clip_norm is not None:
            nn.utils.clip_grad_norm_(model.parameters(), grad_clip_norm, foreach=True)
        if scaler is not None:
            scaler.step(optimizer)
            scaler.update()
        else:
            optimizer.step()
        totals.add(terms, batch["velocity"].shape[0])
        on_step(step, terms)
        bar.update(1)
        bar.set_postfix(loss=f"{float(terms.total.detach()):.4f}", refresh=False)
    bar.close()
    del it  # shuts the loader's workers down (the epoch may stop before they run dry)
    return totals, time.perf_counter() - start


@torch.no_grad()
def validate(model: nn.Module, batches: Iterable[dict[str, torch.Tensor]], params: LossParams,
             device: torch.device, amp: bool) -> Totals:
    """Loss sums over every window of this rank's validation share."""
    model.eval()
    totals = Totals()
    for batch in batches:
        totals.add(batch_loss(model, batch, params, device, amp), batch["velocity"].shape[0])
    return totals
