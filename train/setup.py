"""Everything a run needs before its first step: stage data, camera, normaliser, model spec, resume state."""

from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Optional

from omegaconf import DictConfig

from common.errors import ConfigError
from train.checkpoint import LAST_NAME, POLICY_NAME, PRETRAIN_NAME, Checkpoint, SeenDataset, read_checkpoint
from train.data import WindowSpec
from train.index import TRAIN_SPLIT, StageData, native_camera, stage_data
from train.inputs import PositionNormaliser, downscale_factors
from train.loop import LossParams
from train.model import ModelSpec
from train.run_dir import CHECKPOINT_DIR, RunDirState

log = logging.getLogger(__name__)
STAGES: Final = ("pretrain", "finetune")  # run in this order


@dataclass(frozen=True)
class RunData:
    """The indexed data of a run.

    Attributes:
        stages: {stage name: its data} for stages that will run (enabled, with trajectories).
        skipped: {stage name: why it does not run}.
        native_hw: (height, width) of the shards' frames; max_range_m: their d_max.
        input_hw: model input size.
        manifests: {dataset dir: manifest sha256} of every configured dataset (the resume check).
        seen: the datasets (train split) of the stages that run, per stage (what a checkpoint records).
        boxes: (x_min, x_max, y_min, y_max) metres of every configured train-split trajectory
            (the coordinate normaliser's extent).
    """

    stages: dict[str, StageData]
    skipped: dict[str, str]
    native_hw: tuple[int, int]
    max_range_m: float
    input_hw: tuple[int, int]
    manifests: dict[str, str]
    boxes: tuple[tuple[float, float, float, float], ...]

    @property
    def seen(self) -> tuple[SeenDataset, ...]:
        return tuple(SeenDataset(stage=name, location=d.location, manifest_sha256=d.manifest_sha256, split=TRAIN_SPLIT,
                                 split_seed=d.split_seed, test_fraction=d.test_fraction, scenes=d.scenes)
                     for name, data in self.stages.items() for d in data.datasets)


def _skip_reason(name: str, stage: Any, data: StageData) -> Optional[str]:
    if not stage.enabled:
        return f"disabled (stages.{name}.enabled=false)"
    if not stage.datasets:
        return f"no datasets configured (stages.{name}.datasets is empty)"
    if not data.train:
        where = ", ".join(stage.datasets)
        reason = f"no {stage.source or ''} train-split trajectories found in {where}".replace("  ", " ")
        if data.missing:
            reason += f" (not found: {', '.join(data.missing)}; set data.root or stages.{name}.datasets)"
        return reason
    if stage.epochs == 0:
        return f"stages.{name}.epochs=0"
    return None


def index_run(cfg: DictConfig) -> RunData:
    """Index every configured dataset; decide which stages run.

    The coordinate bounds cover every configured dataset's train split, even of a stage that
    does not run, so ablations share one normalisation.

    Raises:
        ConfigError: fine-tuning is configured (enabled, datasets, epochs) but finds no data, or
            nothing would run.
    """
    stages, skipped, manifests, boxes, refs = {}, {}, {}, [], []
    for name in STAGES:
        stage = cfg.stages[name]
        data = stage_data(name, stage, cfg.data)
        manifests.update(data.manifests)
        boxes += [r.box_m for r in data.everything]
        reason = _skip_reason(name, stage, data)
        if reason is None:
            stages[name] = data
            refs += [*data.train, *data.val]
        else:
            skipped[name] = reason
    finetune = cfg.stages.finetune
    if "finetune" in skipped and finetune.enabled and finetune.epochs > 0 and finetune.datasets:
        raise ConfigError("stages.finetune.datasets", f"fine-tuning cannot run: {skipped['finetune']}")
    if not stages:
        raise ConfigError("stages", "no stage has data to train on")
    height, width, max_range_m = native_camera(refs)
    if cfg.data.input_height_px is None:
        input_hw = (height, width)
    else:
        input_hw = (int(cfg.data.input_height_px), int(cfg.data.input_width_px))
        downscale_factors((height, width), input_hw)
    return RunData(stages, skipped, (height, width), max_range_m, input_hw, manifests, tuple(boxes))


