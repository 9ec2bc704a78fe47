"""Typed schemas for the trainer's Hydra config (a misspelt key fails at compose time).

Groups ``model``, ``data`` and ``loss`` each have a dataclass here, registered in Hydra's
ConfigStore as ``<group>/schema`` and extended by the YAML options under ``conf/``. Every default
lives here, once (the YAML options only select their schema), except each stage's datasets, source,
epochs and learning rate, which only ``conf/train.yaml`` gives (``MISSING`` here; conf/README.md); presets
(``conf/preset/``) and ablations (``conf/experiment/``) are ``# @package _global_`` overlays checked
against :class:`TrainConfig`. :func:`validate_train_config` checks values and raises
:class:`~common.errors.ConfigError` naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Final, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from common.errors import ConfigError

FRAME_ACTIVATIONS: Final = ("relu", "leaky_relu")  # train.model.activation's names
FRAME_NORMS: Final = ("none", "layer")  # train.model.FrameEncoder
VIEWS: Final = ("depth", "blank", "scan")  # train.model.DeepSocNav: the frames, a constant, or a scan row of them
POS_GOAL_HISTORIES: Final = ("all", "last")  # train.model.ModelSpec.pos_goal_history
DEPTH_REDUCTIONS: Final = ("sum", "mean")  # LD over an image's pixels: eq. 3's squared norm, or its mean
POOL_MODES: Final = ("mean", "min")
COORDINATES: Final = ("world", "ego", "ego_speed", "ego_pace")  # train.inputs: the paper's world frame, or the heading frame  # how input frames are downscaled (block mean or block min)


@dataclass
class ModelConfig:
    """DeepSocNav sizes (paper: shared CNN + MLP per frame, shared MLP on position/goal, 2-layer LSTM).

    The input resolution and T come from ``data`` (``input_*_px``, ``frames``), not from here.
    """

    conv_channels: list[int] = field(default_factory=lambda: [16, 32, 64, 64])
    conv_kernels: list[int] = field(default_factory=lambda: [5, 3, 3, 3])
    conv_strides: list[int] = field(default_factory=lambda: [2, 2, 2, 2])
    pool_grid: list[int] = field(default_factory=lambda: [4, 5])  # [rows, cols] after adaptive avg pool
    frame_mlp: list[int] = field(default_factory=lambda: [256])  # per-frame embedding MLP widths
    pos_mlp: list[int] = field(default_factory=lambda: [64, 64])  # (x, y, Gx, Gy) embedding MLP widths
    lstm_hidden: int = 256
    lstm_layers: int = 2
    velocity_mlp: list[int] = field(default_factory=lambda: [128])  # head 1 hidden widths
    depth_head: bool = True  # head 2 (next-frame decoder); false = the noAux ablation
    decoder_channels: list[int] = field(default_factory=lambda: [64, 32, 16])  # one 2x upsampling each
    # The frame encoder's nonlinearity: relu (as built so far) | leaky_relu (slope 0.01 below zero, so a
    # unit that stops firing still gets gradient; train.depth_reliance counts the dead ones).
    frame_activation: str = "relu"
    # Which steps' position/goal features the LSTM gets: all (the paper) | last (earlier steps zeroed, so
    # the agent's past motion is in its views only: experiment=egoPosLast).
    pos_goal_history: str = "all"
    # The frame embedding's last step: none (the activation, as every layer) | layer (a LayerNorm instead of
    # the last activation: no unit of it can die; experiment=egoKeyframeNorm).
    frame_norm: str = "none"
    # What the frame encoder is fed: depth (the views) | blank (every frame replaced by zeros, in training and
    # closed loop alike: the control that measures what the views are worth; experiment=egoPaceBlind).
    views: str = "depth"
    # In training only, the probability that a window's position/goal features are all zeroed, so that its
    # velocity has to be read from the views (0 = never; closed loop never drops): experiment=egoPacePushedDrop.
    pos_goal_dropout: float = 0.0
    # views=scan only: the band of rows (fractions of the input height, [start, end)) whose per-column
    # minimum is the scan; the default sees no floor within 7 m for the paper's camera (train.model.ScanEncoder).
    scan_band: list[float] = field(default_factory=lambda: [0.5, 0.5625])


@dataclass
class DataConfig:
    """Windows of one pedestrian's frames, read from factory shards."""

    root: str = "outputs/datasets"  # dataset names in stages.*.datasets are relative to it
    frames: int = 10  # T, frames per window (paper: 10)
    input_width_px: Optional[int] = None  # None = the shards' native width
    input_height_px: Optional[int] = None
    pool: str = "mean"  # downscaling: mean | min over each block of native pixels
    pad_start: bool = True  # windows also end at t < T-1, padded with the first frame (as the policy does)
    coordinates: str = "world"  # world: the paper's (x, y, Gx, Gy) and world velocity | ego | ego_speed | ego_pace: train.inputs
    target_steps: int = 1  # the target: mean of the next k velocities (1 = the paper's v_{t+1})
    batch_size: int = 32
    workers: int = 2  # DataLoader worker processes per rank
    shuffle_pool: int = 64  # trajectories each worker holds while drawing random windows
    run_length: int = 8  # consecutive windows of one pedestrian drawn together (they share frames in a batch)
    train_stride: int = 1  # an epoch uses every k-th window end of each trajectory (random phase per epoch)
    val_stride: int = 1
    val_fraction: float = 0.1  # of train-split trajectories held out for validation (paper: 1/10)
    prefetch_batches: int = 4  # per worker
    frame_cache: bool = True  # keep decoded model-size depth on disk for later epochs/runs (train.frame_cache)
    # An epoch whose every trajectory is in the frame cache is read in the training process, without loader
    # workers: reading cached frames costs less than handing batches between processes (BENCHMARKS.md); the
    # batches are the same either way (train.data.WindowStream).
    in_process_when_cached: bool = True


