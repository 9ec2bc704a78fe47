"""Closed-loop use of a trained checkpoint: the last T observations -> the next velocity.

>>> policy = DeepSocNavPolicy.load("multirun/.../experiment=full/checkpoints/policy.pt")
>>> policy.reset()
>>> for each 10 Hz step:
...     p = policy.prepare_depth(depth_mm)          # (H, W) uint16 mm at the camera's size -> (h, w) p
...     v = policy.step(p, position_m, goal_m, heading_rad, velocity_mps)   # (2,) world-frame m/s

The history is padded with the first observation until T steps exist, exactly as the trainer pads
windows at the start of a trajectory (``data.pad_start``).
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Any, Optional

import numpy as np
import torch

from train.checkpoint import PolicyInputs, read_checkpoint
from train.inputs import (
    EGO_COORDINATES,
    PositionNormaliser,
    input_depth,
    rotate,
    step_features,
)
from train.model import DeepSocNav


@torch.no_grad()
def predict_velocity(
    model: DeepSocNav, normaliser: PositionNormaliser, depth_p: np.ndarray, positions_m: np.ndarray,
    goal_m: np.ndarray, headings_rad: Optional[np.ndarray] = None, velocities_mps: Optional[np.ndarray] = None,
    coordinates: str = "world", pace_mps: Optional[float] = None,
) -> np.ndarray:
    """One forward pass on a (possibly short) history.

    Args:
        model: a DeepSocNav in eval mode.
        normaliser: the checkpoint's coordinate normaliser (``world`` coordinates).
        depth_p: (K, h, w) float32 ``p`` in [0, 1] at the model's input resolution, oldest first,
            1 <= K; fewer than T frames are padded with the oldest, more are cut to the last T.
        positions_m: (K, 2) world positions at those frames, metres.
        goal_m: (2,) goal, metres.
        headings_rad: (K,) headings at those frames (the camera's direction); needed by ``ego*``.
        velocities_mps: (K, 2) the agent's velocities at those frames, m/s; needed by ``ego_speed``.
        coordinates: the checkpoint's (:mod:`train.inputs`); ``ego*`` predictions are turned from the last
            heading's frame back to the world frame.
        pace_mps: the walker's pace, m/s; needed by ``ego_pace``.

    Returns:
        (2,) float32 velocity, world frame, m/s.
    """
    frames = model.spec.frames
    depth_p = np.asarray(depth_p, dtype=np.float32)[-frames:]
    k = min(len(depth_p), frames)
    positions_m = np.asarray(positions_m, dtype=np.float64)[-frames:]
    if depth_p.shape[0] != positions_m.shape[0] or depth_p.shape[0] == 0:
        raise ValueError(f"need K >= 1 depth frames and K positions, got {depth_p.shape[0]} and {positions_m.shape[0]}")
    if depth_p.shape[1:] != (model.spec.in_height_px, model.spec.in_width_px):
        want = (model.spec.in_height_px, model.spec.in_width_px)
        raise ValueError(f"depth frames are {depth_p.shape[1:]}, the model takes {want}")
    headings = np.zeros(k) if headings_rad is None else np.asarray(headings_rad, dtype=np.float64)[-frames:]
    velocities = np.zeros((k, 2)) if velocities_mps is None else np.asarray(velocities_mps, np.float64)[-frames:]
    idx = np.concatenate([np.zeros(frames - k, dtype=np.int64), np.arange(k)])
    device = next(model.parameters()).device
    depth = torch.from_numpy(depth_p[idx]).unsqueeze(0).to(device)
    features = step_features(coordinates, normaliser, positions_m[idx], headings[idx], velocities[idx], np.asarray(goal_m),
                             pace_mps)
    velocity = model(depth, torch.from_numpy(features).unsqueeze(0).to(device))["velocity"][0].float().cpu().numpy()
    if coordinates in EGO_COORDINATES:
        velocity = rotate(velocity.astype(np.float64), float(headings[-1]))
    return velocity.astype(np.float32)


class DeepSocNavPolicy:
    """A checkpoint with its input pipeline and a rolling T-step history.

    Args:
        model: the network (eval mode).
        normaliser: coordinate normalisation.
        inputs: input details (sizes, d_max, pooling).
        config: the training config (plain dict), for reference.
    """

    def __init__(
        self, model: DeepSocNav, normaliser: PositionNormaliser, inputs: PolicyInputs, config: dict[str, Any]
    ) -> None:
        self.model, self.normaliser, self.inputs, self.config = model.eval(), normaliser, inputs, config
        self._depth: deque[np.ndarray] = deque(maxlen=inputs.frames)
        self._xy: deque[np.ndarray] = deque(maxlen=inputs.frames)
        self._heading: deque[float] = deque(maxlen=inputs.frames)
        self._velocity: deque[np.ndarray] = deque(maxlen=inputs.frames)

    @classmethod
    def load(cls, path: str | Path, device: str | torch.device = "cpu") -> DeepSocNavPolicy:
        ckpt = read_checkpoint(path, map_location=device)
        return cls(ckpt.build_model().to(device), ckpt.normaliser, ckpt.inputs, ckpt.config)

    def prepare_depth(self, depth_mm: np.ndarray) -> np.ndarray:
        """(H, W) uint16 mm at the training camera's size -> (h, w) float32 ``p`` at the model's size."""
        native = (self.inputs.native_height_px, self.inputs.native_width_px)
        if tuple(depth_mm.shape) != native:
            raise ValueError(f"depth frame is {depth_mm.shape}, the model was trained on {native} renders")
        return input_depth(depth_mm, self.inputs.max_range_m, self.inputs.input_hw, self.inputs.pool)

    def reset(self) -> None:
        """Forget the history (start of an episode)."""
        self._depth.clear()
        self._xy.clear()
        self._heading.clear()
        self._velocity.clear()

    def step(self, depth_p: np.ndarray, position_m: np.ndarray, goal_m: np.ndarray,
             heading_rad: Optional[float] = None, velocity_mps: Optional[np.ndarray] = None,
             pace_mps: Optional[float] = None) -> np.ndarray:
        """Add one observation and return the velocity to take next.

        Args:
            depth_p: (h, w) float32 ``p`` at the model's input size (see :meth:`prepare_depth`).
            position_m: (2,) current world position, metres.
            goal_m: (2,) goal, metres.
            heading_rad: the camera's direction, counter-clockwise from +x; needed by ``ego*`` checkpoints.
            velocity_mps: (2,) the agent's current velocity, m/s; needed by ``ego_speed`` checkpoints.
            pace_mps: the pace to keep, m/s (the evaluator's preferred speed); needed by ``ego_pace`` checkpoints.

        Returns:
            (2,) float32 velocity, world frame, m/s.

        Raises:
            ValueError: an ``ego*`` checkpoint without ``heading_rad``, ``ego_speed`` without ``velocity_mps``,
                ``ego_pace`` without ``pace_mps``.
        """
        coordinates = self.inputs.coordinates
        if coordinates in EGO_COORDINATES and heading_rad is None:
            raise ValueError(f"this checkpoint takes {coordinates} coordinates: pass heading_rad")
        if coordinates == "ego_speed" and velocity_mps is None:
            raise ValueError("this checkpoint takes ego_speed coordinates: pass velocity_mps")
        if coordinates == "ego_pace" and pace_mps is None:
            raise ValueError("this checkpoint takes ego_pace coordinates: pass pace_mps")
        self._depth.append(np.asarray(depth_p, dtype=np.float32))
        self._xy.append(np.asarray(position_m, dtype=np.float64))
        self._heading.append(0.0 if heading_rad is None else float(heading_rad))
        self._velocity.append(np.zeros(2) if velocity_mps is None else np.asarray(velocity_mps, dtype=np.float64))
        return predict_velocity(self.model, self.normaliser, np.stack(self._depth), np.stack(self._xy), goal_m,
                                np.array(self._heading), np.stack(self._velocity), coordinates, pace_mps)