def model_spec(cfg: DictConfig, run: RunData) -> ModelSpec:
    return ModelSpec.from_config(cfg.model, int(cfg.data.frames), run.input_hw)


def window_spec(cfg: DictConfig, run: RunData) -> WindowSpec:
    """How this run's trajectories become windows (``data.*``)."""
    d = cfg.data
    return WindowSpec(int(d.frames), bool(d.pad_start), run.input_hw, str(d.pool), str(d.coordinates),
                      int(d.target_steps))


def loss_params(cfg: DictConfig, run: RunData) -> LossParams:
    """The loss settings (``loss.*``), beta in ``p`` units of this run's d_max."""
    keyframe = cfg.loss.keyframe_mps
    return LossParams(float(cfg.loss.k), float(cfg.loss.beta_m) / run.max_range_m, float(cfg.loss.c),
                      str(cfg.loss.depth_reduction), None if keyframe is None else float(keyframe))


def normaliser_for(run: RunData, resumed: Optional[Checkpoint]) -> PositionNormaliser:
    """The resumed checkpoint's normaliser, else min/max over the run's coordinate bounds."""
    if resumed is not None:
        return resumed.normaliser
    return PositionNormaliser.from_points(run.boxes)


def find_resume(cfg: DictConfig, out_dir: Path, state: RunDirState) -> Optional[Path]:
    """The checkpoint to start from: this run dir's ``last.pt`` when it holds a resumable run of this
    config (whatever ``resume`` says: null and ``auto`` mean the same); in a fresh run dir, the
    checkpoint ``resume=PATH`` names (a file, a run dir or its checkpoints dir), else none.

    Raises:
        ConfigError: ``resume=PATH`` for a run dir that already holds its own resumable run, or no
            checkpoint at PATH.
    """
    explicit = cfg.resume not in (None, "auto")
    if state is RunDirState.RESUME:
        if explicit:
            raise ConfigError("resume", f"{out_dir} already holds a resumable run; drop resume={cfg.resume} to "
                                        "continue it, or use another out_dir")
        return out_dir / CHECKPOINT_DIR / LAST_NAME
    if not explicit:
        return None
    path = Path(cfg.resume).expanduser().resolve()
    if path.is_dir():
        path = path / CHECKPOINT_DIR / LAST_NAME if (path / CHECKPOINT_DIR).is_dir() else path / LAST_NAME
    if not path.is_file():
        raise ConfigError("resume", f"no checkpoint at {path}")
    return path


def load_resume(
    path: Optional[Path], out_dir: Path, spec: ModelSpec, data_hash: str, copy_files: bool
) -> Optional[Checkpoint]:
    """Read the resume checkpoint; check it fits this run; bring its best files into this run dir.

    A checkpoint made from other data (manifest hashes) is resumed with a warning.

    Raises:
        ConfigError: the checkpoint was made for a different network.
    """
    if path is None:
        return None
    ckpt = read_checkpoint(path)
    if ckpt.model_spec != spec:
        raise ConfigError("resume", f"{path} holds a different network ({ckpt.model_spec.to_dict()} vs "
                                    f"{spec.to_dict()})")
    if ckpt.data_hash != data_hash:
        log.warning("resume: %s was trained on other data (manifests %s); continuing on the configured data",
                    path, sorted(ckpt.manifests))
    ckpt_dir = out_dir / CHECKPOINT_DIR
    if copy_files and path.parent.resolve() != ckpt_dir.resolve():
        ckpt_dir.mkdir(parents=True, exist_ok=True)
        for name in (PRETRAIN_NAME, POLICY_NAME):
            if (path.parent / name).is_file():
                shutil.copy2(path.parent / name, ckpt_dir / name)
    log.info("resuming from %s (%s, %d epoch(s) done)", path, ckpt.progress["stage"], ckpt.progress["epoch"])
    return ckpt
