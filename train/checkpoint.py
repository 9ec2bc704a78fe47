"""Checkpoints: one typed record (:class:`Checkpoint`), stored as a plain dict of tensors and plain values.

On disk (``torch.save`` of a dict, loadable with ``weights_only=True``: no code runs on load)::

    format: "socnav-deepsocnav-checkpoint", format_version: 2
    model_spec: ModelSpec as a dict            (rebuilds the network without Hydra)
    model: state_dict (tensors)
    inputs: {native_height_px, native_width_px, max_range_m, pool, frames, pad_start, coordinates}
    normaliser: {x_min_m, x_max_m, y_min_m, y_max_m}
    config: the resolved training config (nested dicts / lists / scalars)
    data: {manifests: {dataset dir: manifest sha256}, hash: sha256 over them,
           seen: [{stage, location, manifest_sha256, split, split_seed, test_fraction, scenes}, ...]}
    progress: {stage, epoch (epochs completed in it), stage_done, completed_stages, global_step,
               best_val, best_epoch}
    optimizer: Adam state_dict or None;  scaler: GradScaler state_dict or None
    code_version: git commit of the trainer

``data.seen`` lists the datasets (and their split: always ``train``; the trainer never reads the
``test`` split) that the stages which ran trained and validated on, so the evaluator can refuse to
evaluate a checkpoint on pedestrians it saw. Version 1 files (no ``seen``) still load, with
``seen = None`` (unknown). Writes are atomic (temporary file + rename), so a killed run never
leaves a torn checkpoint.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Final, Optional

import torch

from common.errors import InputFileError
from train.inputs import PositionNormaliser
from train.model import DeepSocNav, ModelSpec

FORMAT: Final = "socnav-deepsocnav-checkpoint"
FORMAT_VERSION: Final = 2
READABLE_VERSIONS: Final = (1, 2)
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
        coordinates: ``world`` (the paper), ``ego``, ``ego_speed`` or ``ego_pace`` features and velocity (:mod:`train.inputs`).
    """

    frames: int
    input_height_px: int
    input_width_px: int
    native_height_px: int
    native_width_px: int
    max_range_m: float
    pool: str
    pad_start: bool
    coordinates: str

    @property
    def input_hw(self) -> tuple[int, int]:
        return self.input_height_px, self.input_width_px

    def stored(self) -> dict[str, Any]:
        """The ``inputs`` entry of the file (T and the input size live in ``model_spec``)."""
        return {"native_height_px": self.native_height_px, "native_width_px": self.native_width_px,
                "max_range_m": self.max_range_m, "pool": self.pool, "frames": self.frames, "pad_start": self.pad_start,
                "coordinates": self.coordinates}


@dataclass(frozen=True)
class SeenDataset:
    """A dataset split a checkpoint's training read (train and validation windows).

    Attributes:
        stage: ``pretrain`` | ``finetune``.
        location: dataset dir or URL when trained.
        manifest_sha256: sha256 of its ``manifest.json`` (identifies the dataset wherever it lives).
        split: the factory split read (always ``train``).
        split_seed, test_fraction: how that dataset's factory run drew its split.
        scenes: the scenes read from it.
    """

    stage: str
    location: str
    manifest_sha256: str
    split: str
    split_seed: int
    test_fraction: float
    scenes: tuple[str, ...]

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SeenDataset:
        return cls(**{**values, "scenes": tuple(values["scenes"])})

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "scenes": list(self.scenes)}


