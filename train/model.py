"""DeepSocNav (paper Sec. "DeepSocNav", Fig. 2): per-frame CNN+MLP, position/goal MLP, 2-layer LSTM, two heads.

For each of the last T steps the depth frame goes through a shared CNN followed by an MLP, and
``(x, y, Gx, Gy)`` through a shared MLP; the two embeddings are concatenated per step and fed to
an LSTM. Its last hidden state (top layer, last step) feeds head 1, an MLP predicting
``v_{t+1} = (vx, vy)`` in m/s, and head 2, a decoder predicting the next depth frame
``D_{t+1}`` (normalised ``p``) at the input resolution. Every size is configurable
(:class:`ModelSpec`); ``depth_head=False`` builds no decoder at all (the noAux ablation).

Speed without changing the function (measured in BENCHMARKS.md, checked against the plain
formulation in tests/train/test_model.py):

- overlapping windows of one trajectory share frames, so the training batch carries each distinct
  frame once (``frames`` (U, H, W) + ``index`` (B, T)) and the CNN + MLP runs once per frame, not
  once per (window, step);
- convolutions run in ``channels_last`` (oneDNN's fast layout on CPU);
- the first, single-channel stride-2 convolution runs as a stride-1 convolution over the 2x2
  space-to-depth rearranged frame (:func:`space_to_depth_conv`), 3-4x faster on a CPU;
- each decoder stage "nearest 2x upsampling + 3x3 conv" is computed as one 2x2 conv with four
  output phases on the low-resolution grid, interleaved afterwards (:func:`upsample_conv`): the same
  weights and the same result, 2.25x fewer multiply-adds and no upsampled intermediate.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Final, Optional

import torch
import torch.nn.functional as F
from torch import nn

POS_GOAL_FEATURES = 4  # (x, y, Gx, Gy), normalised (train.inputs.PositionNormaliser)


@dataclass(frozen=True)
class ModelSpec:
    """Everything needed to rebuild the network (stored in checkpoints as a plain dict); no defaults:
    a run's sizes come from the ``model`` config (``train.config.ModelConfig``), via :meth:`from_config`.

    Attributes:
        frames: T, history length the model is trained with.
        in_height_px, in_width_px: depth input size (after downscaling).
        conv_channels, conv_kernels, conv_strides: the per-frame CNN, one entry per conv layer.
        pool_grid: (rows, cols) of the adaptive average pool after the CNN.
        frame_mlp, pos_mlp, velocity_mlp: hidden widths of the MLPs (last = embedding width for
            the first two).
        lstm_hidden, lstm_layers: the recurrent core.
        depth_head: build head 2.
        decoder_channels: channels of head 2 at each of its 2x upsampling stages.
        frame_activation: the frame encoder's (CNN + MLP) nonlinearity, ``relu`` | ``leaky_relu``.
        frame_norm: the frame embedding's last step: ``none`` (the activation, as every layer) | ``layer``
            (no activation after the last linear layer, then ``LayerNorm``: zero mean and unit variance per
            frame, so no unit can stop firing for good and a view's constant part cannot swamp the LSTM).
        pos_goal_history: ``all`` steps' position/goal features enter the LSTM (the paper), or only the
            ``last`` step's (earlier steps zeroed): past motion can then be read from the views alone.
        views: what the frame encoder is fed: ``depth`` | ``blank`` (zeros in place of every frame, so the
            network has the same parameters and compute but cannot see: the control for what the views add) |
            ``scan`` (no CNN: each frame reduced to a laser-scan-like row, :class:`ScanEncoder`, then the MLP).
        scan_band: with ``views=scan``, the rows (fractions of the height, start and end) whose per-column
            minimum is the scan.
        pos_goal_dropout: in training only, the probability that a window's position/goal features are all
            replaced by zeros (every step of it), so the velocity of those windows must come from the views;
            0 = never (eval mode never drops).
    """

    frames: int
    in_height_px: int
    in_width_px: int
    conv_channels: tuple[int, ...]
    conv_kernels: tuple[int, ...]
    conv_strides: tuple[int, ...]
    pool_grid: tuple[int, int]
    frame_mlp: tuple[int, ...]
    pos_mlp: tuple[int, ...]
    lstm_hidden: int
    lstm_layers: int
    velocity_mlp: tuple[int, ...]
    depth_head: bool
    decoder_channels: tuple[int, ...]
    frame_activation: str
    pos_goal_history: str
    frame_norm: str = "none"
    views: str = "depth"
    pos_goal_dropout: float = 0.0
    scan_band: tuple[float, float] = (0.5, 0.5625)

    @classmethod
    def from_config(cls, model_cfg: Any, frames: int, in_hw: tuple[int, int]) -> ModelSpec:
        """From the ``model`` config node plus T and the input size."""
        tup = lambda key: tuple(int(v) for v in model_cfg[key])  # noqa: E731
        return cls(
            frames=frames, in_height_px=in_hw[0], in_width_px=in_hw[1],
            conv_channels=tup("conv_channels"), conv_kernels=tup("conv_kernels"),
            conv_strides=tup("conv_strides"), pool_grid=tup("pool_grid"), frame_mlp=tup("frame_mlp"),
            pos_mlp=tup("pos_mlp"), lstm_hidden=int(model_cfg.lstm_hidden),
            lstm_layers=int(model_cfg.lstm_layers), velocity_mlp=tup("velocity_mlp"),
            depth_head=bool(model_cfg.depth_head), decoder_channels=tup("decoder_channels"),
            frame_activation=str(model_cfg.frame_activation), pos_goal_history=str(model_cfg.pos_goal_history),
            frame_norm=str(model_cfg.frame_norm), views=str(model_cfg.views),
            pos_goal_dropout=float(model_cfg.pos_goal_dropout),
            scan_band=(float(model_cfg.scan_band[0]), float(model_cfg.scan_band[1])),
        )

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ModelSpec:
        values = {"frame_activation": "relu", "pos_goal_history": "all", "frame_norm": "none",
                  "views": "depth", "pos_goal_dropout": 0.0, **values}  # checkpoints from before them
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


LEAKY_SLOPE: Final = 0.01  # leaky_relu's slope below zero


def activation(name: str = "relu") -> nn.Module:
    """``relu`` or ``leaky_relu`` (slope :data:`LEAKY_SLOPE` below zero: a unit never stops getting gradient)."""
    if name == "relu":
        return nn.ReLU(inplace=True)
    if name == "leaky_relu":
        return nn.LeakyReLU(LEAKY_SLOPE, inplace=True)
    raise ValueError(f"activation {name!r} is not relu|leaky_relu")


def mlp(in_dim: int, widths: tuple[int, ...], last_activation: bool = True, kind: str = "relu") -> nn.Sequential:
    """Linear layers of the given widths with activations ``kind`` between (and after the last if asked)."""
    layers: list[nn.Module] = []
    for i, width in enumerate(widths):
        layers.append(nn.Linear(in_dim, width))
        if last_activation or i < len(widths) - 1:
            layers.append(activation(kind))
        in_dim = width
    return nn.Sequential(*layers)


def space_to_depth_conv(x: torch.Tensor, conv: nn.Conv2d) -> torch.Tensor:
    """``conv(x)`` for a stride-2 conv with an odd kernel and padding ``k // 2``, computed as a stride-1
    conv on the 2x2 space-to-depth input (``pixel_unshuffle``): the same sums, in a shape oneDNN runs
    well when ``x`` has a single channel.

    Kernel row ``r = dy + p`` (``dy`` in ``[-p, p]``) reads input row ``2i + dy = 2(i + m) + a``, i.e.
    row ``i + m`` of phase ``a`` of the rearranged input; taps that fall outside the kernel are zero.

    Args:
        x: (N, C, H, W) with H and W even.
        conv: stride 2, odd kernel ``k``, padding ``k // 2``.

    Returns:
        (N, C_out, H/2, W/2), equal to ``conv(x)`` up to float rounding.
    """
    c_out, c_in, k, _ = conv.weight.shape
    pad = k // 2
    m_lo, m_hi = -((pad + 1) // 2), (k - 1 - pad) // 2  # floor(-p/2), floor((k-1-p)/2)
    taps = m_hi - m_lo + 1
    shift = 2 * m_lo + pad  # 0, or -1 when the first phase-0 row lies before the kernel
    weight = F.pad(conv.weight, (-shift, 2 * taps - k + shift) * 2)  # (C_out, C_in, 2 taps, 2 taps)
    weight = weight.view(c_out, c_in, taps, 2, taps, 2).permute(0, 1, 3, 5, 2, 4).reshape(c_out, 4 * c_in, taps, taps)
    rearranged = F.pixel_unshuffle(x, 2).contiguous(memory_format=torch.channels_last)
    return F.conv2d(F.pad(rearranged, (-m_lo, m_hi, -m_lo, m_hi)), weight, conv.bias)


def _space_to_depth_applies(conv: nn.Module, x: torch.Tensor) -> bool:
    return (isinstance(conv, nn.Conv2d) and conv.in_channels == 1 and conv.stride == (2, 2)
            and conv.kernel_size[0] == conv.kernel_size[1] and conv.kernel_size[0] % 2 == 1
            and conv.padding == (conv.kernel_size[0] // 2,) * 2 and x.shape[-2] % 2 == 0 and x.shape[-1] % 2 == 0)


def frame_embedding(in_dim: int, spec: ModelSpec) -> nn.Sequential:
    """The frame MLP (``spec.frame_mlp`` widths, ``spec.frame_activation``), ending as ``spec.frame_norm`` says:
    its activation, or (``layer``) a LayerNorm in its place."""
    normed = spec.frame_norm == "layer"
    layers = mlp(in_dim, spec.frame_mlp, last_activation=not normed, kind=spec.frame_activation)
    if normed:
        layers.append(nn.LayerNorm(spec.frame_mlp[-1]))
    return layers


class FrameEncoder(nn.Module):
    """Shared CNN + MLP: (N, 1, H, W) normalised depth -> (N, frame_mlp[-1]) embedding."""

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = 1
        for out, kernel, stride in zip(spec.conv_channels, spec.conv_kernels, spec.conv_strides):
            layers += [nn.Conv2d(channels, out, kernel, stride=stride, padding=kernel // 2),
                       activation(spec.frame_activation)]
            channels = out
        layers.append(nn.AdaptiveAvgPool2d(spec.pool_grid))
        self.cnn = nn.Sequential(*layers)
        self.mlp = frame_embedding(channels * spec.pool_grid[0] * spec.pool_grid[1], spec)

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        first, rest = self.cnn[0], self.cnn[1:]
        x = frames.contiguous(memory_format=torch.channels_last)
        x = space_to_depth_conv(x, first) if _space_to_depth_applies(first, x) else first(x)
        return self.mlp(rest(x).flatten(1))


def scan_rows(height_px: int, band: tuple[float, float]) -> slice:
    """The rows ``[floor(start H), ceil(end H))`` of a ``height_px``-row frame (at least one row)."""
    start = min(int(math.floor(band[0] * height_px)), height_px - 1)
    return slice(start, max(start + 1, min(height_px, int(math.ceil(band[1] * height_px)))))


class ScanEncoder(nn.Module):
    """Each frame as a depth "laser scan", then the frame MLP: (N, 1, H, W) normalised depth -> (N, frame_mlp[-1]).

    The scan is ``1 - min`` over the rows of ``spec.scan_band`` per column, (N, W): 0 where nothing is within
    ``d_max``, 1 at the camera. The default band, from the horizon (the middle row of a level camera) to
    6.25% of the height below it, is the widest whose rays do not reach the floor within 7 m for the
    paper's camera (1.6 m eye height, 122 deg vertical FOV: its lowest ray drops 0.23 m per metre, so
    meets the floor at ~7 m), and it crosses anything standing within range: at 1 m between 1.37 and
    1.6 m above the ground, at 7 m from the ground up to eye height. So each column says how near the
    nearest person or obstacle is in its direction, with no convolution to learn (or to die) between the
    view and that fact.
    """

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__()
        self.rows = scan_rows(spec.in_height_px, spec.scan_band)
        self.mlp = frame_embedding(spec.in_width_px, spec)

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        scan = 1.0 - frames[:, 0, self.rows].amin(dim=1)
        return self.mlp(scan)


def phase_kernels(weight: torch.Tensor) -> torch.Tensor:
    """A 3x3 kernel applied after nearest 2x upsampling, as four 2x2 kernels on the source grid.

    Output pixel ``(2i + a, 2j + b)`` of "upsample, then 3x3 conv (padding 1)" reads source rows
    ``(i-1, i)`` with weights ``(w0, w1 + w2)`` when ``a = 0`` and rows ``(i, i+1)`` with
    ``(w0 + w1, w2)`` when ``a = 1``; columns likewise with ``b``.

    Args:
        weight: (C_out, C_in, 3, 3).

    Returns:
        (4 C_out, C_in, 2, 2): phases (a, b) = (0, 0), (0, 1), (1, 0), (1, 1), C_out channels each.
    """
    w0, w1, w2 = weight[:, :, 0], weight[:, :, 1], weight[:, :, 2]
    rows = (torch.stack([w0, w1 + w2], dim=2), torch.stack([w0 + w1, w2], dim=2))  # (C_out, C_in, 2, 3)
    phases = [torch.stack(cols, dim=3) for r in rows
              for cols in ((r[..., 0], r[..., 1] + r[..., 2]), (r[..., 0] + r[..., 1], r[..., 2]))]
    return torch.cat(phases, dim=0)


def upsample_conv(x: torch.Tensor, conv: nn.Conv2d) -> torch.Tensor:
    """``conv(nearest_upsample_2x(x))`` for a 3x3, padding-1 ``conv``, without the upsampled tensor.

    Args:
        x: (N, C_in, H, W).
        conv: 3x3 convolution, stride 1, padding 1.

    Returns:
        (N, C_out, 2H, 2W), equal to the upsample-then-convolve result up to float rounding.
    """
    n, _, h, w = x.shape
    c_out = conv.out_channels
    bias = None if conv.bias is None else conv.bias.repeat(4)
    y = F.conv2d(x, phase_kernels(conv.weight), bias, padding=1).view(n, 2, 2, c_out, h + 1, w + 1)
    # Phase (a, b) of output (i, j) sits at y[:, a, b, :, i + a, j + b]; interleave to (N, C, H, 2, W, 2).
    rows = [torch.stack([y[:, a, b, :, a:a + h, b:b + w] for b in (0, 1)], dim=-1) for a in (0, 1)]
    return torch.stack(rows, dim=3).reshape(n, c_out, 2 * h, 2 * w)


class DepthDecoder(nn.Module):
    """Head 2: LSTM state (B, hidden) -> next depth frame (B, H, W), ``p`` in [0, 1].

    A linear layer makes a (C0, ceil(H/2^n), ceil(W/2^n)) grid; n stages of 2x nearest upsampling +
    3x3 conv follow (ReLU between stages; computed by :func:`upsample_conv`); the result is cropped
    to (H, W).
    """

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__()
        scale = 2 ** len(spec.decoder_channels)
        self.out_hw = (spec.in_height_px, spec.in_width_px)
        self.base = (math.ceil(spec.in_height_px / scale), math.ceil(spec.in_width_px / scale))
        first = spec.decoder_channels[0]
        cells = first * self.base[0] * self.base[1]
        self.project = nn.Sequential(nn.Linear(spec.lstm_hidden, cells), nn.ReLU(inplace=True))
        outs = (*spec.decoder_channels[1:], 1)
        self.stages = nn.ModuleList(nn.Conv2d(c_in, c_out, 3, padding=1) for c_in, c_out in
                                    zip(spec.decoder_channels, outs))
        self.first = first

    def _load_from_state_dict(self, state_dict: dict[str, Any], prefix: str, *args: Any) -> None:
        """Also read checkpoints of the first layout (``nn.Sequential`` of Upsample, Conv, ReLU: the
        conv of stage ``i`` was ``stages.{3 i + 1}``)."""
        for i in range(len(self.stages)):
            for name in ("weight", "bias"):
                old, new = f"{prefix}stages.{3 * i + 1}.{name}", f"{prefix}stages.{i}.{name}"
                if old in state_dict and new not in state_dict:
                    state_dict[new] = state_dict.pop(old)
        super()._load_from_state_dict(state_dict, prefix, *args)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        x = self.project(state).view(-1, self.first, *self.base).contiguous(memory_format=torch.channels_last)
        for i, conv in enumerate(self.stages):
            x = upsample_conv(x, conv)
            if i < len(self.stages) - 1:
                x = torch.relu(x)
        return torch.sigmoid(x[:, 0, : self.out_hw[0], : self.out_hw[1]])


class DeepSocNav(nn.Module):
    """The policy network.

    Args:
        spec: sizes (see :class:`ModelSpec`).
    """

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__()
        self.spec = spec
        self.frame_encoder = ScanEncoder(spec) if spec.views == "scan" else FrameEncoder(spec)
        self.pos_encoder = mlp(POS_GOAL_FEATURES, spec.pos_mlp)
        self.lstm = nn.LSTM(spec.frame_mlp[-1] + spec.pos_mlp[-1], spec.lstm_hidden, spec.lstm_layers, batch_first=True)
        self.velocity_head = mlp(spec.lstm_hidden, (*spec.velocity_mlp, 2), last_activation=False)
        self.depth_head: Optional[DepthDecoder] = DepthDecoder(spec) if spec.depth_head else None

    def forward(
        self, frames: torch.Tensor, pos_goal: torch.Tensor, index: Optional[torch.Tensor] = None
    ) -> dict[str, Optional[torch.Tensor]]:
        """Predict the next velocity (and depth frame) of each window.

        Args:
            frames: (B, T', H, W) normalised depth ``p`` of each window, oldest first (T' may differ
                from T); or, with ``index``, (U, H, W) distinct frames shared by the windows.
            pos_goal: (B, T', 4) normalised (x, y, Gx, Gy) per step (with ``pos_goal_history=last`` all but the
                last step are replaced by zeros; in training, with ``pos_goal_dropout`` p, each window's are
                zeroed with probability p, drawn from torch's global generator). With ``views=blank``
                ``frames`` are replaced by zeros.
            index: None, or (B, T') int64: step ``s`` of window ``b`` is ``frames[index[b, s]]``.

        Returns:
            ``velocity``: (B, 2) m/s, world frame; ``next_depth``: (B, H, W) ``p`` or None (no head 2).
        """
        b, t = pos_goal.shape[:2]
        h, w = frames.shape[-2:]
        if self.spec.pos_goal_history == "last" and t > 1:
            pos_goal = torch.cat([torch.zeros_like(pos_goal[:, :-1]), pos_goal[:, -1:]], dim=1)
        if self.training and self.spec.pos_goal_dropout > 0:
            kept = torch.rand(b, 1, 1, device=pos_goal.device) >= self.spec.pos_goal_dropout
            pos_goal = pos_goal * kept.to(pos_goal.dtype)
        if self.spec.views == "blank":
            frames = torch.zeros_like(frames)
        embedded = self.frame_encoder(frames.reshape(-1, 1, h, w))
        per_step = embedded.view(b, t, -1) if index is None else embedded[index]
        steps = torch.cat([per_step, self.pos_encoder(pos_goal)], dim=-1)
        out, _ = self.lstm(steps)
        state = out[:, -1]
        return {
            "velocity": self.velocity_head(state),
            "next_depth": self.depth_head(state) if self.depth_head is not None else None,
        }


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
