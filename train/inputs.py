"""What the network sees: downscaled normalised depth and its per-step coordinate features.

Shared by the training loader and the policy step function, so both feed the model identically.

Coordinate systems (``data.coordinates``, stored in checkpoints; :func:`step_features`):

- ``world`` (the paper): ``(x, y, Gx, Gy)`` min/max-normalised over every map
  (:class:`PositionNormaliser`); the network predicts the world-frame velocity.
- ``ego`` (beyond the paper): the goal as seen from the agent, in its heading frame at each step,
  ``(gx, gy) / 10 m`` and the unit bearing ``(cos b, sin b)`` (:func:`ego_features`); the network
  predicts the velocity in the heading frame of the window's last step (x forward, y left), turned back
  to the world frame by the policy. The depth view is egocentric, so what it shows (something on the
  left) and what to do (veer right) are in the same frame, and no absolute map position is given.
- ``ego_speed``: as ``ego``, with the agent's own speed given instead of being left to be read off
  tiny position steps: ``(|g| / 10 m, cos b, sin b, |v| / 2 m/s)``.
- ``ego_pace``: as ``ego_speed``, with the walker's *pace* in place of its current speed:
  ``(|g| / 10 m, cos b, sin b, pace / 2 m/s)``, the same at every step of a trajectory. The pace is its
  path length over its duration (``common.geometry.walking_pace_mps``): in training the
  trajectory's own; closed loop the preferred speed the evaluator gives ORCA, Social Force and
  constant velocity (``EpisodeSpec.preferred_speed_mps``, the replaced pedestrian's pace). Humans walk
  at their own pace (BIWI's test walkers: 0.5-2 m/s); a policy that has to guess it from a history that
  starts at rest arrives at every crossing at another time than the human it replaces.

The target (:func:`velocity_targets`) is ``v_{t+1}`` (the paper), or with ``data.target_steps`` k > 1 the
mean velocity over the next k steps (``v_{t+1} .. v_{t+k}``, fewer at the end of a trajectory), in the
same frame as the features. A sample with expert labels (``target_vx_mps``, ``target_vy_mps``: DAgger-style
rollouts, :mod:`evaluate.rollouts`) is trained towards the label of frame ``t`` (the mean of ``t .. t+k-1``)
instead: what the expert would have done where the driving policy was.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict, dataclass
from typing import Any, Final, Optional

import cv2
import numpy as np

from common.errors import ConfigError

EGO_GOAL_SCALE_M: Final = 10.0  # ego goal offsets are divided by this (BIWI goals are 2-25 m away)
SPEED_SCALE_MPS: Final = 2.0  # ego_speed: the agent's speed is divided by this (BIWI walkers: 1.2-1.8 m/s)
EGO_COORDINATES: Final = ("ego", "ego_speed", "ego_pace")  # coordinates whose velocity lives in the heading frame


def step_features(coordinates: str, normaliser: PositionNormaliser, xy_m: np.ndarray, heading_rad: np.ndarray,
                  velocity_mps: np.ndarray, goal_m: np.ndarray, pace_mps: Optional[float] = None) -> np.ndarray:
    """The network's per-step coordinate input, (N, 4) float32, for ``coordinates`` (module docstring).

    Args:
        coordinates: ``world`` | ``ego`` | ``ego_speed`` | ``ego_pace``.
        normaliser: the run's world normalisation (``world`` only).
        xy_m: (N, 2) positions, metres; heading_rad: (N,) headings; velocity_mps: (N, 2) velocities, m/s.
        goal_m: (2,) goal, metres.
        pace_mps: the walker's pace, m/s (``ego_pace`` only, where it is required).

    Raises:
        ValueError: ``ego_pace`` without ``pace_mps``.
    """
    if coordinates == "world":
        return normaliser.features(xy_m, goal_m)
    features = ego_features(xy_m, heading_rad, goal_m)
    if coordinates == "ego":
        return features
    distance = np.hypot(features[:, 0], features[:, 1])  # already / EGO_GOAL_SCALE_M
    if coordinates == "ego_pace":
        if pace_mps is None:
            raise ValueError("ego_pace coordinates need the walker's pace (pace_mps)")
        speed = np.full(len(distance), float(pace_mps) / SPEED_SCALE_MPS)
    else:
        speed = np.hypot(*np.asarray(velocity_mps, dtype=np.float64).reshape(-1, 2).T) / SPEED_SCALE_MPS
    return np.stack([distance, features[:, 2], features[:, 3], speed], axis=1).astype(np.float32)


def velocity_targets(coordinates: str, velocity_mps: np.ndarray, heading_rad: np.ndarray, steps: int = 1,
                     labels_mps: Optional[np.ndarray] = None) -> np.ndarray:
    """(N, 2) float32: row ``t`` is what the window ending at frame ``t`` predicts (module docstring).

    Args:
        coordinates: ``world`` | ``ego`` | ``ego_speed`` (the latter two: in the heading frame of ``t``).
        velocity_mps: (N, 2) recorded velocities, m/s; heading_rad: (N,) headings.
        steps: k, the mean over ``v_{t+1} .. v_{t+k}`` (1 = ``v_{t+1}``); the last row is unused (zeros).
        labels_mps: (N, 2) an expert's velocity chosen at each frame (a sample's ``target_v*_mps``), or None;
            given, row ``t`` is the mean over labels ``t .. t+k-1`` (fewer at the end) instead.
    """
    velocity = np.asarray(velocity_mps, dtype=np.float64).reshape(-1, 2)
    n = len(velocity)
    if labels_mps is not None:
        labels = np.asarray(labels_mps, dtype=np.float64).reshape(n, 2)
        cumulative = np.concatenate([np.zeros((1, 2)), np.cumsum(labels, axis=0)])
        first = np.arange(n)
        last = np.minimum(first + steps, n)
        mean = (cumulative[last] - cumulative[first]) / (last - first)[:, None]
        if coordinates in EGO_COORDINATES:
            mean = rotate(mean, -np.asarray(heading_rad, dtype=np.float64))
        return mean.astype(np.float32)
    if steps == 1:
        mean = np.concatenate([velocity[1:], np.zeros((1, 2))])  # v_{t+1}, exactly
    else:
        cumulative = np.concatenate([np.zeros((1, 2)), np.cumsum(velocity, axis=0)])
        first = np.minimum(np.arange(1, n + 1), n)  # v_{t+1} .. v_{t+k}: cumulative[last] - cumulative[first]
        last = np.minimum(first + steps, n)
        mean = (cumulative[last] - cumulative[first]) / np.maximum(last - first, 1)[:, None]
    if coordinates in EGO_COORDINATES:
        mean = rotate(mean, -np.asarray(heading_rad, dtype=np.float64))
    return mean.astype(np.float32)


def ego_features(xy_m: np.ndarray, heading_rad: np.ndarray, goal_m: np.ndarray) -> np.ndarray:
    """Per-step ``ego`` input: the goal in the agent's heading frame at each step.

    Args:
        xy_m: (N, 2) positions, metres.
        heading_rad: (N,) headings, counter-clockwise from +x.
        goal_m: (2,) goal, metres.

    Returns:
        (N, 4) float32 ``(gx / 10 m, gy / 10 m, cos b, sin b)``: gx ahead, gy to the left, b the bearing
        (a goal at the agent's own position has bearing 0).
    """
    offset = np.asarray(goal_m, dtype=np.float64)[None] - np.asarray(xy_m, dtype=np.float64)
    ego = rotate(offset, -np.asarray(heading_rad, dtype=np.float64))
    bearing = np.arctan2(ego[:, 1], ego[:, 0])
    return np.concatenate([ego / EGO_GOAL_SCALE_M, np.stack([np.cos(bearing), np.sin(bearing)], axis=1)],
                          axis=1).astype(np.float32)


def rotate(vectors: np.ndarray, angle_rad: np.ndarray | float) -> np.ndarray:
    """Rotate (..., 2) vectors counter-clockwise by ``angle_rad`` (broadcast over the leading axes)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    x, y = vectors[..., 0], vectors[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def depth_mm_to_p(depth_mm: np.ndarray, max_range_m: float) -> np.ndarray:
    """The paper's ``p = d / d_max`` (1 at and beyond d_max) from uint16 millimetres.

    Args:
        depth_mm: (..., H, W) uint16 millimetres, as stored in the shards.
        max_range_m: d_max, metres.

    Returns:
        (..., H, W) float32 in [0, 1].
    """
    max_mm = np.float32(round(max_range_m * 1000.0))
    return np.minimum(np.asarray(depth_mm, dtype=np.float32) / max_mm, np.float32(1.0))


def input_depth(depth_mm: np.ndarray, max_range_m: float, input_hw: tuple[int, int], pool: str) -> np.ndarray:
    """(..., H, W) uint16 millimetres -> (..., h, w) contiguous float32 ``p`` at the model input size: what
    the loader feeds (and :mod:`train.frame_cache` stores) and what the policy feeds, one frame at a time."""
    return np.ascontiguousarray(downscale_depth(depth_mm_to_p(depth_mm, max_range_m), input_hw, pool))


def downscale_factors(native_hw: tuple[int, int], input_hw: tuple[int, int]) -> tuple[int, int]:
    """Integer block sizes (rows, cols) taking the native frame size to the input size.

    Raises:
        ConfigError: the input size does not divide the native size.
    """
    (nh, nw), (ih, iw) = native_hw, input_hw
    if nh % ih or nw % iw:
        raise ConfigError(
            "data.input_width_px",
            f"input {iw}x{ih} must divide the shards' native {nw}x{nh} (e.g. {nw // 4}x{nh // 4})",
        )
    return nh // ih, nw // iw


def downscale_depth(p: np.ndarray, input_hw: tuple[int, int], pool: str = "mean") -> np.ndarray:
    """Downscale normalised depth frames by block pooling (exact for integer factors).

    ``mean`` is area averaging (``cv2.INTER_AREA`` for integer factors); ``min`` keeps the nearest
    surface of each block, so thin close obstacles survive downscaling.

    Args:
        p: (..., H, W) float32 normalised depth in [0, 1], native resolution.
        input_hw: (height, width) of the model input; must divide (H, W).
        pool: ``"mean"`` or ``"min"``.

    Returns:
        (..., h, w) float32; ``p`` itself when the sizes already match.
    """
    p = np.asarray(p, dtype=np.float32)
    fh, fw = downscale_factors(p.shape[-2:], input_hw)
    if fh == fw == 1:
        return p
    h, w = input_hw
    if pool == "mean":
        # INTER_AREA with integer factors is the exact block mean (to float rounding), ~2x faster than
        # numpy; frames stacked as rows never share a block because h divides H.
        rows = int(np.prod(p.shape[:-1]))
        flat = np.ascontiguousarray(p).reshape(rows, p.shape[-1])
        flat = cv2.resize(flat, (w, rows // fh), interpolation=cv2.INTER_AREA)
        return flat.reshape(*p.shape[:-2], h, w)
    if pool == "min":
        return p.reshape(*p.shape[:-2], h, fh, w, fw).min(axis=(-3, -1))
    raise ValueError(f"unknown pool {pool!r}")


@dataclass(frozen=True)
class PositionNormaliser:
    """Min/max normalisation of world coordinates to [0, 1] over every map trained on.

    The paper normalises position and goal "from the largest and smallest value possible among
    all the maps"; here the extremes are those of every train-split position and goal of the
    configured datasets (see :func:`train.index.coordinate_bounds`). Points outside the extremes
    map slightly outside [0, 1].

    Attributes:
        x_min_m, x_max_m, y_min_m, y_max_m: world extremes, metres.
    """

    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float

    def __post_init__(self) -> None:
        if not (self.x_max_m > self.x_min_m and self.y_max_m > self.y_min_m):
            raise ValueError(f"degenerate coordinate bounds {self}")

    @classmethod
    def from_points(cls, xy_m: Iterable[tuple[float, float, float, float]]) -> PositionNormaliser:
        """From per-trajectory extents ``(x_min, x_max, y_min, y_max)``; 1 m range at least per axis."""
        boxes = np.asarray(list(xy_m), dtype=np.float64).reshape(-1, 4)
        if not len(boxes):
            raise ValueError("no trajectories to take coordinate bounds from")
        x0, x1 = float(boxes[:, 0].min()), float(boxes[:, 1].max())
        y0, y1 = float(boxes[:, 2].min()), float(boxes[:, 3].max())
        x1, y1 = max(x1, x0 + 1.0), max(y1, y0 + 1.0)
        return cls(x0, x1, y0, y1)

    def normalise(self, xy_m: np.ndarray) -> np.ndarray:
        """(..., 2) world metres -> (..., 2) float32, [0, 1] inside the bounds."""
        xy = np.asarray(xy_m, dtype=np.float64)
        lo = np.array([self.x_min_m, self.y_min_m])
        span = np.array([self.x_max_m - self.x_min_m, self.y_max_m - self.y_min_m])
        return ((xy - lo) / span).astype(np.float32)

    def features(self, xy_m: np.ndarray, goal_m: np.ndarray) -> np.ndarray:
        """Per-step model input ``(x, y, Gx, Gy)`` normalised.

        Args:
            xy_m: (N, 2) positions, metres.
            goal_m: (2,) goal, metres.

        Returns:
            (N, 4) float32.
        """
        xy = self.normalise(xy_m)
        goal = np.broadcast_to(self.normalise(goal_m), xy.shape)
        return np.concatenate([xy, goal], axis=-1)

    def to_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> PositionNormaliser:
        return cls(**{k: float(values[k]) for k in ("x_min_m", "x_max_m", "y_min_m", "y_max_m")})

