"""DeepSocNav from a checkpoint: the agent's own depth view and position -> the next velocity.

The network, its input pipeline (mm -> ``p = d / d_max``, downscaling) and its T-frame history
live in :class:`train.policy.DeepSocNavPolicy`; this adapter renders nothing itself: the loop
passes the depth frame rendered from the agent's eyes (same camera module as the factory), which
is encoded to uint16 millimetres exactly as the shards store it before the trainer's pipeline
sees it. The evaluation camera must be the one the checkpoint was trained on (checked here).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from common.errors import ConfigError
from evaluate.episodes import EpisodeSpec
from evaluate.policies.base import Observation, Policy, PolicyContext
from factory.render.camera import depth_to_mm

log = logging.getLogger(__name__)


class DeepSocNavAgent(Policy):
    """A trained DeepSocNav checkpoint behind the policy interface.

    Args:
        label: report name, e.g. ``deepsocnav[full]``.
        context: the scene; ``settings["deepsocnav"]`` (device, threads) and ``settings["camera"]``.
        checkpoint: path of a ``train/`` checkpoint (``policy.pt``).

    Raises:
        InputFileError: the checkpoint is missing or not a DeepSocNav checkpoint.
        ConfigError: the evaluation camera differs from the checkpoint's training camera.
    """

    needs_depth = True

    def __init__(self, label: str, context: PolicyContext, checkpoint: str | Path) -> None:
        super().__init__(label, context)
        import torch

        from train.policy import DeepSocNavPolicy

        cfg = context.settings.get("deepsocnav", {})
        torch.set_num_threads(max(1, int(cfg.get("threads", 1))))
        self.model = DeepSocNavPolicy.load(checkpoint, device=str(cfg.get("device", "cpu")))
        camera = context.settings.get("camera", {})
        self.max_range_m = float(camera.get("max_range_m", 7.0))
        check_camera(self.model.inputs, camera, checkpoint)

    def reset(self, episode: EpisodeSpec) -> None:
        super().reset(episode)
        self.model.reset()

    def act(self, obs: Observation) -> np.ndarray:
        if obs.depth_m is None:
            raise RuntimeError(f"{self.label}: no depth frame in the observation")
        depth_p = self.model.prepare_depth(depth_to_mm(obs.depth_m, self.max_range_m))
        return np.asarray(self.model.step(depth_p, obs.position_m, obs.goal_m, obs.heading_rad), dtype=np.float64)


def check_camera(inputs: object, camera: dict, checkpoint: str | Path) -> None:
    """The checkpoint's native frame size and d_max must be the evaluation camera's.

    Args:
        inputs: the checkpoint's ``train.checkpoint.PolicyInputs``.
        camera: the ``camera`` config section as a dict.

    Raises:
        ConfigError: naming ``camera.width_px`` or ``camera.max_range_m``.
    """
    native = (int(inputs.native_width_px), int(inputs.native_height_px))
    ours = (int(camera.get("width_px", 0)), int(camera.get("height_px", 0)))
    if native != ours:
        raise ConfigError(
            "camera.width_px",
            f"{checkpoint} was trained on {native[0]}x{native[1]} depth; evaluating with {ours[0]}x{ours[1]} "
            f"(set camera.width_px={native[0]} camera.height_px={native[1]})",
        )
    if abs(float(inputs.max_range_m) - float(camera.get("max_range_m", 0.0))) > 1e-9:
        raise ConfigError(
            "camera.max_range_m", f"{checkpoint} was trained with d_max {inputs.max_range_m} m"
        )
