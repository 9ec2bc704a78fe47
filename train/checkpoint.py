"""Checkpoints: plain dicts of tensors and plain Python values, loadable with ``weights_only=True``.

Layout (``torch.save`` of a dict)::

    format: "socnav-deepsocnav-checkpoint", format_version: 1
    model_spec: ModelSpec as a dict            (rebuilds the network without Hydra)
    model: state_dict (tensors)
    inputs: {native_height_px, native_width_px, max_range_m, pool, frames, pad_start}
    normaliser: {x_min_m, x_max_m, y_min_m, y_max_m}
    config: the resolved training config (nested dicts / lists / scalars)
    data: {manifests: {dataset dir: manifest sha256}, hash: sha256 over them}
    progress: {stage, epoch (epochs completed in it), stage_done, completed_stages, global_step,
               best_val, best_epoch}
    optimizer: Adam state_dict or None;  scaler: GradScaler state_dict or None
    torch_rng: CPU RNG state (uint8 tensor);  code_version: git commit of the trainer

Writes are atomic (temporary file + rename), so a killed run never leaves a torn checkpoint.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Optional

import torch

from common.errors import InputFileError
from train.inputs import PositionNormaliser
from train.model import DeepSocNav, ModelSpec

FORMAT: Final = "socnav-deepsocnav-checkpoint"
FORMAT_VERSION: Final = 1
LAST_NAME: Final = "last.pt"  # latest state of any stage (resume)
PRETRAIN_NAME: Final = "pretrain.pt"  # best pre-trained weights (by validation loss)
POLICY_NAME: Final = "policy.pt"  # best weights of the last stage run: what the evaluator loads


@dataclass(frozen=True)
class PolicyInputs:
    """How to feed a checkpoint's model.

    Attributes:
        frames: T the model was trained with.
        input_height_px, input_width_px: depth input size (downscaled).
        native_height_px, native_width_px: camera size of the training data.
        max_range_m: d_max of the training data (``p = d / d_max``).
        pool: downscaling (``mean`` | ``min``), see :func:`train.inputs.downscale_depth`.
        pad_start: early-history windows were padded with the first frame during training.
    """

    frames: int
    input_height_px: int
    input_width_px: int
    native_height_px: int
    native_width_px: int
    max_range_m: float
    pool: str
    pad_start: bool

    @property
    def input_hw(self) -> tuple[int, int]:
        return self.input_height_px, self.input_width_px


def data_hash(manifests: dict[str, str]) -> str:
    """One sha256 over the sorted manifest hashes (independent of where the datasets live)."""
    return hashlib.sha256("\n".join(sorted(manifests.values())).encode()).hexdigest()


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """Atomically ``torch.save`` a checkpoint dict (see module docstring)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"format": FORMAT, "format_version": FORMAT_VERSION, **payload}, tmp)
    os.replace(tmp, path)


def read_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Load a checkpoint with ``weights_only=True`` (no code runs on load).

    Raises:
        InputFileError: missing, unreadable or not a DeepSocNav checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "no such checkpoint")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises many types for torn / foreign files
        raise InputFileError(path, f"cannot load checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise InputFileError(path, f"not a {FORMAT} file")
    if ckpt.get("format_version") != FORMAT_VERSION:
        raise InputFileError(path, f"checkpoint format_version {ckpt.get('format_version')} != {FORMAT_VERSION}")
    return ckpt


def build_model(ckpt: dict[str, Any]) -> DeepSocNav:
    """The network of a checkpoint, with its weights loaded (on the checkpoint's tensors' device)."""
    model = DeepSocNav(ModelSpec.from_dict(ckpt["model_spec"]))
    model.load_state_dict(ckpt["model"])
    return model


def policy_inputs(ckpt: dict[str, Any]) -> PolicyInputs:
    spec = ckpt["model_spec"]
    inputs = ckpt["inputs"]
    return PolicyInputs(
        frames=int(spec["frames"]), input_height_px=int(spec["in_height_px"]), input_width_px=int(spec["in_width_px"]),
        native_height_px=int(inputs["native_height_px"]), native_width_px=int(inputs["native_width_px"]),
        max_range_m=float(inputs["max_range_m"]), pool=str(inputs["pool"]), pad_start=bool(inputs["pad_start"]),
    )


def load_policy_model(
    path: str | Path, device: str | torch.device = "cpu"
) -> tuple[DeepSocNav, PositionNormaliser, dict[str, Any]]:
    """Load a checkpoint as an inference-ready model.

    Returns:
        (model in eval mode on ``device``, the coordinate normaliser, the checkpoint's resolved
        training config as a plain dict). Input details: :func:`policy_inputs` or
        :class:`train.policy.DeepSocNavPolicy`.
    """
    ckpt = read_checkpoint(path, map_location=device)
    model = build_model(ckpt).to(device).eval()
    return model, PositionNormaliser.from_dict(ckpt["normaliser"]), ckpt["config"]


def optional_state(obj: Optional[Any]) -> Optional[dict[str, Any]]:
    """``obj.state_dict()`` or None."""
    return None if obj is None else obj.state_dict()