@dataclass(frozen=True)
class Checkpoint:
    """Everything a checkpoint file holds (see the module docstring for the stored layout).

    Attributes:
        model_spec: the network's sizes; model: its state_dict.
        inputs: how to feed it; normaliser: coordinate normalisation.
        config: the resolved training config (plain dict).
        manifests: {dataset dir: manifest sha256} of every configured dataset (the resume check).
        seen: the datasets the trained stages read, or None (a version-1 file: unknown).
        progress: where training stood (plain dict, see the module docstring).
        optimizer, scaler: their state_dicts (``last.pt`` only), else None.
        code_version: git commit of the trainer.
    """

    model_spec: ModelSpec
    model: dict[str, torch.Tensor]
    inputs: PolicyInputs
    normaliser: PositionNormaliser
    config: dict[str, Any]
    manifests: dict[str, str]
    seen: Optional[tuple[SeenDataset, ...]]
    progress: dict[str, Any] = field(default_factory=dict)
    optimizer: Optional[dict[str, Any]] = None
    scaler: Optional[dict[str, Any]] = None
    code_version: str = "unknown"

    @property
    def data_hash(self) -> str:
        return data_hash(self.manifests)

    def build_model(self) -> DeepSocNav:
        """The network with its weights loaded (on the state_dict's device)."""
        model = DeepSocNav(self.model_spec)
        model.load_state_dict(self.model)
        return model

    def to_payload(self) -> dict[str, Any]:
        """The plain dict ``torch.save`` writes."""
        return {
            "format": FORMAT, "format_version": FORMAT_VERSION,
            "model_spec": self.model_spec.to_dict(), "model": self.model, "inputs": self.inputs.stored(),
            "normaliser": self.normaliser.to_dict(), "config": self.config,
            "data": {"manifests": dict(self.manifests), "hash": self.data_hash,
                     "seen": None if self.seen is None else [s.to_dict() for s in self.seen]},
            "progress": self.progress, "optimizer": self.optimizer, "scaler": self.scaler,
            "code_version": self.code_version,
        }

    @classmethod
    def from_payload(cls, payload: dict[str, Any]) -> Checkpoint:
        """The record of a loaded file (raises KeyError/TypeError/ValueError on a malformed one)."""
        spec = ModelSpec.from_dict(payload["model_spec"])
        stored = payload["inputs"]
        inputs = PolicyInputs(
            frames=spec.frames, input_height_px=spec.in_height_px, input_width_px=spec.in_width_px,
            native_height_px=int(stored["native_height_px"]), native_width_px=int(stored["native_width_px"]),
            max_range_m=float(stored["max_range_m"]), pool=str(stored["pool"]), pad_start=bool(stored["pad_start"]),
            coordinates=str(stored.get("coordinates", "world")))
        seen = payload["data"].get("seen")
        return cls(
            model_spec=spec, model=payload["model"], inputs=inputs,
            normaliser=PositionNormaliser.from_dict(payload["normaliser"]), config=payload["config"],
            manifests=dict(payload["data"]["manifests"]),
            seen=None if seen is None else tuple(SeenDataset.from_dict(s) for s in seen),
            progress=dict(payload.get("progress") or {}), optimizer=payload.get("optimizer"),
            scaler=payload.get("scaler"), code_version=str(payload.get("code_version", "unknown")))


def data_hash(manifests: dict[str, str]) -> str:
    """One sha256 over the sorted manifest hashes (independent of where the datasets live)."""
    return hashlib.sha256("\n".join(sorted(manifests.values())).encode()).hexdigest()


def save_checkpoint(path: Path, ckpt: Checkpoint) -> None:
    """Atomically ``torch.save`` a checkpoint (temporary file + rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(ckpt.to_payload(), tmp)
    os.replace(tmp, path)


def read_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> Checkpoint:
    """Load a checkpoint with ``weights_only=True`` (no code runs on load).

    Raises:
        InputFileError: missing, unreadable or not a DeepSocNav checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(path, "no such checkpoint")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises many types for torn / foreign files
        raise InputFileError(path, f"cannot load checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise InputFileError(path, f"not a {FORMAT} file")
    if payload.get("format_version") not in READABLE_VERSIONS:
        raise InputFileError(path, f"checkpoint format_version {payload.get('format_version')} is not one of "
                                   f"{READABLE_VERSIONS}")
    try:
        return Checkpoint.from_payload(payload)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputFileError(path, f"malformed checkpoint ({type(exc).__name__}: {exc})") from None


def load_policy_model(
    path: str | Path, device: str | torch.device = "cpu"
) -> tuple[DeepSocNav, PositionNormaliser, dict[str, Any]]:
    """Load a checkpoint as an inference-ready model.

    Returns:
        (model in eval mode on ``device``, the coordinate normaliser, the checkpoint's resolved
        training config as a plain dict). Input details: :attr:`Checkpoint.inputs` or
        :class:`train.policy.DeepSocNavPolicy`.
    """
    ckpt = read_checkpoint(path, map_location=device)
    return ckpt.build_model().to(device).eval(), ckpt.normaliser, ckpt.config


def optional_state(obj: Optional[Any]) -> Optional[dict[str, Any]]:
    """``obj.state_dict()`` or None."""
    return None if obj is None else obj.state_dict()
