"""T-frame windows of one pedestrian: the training samples.

A window ending at frame index ``t`` (0-based within the trajectory) holds frames ``t-T+1 .. t``
(inputs), frame ``t+1``'s depth (head 2's target) and velocity ``v_{t+1}`` (head 1's target, the
``vx_mps``/``vy_mps`` entry ``t+1``). With ``pad_start`` windows also end at ``t < T-1``, the missing
history filled with frame 0 (the policy pads the same way at the start of an episode). A window
never reaches beyond its own trajectory: ``t`` runs to ``n_frames - 2`` at most.

Shuffling draws windows uniformly at random from a pool of decoded trajectories
(:func:`pooled_windows`), so consecutive samples rarely share a pedestrian while memory holds only
``pool`` trajectories.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from factory.dataset.samples import Trajectory
from train.inputs import PositionNormaliser, depth_mm_to_p, downscale_depth

Window = dict[str, Any]


def window_ends(n_frames: int, frames: int, pad_start: bool, stride: int = 1, offset: int = 0) -> np.ndarray:
    """Indices ``t`` of the frames windows end at (each has a next frame ``t+1``).

    Args:
        n_frames: frames in the trajectory.
        frames: T.
        pad_start: allow ``t < T-1`` (history padded with frame 0).
        stride: keep every ``stride``-th end.
        offset: phase of the kept ends, in ``[0, stride)``.

    Returns:
        (K,) int64, increasing; empty if the trajectory is too short.
    """
    first = 0 if pad_start else frames - 1
    return np.arange(first + offset, n_frames - 1, stride, dtype=np.int64)


@dataclass(frozen=True)
class TrajectoryArrays:
    """A decoded trajectory, ready for cutting windows.

    Attributes:
        key: sample key.
        p: (N, h, w) float32 normalised depth at the model's input resolution.
        features: (N, 4) float32 normalised (x, y, Gx, Gy).
        velocity_mps: (N, 2) float32 world velocity (vx, vy), m/s.
        min_p: (N,) float32 ``min(p_t)`` at native resolution (``min_depth_m / d_max``, capped at 1).
        frame: (N,) int64 frame numbers on the factory grid.
    """

    key: str
    p: np.ndarray
    features: np.ndarray
    velocity_mps: np.ndarray
    min_p: np.ndarray
    frame: np.ndarray


def trajectory_arrays(
    traj: Trajectory, normaliser: PositionNormaliser, input_hw: tuple[int, int], pool: str
) -> TrajectoryArrays:
    """Decode-side preparation: normalise depth and downscale it, normalise coordinates."""
    meta = traj.meta
    d_max = float(meta.max_range_m)
    p = downscale_depth(depth_mm_to_p(traj.depth_mm, d_max), input_hw, pool)
    xy = np.stack([meta.x_m, meta.y_m], axis=-1)
    velocity = np.stack([meta.vx_mps, meta.vy_mps], axis=-1).astype(np.float32)
    min_p = np.minimum(meta.min_depth_m / d_max, 1.0).astype(np.float32)
    return TrajectoryArrays(
        key=traj.key, p=np.ascontiguousarray(p), features=normaliser.features(xy, np.asarray(meta.goal_m)),
        velocity_mps=velocity, min_p=min_p, frame=meta.frame.astype(np.int64),
    )


def history_indices(t: int, frames: int) -> np.ndarray:
    """(T,) frame indices of a window ending at ``t``, padded with 0 before the start."""
    return np.maximum(np.arange(t - frames + 1, t + 1), 0)


def make_window(arrays: TrajectoryArrays, t: int, frames: int) -> Window:
    """The window ending at ``t`` (see module docstring).

    Returns:
        ``depth`` (T, h, w) float32, ``pos_goal`` (T, 4) float32, ``next_depth`` (h, w) float32,
        ``velocity`` (2,) float32 = v_{t+1}, ``min_p`` () float32 = min(p_t),
        ``frame`` (T+1,) int64 frame numbers of the inputs and the next frame.
    """
    if not 0 <= t < len(arrays.frame) - 1:
        raise IndexError(f"window end {t} outside 0..{len(arrays.frame) - 2} of {arrays.key}")
    lo = t - frames + 1
    idx = slice(lo, t + 1) if lo >= 0 else history_indices(t, frames)  # a view when no padding is needed
    return {
        "depth": arrays.p[idx],
        "pos_goal": arrays.features[idx],
        "next_depth": arrays.p[t + 1],
        "velocity": arrays.velocity_mps[t + 1],
        "min_p": arrays.min_p[t],
        "frame": np.append(arrays.frame[idx], arrays.frame[t + 1]),  # (T+1,) copy
    }


def ordered_windows(items: Iterable[tuple[TrajectoryArrays, np.ndarray]], frames: int) -> Iterator[Window]:
    """Every window of every trajectory, in order (validation)."""
    for arrays, ends in items:
        for t in ends:
            yield make_window(arrays, int(t), frames)


def pooled_windows(
    items: Iterable[tuple[TrajectoryArrays, np.ndarray]], frames: int, pool: int, rng: np.random.Generator
) -> Iterator[Window]:
    """Windows in random order: uniform draws among the remaining windows of ``pool`` trajectories.

    Every window of every input trajectory is yielded exactly once.

    Args:
        items: (trajectory, window ends) pairs, in stream order.
        frames: T.
        pool: trajectories held at once (memory: ``pool`` decoded trajectories).
        rng: the shuffle's random generator.
    """
    held: list[tuple[TrajectoryArrays, list[int]]] = []
    stream = iter(items)
    exhausted = False
    while True:
        while not exhausted and len(held) < pool:
            nxt = next(stream, None)
            if nxt is None:
                exhausted = True
            elif len(nxt[1]):
                ends = [int(t) for t in nxt[1]]
                rng.shuffle(ends)
                held.append((nxt[0], ends))
        if not held:
            return
        counts = np.fromiter((len(e) for _, e in held), dtype=np.int64, count=len(held))
        slot = int(np.searchsorted(np.cumsum(counts), rng.integers(counts.sum()), side="right"))
        arrays, ends = held[slot]
        yield make_window(arrays, ends.pop(), frames)
        if not ends:
            held.pop(slot)
