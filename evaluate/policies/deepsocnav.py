"""DeepSocNav from a checkpoint: the agent's own depth view and position -> the next velocity.

The network, its input pipeline (mm -> ``p = d / d_max``, downscaling) and its T-frame history
live in :class:`train.policy.DeepSocNavPolicy`; this adapter renders nothing itself: the loop
passes the depth frame rendered from the agent's eyes (same camera module as the factory), which
is encoded to uint16 millimetres exactly as the shards store it before the trainer's pipeline
sees it. The evaluation camera must be the one the checkpoint was trained on (checked here).
Settings: ``policies.deepsocnav`` (``conf/policies/deepsocnav.yaml``); one report row per
``checkpoint`` path.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from omegaconf import MISSING

from common.errors import ConfigError
from evaluate.policies.base import Policy, PolicyContext
from evaluate.policies.registry import PolicyConfig, register_policy_schema
from evaluate.types import EpisodeSpec, Observation
from factory.render.camera import CameraSpec, depth_to_mm

if TYPE_CHECKING:
    from train.checkpoint import PolicyInputs

log = logging.getLogger(__name__)


@register_policy_schema("deepsocnav")
@dataclass
class DeepSocNavConfig(PolicyConfig):
    """``policies.deepsocnav``.

    Attributes:
        device: torch device of the network.
        threads: torch threads per worker process.
    """

    device: str = MISSING
    threads: int = MISSING


class DeepSocNavAgent(Policy):
    """A trained DeepSocNav checkpoint behind the policy interface.

    Args:
        label: report name, e.g. ``deepsocnav[full]``.
        context: the scene; its ``camera`` renders the depth the network sees.
        checkpoint: path of a ``train/`` checkpoint (``policy.pt``).
        device: torch device; threads: torch threads of this process.

    Raises:
        InputFileError: the checkpoint is missing or not a DeepSocNav checkpoint.
        ConfigError: the evaluation camera differs from the checkpoint's training camera.
    """

    needs_depth = True

    def __init__(self, label: str, context: PolicyContext, checkpoint: str | Path, device: str, threads: int) -> None:
        super().__init__(label, context)
        import torch

        from train.policy import DeepSocNavPolicy

        torch.set_num_threads(max(1, threads))
        self.model = DeepSocNavPolicy.load(checkpoint, device=device)
        self.max_range_m = context.camera.max_range_m
        check_camera(self.model.inputs, context.camera, checkpoint)

    def reset(self, episode: EpisodeSpec) -> None:
        super().reset(episode)
        self.model.reset()

    def act(self, obs: Observation) -> np.ndarray:
        if obs.depth_m is None:
            raise RuntimeError(f"{self.label}: no depth frame in the observation")
        depth_p = self.model.prepare_depth(depth_to_mm(obs.depth_m, self.max_range_m))
        pace = self.episode.preferred_speed_mps  # ego_pace checkpoints keep it, as ORCA, SFM and cv do
        return np.asarray(self.model.step(depth_p, obs.position_m, obs.goal_m, obs.heading_rad, obs.velocity_mps, pace),
                          dtype=np.float64)


def check_camera(inputs: PolicyInputs, camera: CameraSpec, checkpoint: str | Path) -> None:
    """The checkpoint's native frame size and d_max must be the evaluation camera's.

    Args:
        inputs: how the checkpoint's network is fed (its training camera).
        camera: the evaluation camera.

    Raises:
        ConfigError: naming ``camera.width_px`` or ``camera.max_range_m``.
    """
    native = (int(inputs.native_width_px), int(inputs.native_height_px))
    ours = (camera.width_px, camera.height_px)
    if native != ours:
        raise ConfigError(
            "camera.width_px",
            f"{checkpoint} was trained on {native[0]}x{native[1]} depth; evaluating with {ours[0]}x{ours[1]} "
            f"(set camera.width_px={native[0]} camera.height_px={native[1]})",
        )
    if abs(float(inputs.max_range_m) - camera.max_range_m) > 1e-9:
        raise ConfigError(
            "camera.max_range_m", f"{checkpoint} was trained with d_max {inputs.max_range_m} m"
        )
