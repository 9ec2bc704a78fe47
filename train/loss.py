"""The DeepSocNav loss (paper eqs. 3-4): ``L = Lv + k LD``, near-obstacle windows weighted ``c``.

``Lv = mean_b w_b ||v_{t+1} - v̂_{t+1}||²`` (m²/s²) and ``LD = mean_b w_b R_pixels (D_{t+1} - D̂_{t+1})²``
(``p`` units), with ``w_b = c`` if ``min(p_t) < beta`` else 1, where ``t`` is the window's last input
frame and ``min(p_t)`` is taken over the native-resolution frame (``min_depth_m / d_max``).

``R`` is ``loss.depth_reduction``: ``sum`` is the paper's eq. 3, the squared norm
``||D_{t+1} - D̂_{t+1}||²`` over the image at the trained resolution (so ``k LD`` grows with the pixel
count: 4,800 pixels at 80x60); ``mean`` divides it by the pixel count (``k`` then does not depend on the
input size, and the depth term is ~1% of ``L`` at k = 0.1). The paper writes a sum over the batch
too; the batch mean keeps the learning rate independent of the batch size.

Choice of beta: a level camera at 1.6 m eye height with a 122 deg vertical FOV always sees the floor
at 0.884 m or nearer (its bottom row), so ``min(p_t)`` never exceeds 0.884 / 7 = 0.126; beta must be
below that to single out frames where something is close. The default ``beta_m = 0.5`` m
(beta = 0.0714 at d_max = 7 m) weights 28% of the Hotel frames (min depth quantiles over
22,152 train frames: 10% 0.22 m, 25% 0.46 m, 50% 0.62 m).

Beyond the paper, ``loss.keyframe_mps`` (None = off, the paper) also weights each window by how much its
target departs from the agent's current velocity: ``w_b *= 1 + ||v_{t+1} - v_t|| / keyframe_mps``. On
10 Hz replays repeating ``v_t`` explains almost all of ``v_{t+1}``, so the windows where the walker
changes course, the ones the depth view is needed for, are a small share of a plain mean (the idea
of keyframe-focused imitation, Wen et al. 2021, with the action change itself as the cue). These
factors are divided by their batch mean, so the loss keeps ego's scale (and Adam and the gradient
clipping see the same magnitudes); only the windows' shares change. On Hotel's train split the
change has median 0.036 m/s and 90% quantile 0.14 m/s (8,458 steps of 150 trajectories), so at
``keyframe_mps = 0.02`` the 10% of windows that change most carry 30% of the weight.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch


@dataclass(frozen=True)
class LossTerms:
    """Attributes: total ``L``; ``velocity`` ``Lv``; ``depth`` ``LD`` (0 without head 2); all scalars."""

    total: torch.Tensor
    velocity: torch.Tensor
    depth: torch.Tensor


def close_weight(min_p: torch.Tensor, beta: float, c: float) -> torch.Tensor:
    """``w(t)``: ``c`` where ``min(p_t) < beta``, else 1.

    Args:
        min_p: (B,) smallest normalised depth of each window's last input frame.
        beta: threshold in ``p`` units (``beta_m / d_max``).
        c: weight of close windows (paper: 2).

    Returns:
        (B,) float32 weights.
    """
    one = torch.ones_like(min_p, dtype=torch.float32)
    return torch.where(min_p < beta, one * c, one)


def keyframe_weight(velocity_change: torch.Tensor, keyframe_mps: float) -> torch.Tensor:
    """``1 + ||v_{t+1} - v_t|| / keyframe_mps`` over its batch mean: (B,) float32 from the (B,) changes in
    m/s (module docstring)."""
    w = 1.0 + velocity_change.float() / keyframe_mps
    return w / w.mean()


def deepsocnav_loss(
    velocity_pred: torch.Tensor, velocity: torch.Tensor, depth_pred: Optional[torch.Tensor],
    next_depth: torch.Tensor, min_p: torch.Tensor, k: float, beta: float, c: float, depth_reduction: str,
    velocity_change: Optional[torch.Tensor] = None, keyframe_mps: Optional[float] = None,
) -> LossTerms:
    """The weighted loss of one batch (computed in float32 even under autocast).

    Args:
        velocity_pred, velocity: (B, 2) predicted and true ``v_{t+1}``, m/s.
        depth_pred: (B, H, W) predicted ``D_{t+1}`` or None (no head 2: ``LD = 0``).
        next_depth: (B, H, W) true ``D_{t+1}``.
        min_p: (B,) ``min(p_t)``.
        k, beta, c: loss weight of ``LD``, closeness threshold (``p`` units), close weight.
        depth_reduction: ``sum`` (eq. 3) or ``mean`` over each image's pixels.
        velocity_change: (B,) ``||v_{t+1} - v_t||``, m/s; used with ``keyframe_mps`` (None: unweighted).
    """
    w = close_weight(min_p, beta, c)
    if keyframe_mps is not None:
        if velocity_change is None:
            raise ValueError("keyframe_mps needs the windows' velocity_change")
        w = w * keyframe_weight(velocity_change, keyframe_mps)
    lv = (w * (velocity_pred.float() - velocity.float()).pow(2).sum(dim=1)).mean()
    if depth_pred is None:
        ld = torch.zeros((), device=lv.device)
    else:
        squared = (depth_pred.float() - next_depth.float()).pow(2)
        per_image = squared.sum(dim=(1, 2)) if depth_reduction == "sum" else squared.mean(dim=(1, 2))
        ld = (w * per_image).mean()
    return LossTerms(total=lv + k * ld, velocity=lv, depth=ld)
