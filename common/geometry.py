"""Plane geometry shared by the factory, its tools and the evaluator (numpy only)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def polyline_length_m(xy_m: ArrayLike) -> float:
    """Length of a polyline: the sum of its segments' lengths.

    Args:
        xy_m: (N, 2) vertices in order, metres.

    Returns:
        Metres (0 for fewer than two vertices).
    """
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0


def distance_walked_m(positions_m: ArrayLike) -> np.ndarray:
    """Cumulative path length along a polyline (drives the gait phase).

    Args:
        positions_m: (N, 2) float world metres.

    Returns:
        (N,) float64 metres, 0 at the first sample, non-decreasing.
    """
    positions_m = np.asarray(positions_m, dtype=np.float64).reshape(-1, 2)
    steps = np.hypot(*np.diff(positions_m, axis=0).T)
    return np.concatenate([[0.0], np.cumsum(steps)])[: len(positions_m)]


def walking_pace_mps(positions_m: ArrayLike, rate_hz: float) -> float:
    """A walker's pace: its path length over its duration, m/s (0 for fewer than two samples).

    The speed the evaluator gives its model-based policies as preferred (``EpisodeSpec.preferred_speed_mps``)
    and, closed loop and in training, ``ego_pace`` DeepSocNav checkpoints (``train.inputs``).

    Args:
        positions_m: (N, 2) world metres, one row every ``1 / rate_hz`` seconds.
        rate_hz: the sampling rate.
    """
    walked = distance_walked_m(positions_m)
    return float(walked[-1]) / ((len(walked) - 1) / rate_hz) if len(walked) > 1 else 0.0


def bearing_off_heading_rad(agent_xy_m: ArrayLike, heading_rad: float, others_xy_m: ArrayLike) -> np.ndarray:
    """Angles of others off an agent's heading, in [0, pi]: 0 straight ahead, pi straight behind.

    Args:
        agent_xy_m: (2,) the agent's position, metres.
        heading_rad: the agent's heading (world yaw), radians.
        others_xy_m: (K, 2) or (2,) positions of the others, metres.

    Returns:
        (K,) radians (shape (1,) for one position).
    """
    d = np.asarray(others_xy_m, dtype=np.float64).reshape(-1, 2) - np.asarray(agent_xy_m, dtype=np.float64).reshape(2)
    return np.abs(np.remainder(np.arctan2(d[:, 1], d[:, 0]) - heading_rad + np.pi, 2 * np.pi) - np.pi)


def in_view(agent_xy_m: ArrayLike, heading_rad: float, others_xy_m: ArrayLike, half_fov_rad: float,
            range_m: float) -> np.ndarray:
    """Which others a camera at the agent, looking along its heading, sees: centre nearer than ``range_m``
    and at most ``half_fov_rad`` off the heading (:func:`bearing_off_heading_rad`).

    Args:
        agent_xy_m: (2,) metres; heading_rad: radians; others_xy_m: (K, 2) or (2,) metres;
        half_fov_rad: half the horizontal field of view, radians; range_m: metres.

    Returns:
        (K,) bool.
    """
    others = np.asarray(others_xy_m, dtype=np.float64).reshape(-1, 2)
    near = np.hypot(*(others - np.asarray(agent_xy_m, dtype=np.float64).reshape(2)).T) < range_m
    return near & (bearing_off_heading_rad(agent_xy_m, heading_rad, others) <= half_fov_rad)