@dataclass
class LossConfig:
    """``L = Lv + k LD`` with ``w(t) = c`` if ``min(p_t) < beta`` else 1 (paper eqs. 3-4)."""

    k: float = 0.1  # paper
    c: float = 2.0  # paper
    # beta = beta_m / d_max. The floor alone puts min(p_t) at <= 0.884 m (1.6 m eye height, 122 deg
    # vertical FOV), so beta must sit below that to mean "something close": 0.5 m is closer than the
    # floor's nearest visible point and marks 28% of Hotel frames (measured; see train/loss.py).
    beta_m: float = 0.5
    depth_reduction: str = "mean"  # over the image's pixels: sum (the paper's eq. 3) | mean (k independent of size)
    # Beyond the paper: windows also weighted 1 + ||v_{t+1} - v_t|| / keyframe_mps (m/s; None = off): the
    # windows where the walker changes course count more (train/loss.py). experiment=egoKeyframe.
    keyframe_mps: Optional[float] = None


@dataclass
class StageConfig:
    """One training stage (pre-training on synthetic, fine-tuning on real). ``datasets``, ``source``,
    ``epochs`` and ``lr`` are each stage's own: they live in conf/train.yaml (``MISSING`` here)."""

    datasets: list[str] = MISSING  # dataset dirs, absolute or relative to data.root
    source: Optional[str] = MISSING  # manifest filter: real | synthetic | None (any)
    epochs: int = MISSING
    lr: float = MISSING
    enabled: bool = True
    scenes: Optional[list[str]] = None  # manifest filter; None = every scene
    fraction: float = 1.0  # share of the (non-validation) trajectories used, chosen by key hash
    max_trajectories: Optional[int] = None  # budget: a fixed key-hash subset of the train split (None = all)


@dataclass
class StagesConfig:
    pretrain: StageConfig = field(default_factory=StageConfig)
    finetune: StageConfig = field(default_factory=StageConfig)


@dataclass
class OptimConfig:
    """Adam (paper) and its gradient clipping."""

    betas: list[float] = field(default_factory=lambda: [0.9, 0.999])
    weight_decay: float = 0.0
    grad_clip_norm: Optional[float] = 1.0  # None = no clipping


@dataclass
class TrainConfig:
    """Top-level ``python -m train.run`` config."""

    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    stages: StagesConfig = field(default_factory=StagesConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    seed: int = 0
    device: str = "auto"  # auto | cpu | cuda | cuda:N
    amp: str = "auto"  # auto (on for CUDA) | on | off
    threads: Optional[int] = None  # torch intra-op threads per process; None = usable cores / local ranks
    resume: Optional[str] = None  # None/auto: resume this run dir's run of the same config | a checkpoint path
    overwrite: bool = False  # replace the training run in the run dir (a different config is refused otherwise)
    stop_after_epochs: Optional[int] = None  # end this invocation after N epochs (time-sliced jobs; resume later)
    log_every: int = 20  # optimiser steps between TensorBoard step scalars
    progress: bool = True
    out_dir: Optional[str] = None  # None = Hydra's run / sweep job dir


def register_configs() -> None:
    """Register every schema in Hydra's ConfigStore (idempotent)."""
    store = ConfigStore.instance()
    store.store(name="train_schema", node=TrainConfig)
    for group, node in (("model", ModelConfig), ("data", DataConfig), ("loss", LossConfig)):
        store.store(group=group, name="schema", node=node)


def _check(ok: bool, key: str, problem: str) -> None:
    if not ok:
        raise ConfigError(key, problem)


def _validate_model(m: Any) -> None:
    n = len(m.conv_channels)
    _check(n >= 1, "model.conv_channels", "needs at least one layer")
    _check(len(m.conv_kernels) == n, "model.conv_kernels", f"needs {n} entries (one per conv_channels)")
    _check(len(m.conv_strides) == n, "model.conv_strides", f"needs {n} entries (one per conv_channels)")
    _check(len(m.pool_grid) == 2 and min(m.pool_grid) >= 1, "model.pool_grid", "must be [rows, cols] >= 1")
    _check(m.lstm_layers >= 1 and m.lstm_hidden >= 1, "model.lstm_layers", "LSTM sizes must be >= 1")
    _check(len(m.decoder_channels) >= 1, "model.decoder_channels", "needs at least one upsampling stage")
    _check(m.frame_activation in FRAME_ACTIVATIONS, "model.frame_activation",
           f"must be one of {'|'.join(FRAME_ACTIVATIONS)}, got {m.frame_activation!r}")
    _check(m.frame_norm in FRAME_NORMS, "model.frame_norm", f"must be one of {'|'.join(FRAME_NORMS)}, got "
                                                            f"{m.frame_norm!r}")
    _check(m.views in VIEWS, "model.views", f"must be one of {'|'.join(VIEWS)}, got {m.views!r}")
    _check(len(m.scan_band) == 2 and 0.0 <= m.scan_band[0] < m.scan_band[1] <= 1.0, "model.scan_band",
           f"must be [start, end) fractions of the height with 0 <= start < end <= 1, got {list(m.scan_band)}")
    _check(0.0 <= m.pos_goal_dropout < 1.0, "model.pos_goal_dropout",
           f"must be a probability in [0, 1), got {m.pos_goal_dropout}")
    _check(m.pos_goal_history in POS_GOAL_HISTORIES, "model.pos_goal_history",
           f"must be one of {'|'.join(POS_GOAL_HISTORIES)}, got {m.pos_goal_history!r}")


def _validate_data(d: Any) -> None:
    _check(d.frames >= 1, "data.frames", f"must be >= 1, got {d.frames}")
    _check(d.target_steps >= 1, "data.target_steps", f"must be >= 1, got {d.target_steps}")
    _check((d.input_width_px is None) == (d.input_height_px is None), "data.input_width_px",
           "set both input_width_px and input_height_px, or neither")
    if d.input_width_px is not None:
        _check(d.input_width_px >= 1 and d.input_height_px >= 1, "data.input_width_px", "must be >= 1")
    _check(d.pool in POOL_MODES, "data.pool", f"must be one of {POOL_MODES}, got {d.pool!r}")
    _check(d.coordinates in COORDINATES, "data.coordinates", f"must be one of {'|'.join(COORDINATES)}, got "
                                                             f"{d.coordinates!r}")
    _check(d.batch_size >= 1, "data.batch_size", f"must be >= 1, got {d.batch_size}")
    _check(d.workers >= 0, "data.workers", f"must be >= 0, got {d.workers}")
    _check(d.shuffle_pool >= 1, "data.shuffle_pool", f"must be >= 1, got {d.shuffle_pool}")
    _check(d.run_length >= 1, "data.run_length", f"must be >= 1, got {d.run_length}")
    _check(d.train_stride >= 1, "data.train_stride", f"must be >= 1, got {d.train_stride}")
    _check(d.val_stride >= 1, "data.val_stride", f"must be >= 1, got {d.val_stride}")
    _check(0 <= d.val_fraction < 1, "data.val_fraction", f"must be in [0, 1), got {d.val_fraction}")


def validate_train_config(cfg: Any) -> None:
    """Check a composed trainer config; raises ConfigError naming the first bad key."""
    _validate_model(cfg.model)
    _validate_data(cfg.data)
    _check(cfg.loss.k >= 0, "loss.k", f"must be >= 0, got {cfg.loss.k}")
    _check(cfg.loss.c > 0, "loss.c", f"must be > 0, got {cfg.loss.c}")
    _check(cfg.loss.beta_m > 0, "loss.beta_m", f"must be > 0, got {cfg.loss.beta_m}")
    _check(cfg.loss.keyframe_mps is None or float(cfg.loss.keyframe_mps) > 0, "loss.keyframe_mps",
           f"must be null (off) or > 0 m/s, got {cfg.loss.keyframe_mps!r}")
    _check(cfg.loss.depth_reduction in DEPTH_REDUCTIONS, "loss.depth_reduction",
           f"must be one of {'|'.join(DEPTH_REDUCTIONS)}, got {cfg.loss.depth_reduction!r}")
    for name in ("pretrain", "finetune"):
        stage = cfg.stages[name]
        _check(0 < stage.fraction <= 1, f"stages.{name}.fraction", f"must be in (0, 1], got {stage.fraction}")
        _check(stage.max_trajectories is None or stage.max_trajectories >= 1, f"stages.{name}.max_trajectories",
               f"must be >= 1 or null, got {stage.max_trajectories}")
        _check(stage.epochs >= 0, f"stages.{name}.epochs", f"must be >= 0, got {stage.epochs}")
        _check(stage.lr > 0, f"stages.{name}.lr", f"must be > 0, got {stage.lr}")
        _check(stage.source in (None, "real", "synthetic"), f"stages.{name}.source", "must be real|synthetic|null")
    _check(cfg.stages.pretrain.enabled or cfg.stages.finetune.enabled, "stages", "both stages are disabled")
    _check(cfg.amp in ("auto", "on", "off"), "amp", f"must be auto|on|off, got {cfg.amp!r}")
    _check(cfg.device == "auto" or cfg.device == "cpu" or cfg.device.startswith("cuda"), "device",
           f"must be auto|cpu|cuda[:N], got {cfg.device!r}")
    _check(cfg.threads is None or cfg.threads >= 1, "threads", f"must be >= 1, got {cfg.threads}")
    _check(cfg.stop_after_epochs is None or cfg.stop_after_epochs >= 1, "stop_after_epochs", "must be >= 1 or null")
    _check(cfg.log_every >= 1, "log_every", f"must be >= 1, got {cfg.log_every}")
