"""T-frame windows of one pedestrian: the training samples.

A window ending at frame index ``t`` (0-based within the trajectory) holds frames ``t-T+1 .. t``
(inputs), frame ``t+1``'s depth (head 2's target) and velocity ``v_{t+1}`` (head 1's target, the
``vx_mps``/``vy_mps`` entry ``t+1``). With ``pad_start`` windows also end at ``t < T-1``, the missing
history filled with frame 0 (the policy pads the same way at the start of an episode). A window
never reaches beyond its own trajectory: ``t`` runs to ``n_frames - 2`` at most.

Shuffling draws windows at random from a pool of decoded trajectories (:func:`pooled_windows`), so
memory holds only ``pool`` trajectories; with ``run_length`` L > 1 it draws runs of L consecutive
windows of one pedestrian at a time. Batches carry every distinct frame once (:func:`pack_batch`):
windows of one pedestrian that overlap share their frames, so the network encodes each frame once
per batch — about ``(L + T) / (L T)`` of the frames of independent windows (0.21 at L = 8, T = 10).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from common.geometry import walking_pace_mps
from factory.dataset.samples import SampleMeta, Trajectory
from train.inputs import PositionNormaliser, input_depth, step_features, velocity_targets

Window = dict[str, Any]
Batch = dict[str, np.ndarray]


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
        features: (N, 4) float32 per-step coordinate features (:mod:`train.inputs`: normalised
            ``(x, y, Gx, Gy)``, or the ego goal).
        targets_mps: (N, 2) float32: row ``t`` is what the window ending at frame ``t`` predicts
            (:func:`train.inputs.velocity_targets`: ``v_{t+1}`` or the mean of the next k velocities, world
            frame or the heading frame of ``t``), m/s; the last row is unused.
        min_p: (N,) float32 ``min(p_t)`` at native resolution (``min_depth_m / d_max``, capped at 1).
        frame: (N,) int64 frame numbers on the factory grid.
        change_mps: (N,) float32 ``||target_t - v_t||``, how far row ``t``'s target departs from the
            current velocity, m/s (:func:`train.loss.keyframe_weight`); the last row is unused.
    """

    key: str
    p: np.ndarray
    features: np.ndarray
    targets_mps: np.ndarray
    min_p: np.ndarray
    frame: np.ndarray
    change_mps: np.ndarray


def trajectory_arrays(
    traj: Trajectory, normaliser: PositionNormaliser, input_hw: tuple[int, int], pool: str, coordinates: str,
    target_steps: int,
) -> TrajectoryArrays:
    """Decode-side preparation: normalise depth and downscale it; coordinate features and targets."""
    p = input_depth(traj.depth_mm, float(traj.meta.max_range_m), input_hw, pool)
    return arrays_from_input_depth(traj.meta, p, normaliser, coordinates, target_steps)


def arrays_from_input_depth(
    meta: SampleMeta, p: np.ndarray, normaliser: PositionNormaliser, coordinates: str, target_steps: int,
) -> TrajectoryArrays:
    """A trajectory's arrays from its metadata and its model-resolution depth ``p`` (N, h, w) float32."""
    d_max = float(meta.max_range_m)
    xy = np.stack([meta.x_m, meta.y_m], axis=-1)
    velocity = np.stack([meta.vx_mps, meta.vy_mps], axis=-1)
    heading = np.asarray(meta.heading_rad, dtype=np.float64)
    features = step_features(coordinates, normaliser, xy, heading, velocity, np.asarray(meta.goal_m),
                             walking_pace_mps(xy, meta.rate_hz))
    labels = meta.labels_mps
    targets = velocity_targets(coordinates, velocity, heading, target_steps, labels)
    world_targets = targets if coordinates == "world" else velocity_targets("world", velocity, heading, target_steps,
                                                                          labels)
    change = np.hypot(*(world_targets.astype(np.float64) - velocity).T)  # the norm is the same in any frame
    change[-1:] = 0.0  # no window ends at the last frame
    min_p = np.minimum(meta.min_depth_m / d_max, 1.0).astype(np.float32)
    return TrajectoryArrays(
        key=meta.key, p=p, features=features,
        targets_mps=targets.astype(np.float32), min_p=min_p, frame=meta.frame.astype(np.int64),
        change_mps=change.astype(np.float32),
    )


def history_indices(t: int, frames: int) -> np.ndarray:
    """(T,) frame indices of a window ending at ``t``, padded with 0 before the start."""
    return np.maximum(np.arange(t - frames + 1, t + 1), 0)


def make_window(arrays: TrajectoryArrays, t: int, frames: int) -> Window:
    """The window ending at ``t`` (see module docstring).

    Returns:
        ``depth`` (T, h, w) float32, ``pos_goal`` (T, 4) float32, ``next_depth`` (h, w) float32,
        ``velocity`` (2,) float32 = v_{t+1} (in the run's coordinates), ``min_p`` () float32 = min(p_t),
        ``velocity_change`` () float32 = ||v_{t+1} - v_t|| (m/s), ``frame`` (T+1,) int64 frame numbers of
        the inputs and the next frame.
    """
    if not 0 <= t < len(arrays.frame) - 1:
        raise IndexError(f"window end {t} outside 0..{len(arrays.frame) - 2} of {arrays.key}")
    lo = t - frames + 1
    idx = slice(lo, t + 1) if lo >= 0 else history_indices(t, frames)  # a view when no padding is needed
    return {
        "depth": arrays.p[idx],
        "pos_goal": arrays.features[idx],
        "next_depth": arrays.p[t + 1],
        "velocity": arrays.targets_mps[t],
        "min_p": arrays.min_p[t],
        "velocity_change": arrays.change_mps[t],
        "frame": np.append(arrays.frame[idx], arrays.frame[t + 1]),  # (T+1,) copy
    }


WindowRef = tuple["TrajectoryArrays", int]  # a trajectory and the frame index its window ends at


def ordered_windows(items: Iterable[tuple[TrajectoryArrays, np.ndarray]]) -> Iterator[WindowRef]:
    """Every window of every trajectory, in order (validation)."""
    for arrays, ends in items:
        for t in ends:
            yield arrays, int(t)


def _runs(ends: np.ndarray, run_length: int, rng: np.random.Generator) -> list[list[int]]:
    """A trajectory's window ends cut into runs of ``run_length`` consecutive ends, in random order.

    The first run starts at a random phase, so runs do not always begin at the same frames.
    """
    ordered = [int(t) for t in ends]
    if run_length == 1:
        rng.shuffle(ordered)
        return [[t] for t in ordered]
    first = int(rng.integers(run_length))
    runs = [ordered[:first]] if first else []
    runs += [ordered[i:i + run_length] for i in range(first, len(ordered), run_length)]
    order = rng.permutation(len(runs))
    return [runs[i] for i in order]


def pooled_windows(
    items: Iterable[tuple[TrajectoryArrays, np.ndarray]], pool: int, rng: np.random.Generator, run_length: int = 1
) -> Iterator[WindowRef]:
    """Windows in random order: runs of ``run_length`` consecutive windows, drawn from ``pool`` trajectories.

    The next run comes from a held trajectory chosen with probability proportional to its remaining
    windows; with ``run_length = 1`` every remaining window is equally likely to come next. Every
    window of every input trajectory is yielded exactly once.

    Args:
        items: (trajectory, window ends) pairs, in stream order.
        pool: trajectories held at once (memory: ``pool`` decoded trajectories).
        rng: the shuffle's random generator.
        run_length: L, consecutive windows of one pedestrian drawn together (they share frames).
    """
    held: list[tuple[TrajectoryArrays, list[list[int]], int]] = []
    stream = iter(items)
    exhausted = False
    while True:
        while not exhausted and len(held) < pool:
            nxt = next(stream, None)
            if nxt is None:
                exhausted = True
            elif len(nxt[1]):
                held.append((nxt[0], _runs(nxt[1], run_length, rng), len(nxt[1])))
        if not held:
            return
        counts = np.fromiter((left for *_, left in held), dtype=np.int64, count=len(held))
        slot = int(np.searchsorted(np.cumsum(counts), rng.integers(counts.sum()), side="right"))
        arrays, runs, left = held[slot]
        run = runs.pop()
        for t in run:
            yield arrays, t
        if runs:
            held[slot] = (arrays, runs, left - len(run))
        else:
            held.pop(slot)


def pack_batch(windows: Sequence[WindowRef], frames: int) -> Batch:
    """Stack windows into one batch that holds every distinct frame once.

    Args:
        windows: B (trajectory, end frame index) pairs.
        frames: T.

    Returns:
        ``frames`` (U, h, w) float32 distinct ``p`` frames; ``index`` (B, T) int64 and ``next_index``
        (B,) int64 into them (window ``b``'s inputs ``frames[index[b]]`` = :func:`make_window`'s
        ``depth``, its target ``frames[next_index[b]]`` = ``next_depth``); ``pos_goal`` (B, T, 4),
        ``velocity`` (B, 2), ``min_p`` (B,), ``velocity_change`` (B,) float32 and ``frame`` (B, T + 1) int64
        as in :func:`make_window`.
    """
    by_trajectory: dict[int, list[int]] = {}
    for b, (arrays, _) in enumerate(windows):
        by_trajectory.setdefault(id(arrays), []).append(b)
    steps = np.stack([history_indices(t, frames) for _, t in windows])  # (B, T) frame indices in their trajectory
    nexts = np.array([t + 1 for _, t in windows], dtype=np.int64)
    index, next_index = np.empty_like(steps), np.empty_like(nexts)
    pieces, offset = [], 0
    for rows in by_trajectory.values():
        arrays = windows[rows[0]][0]
        used = np.unique(np.concatenate([steps[rows].ravel(), nexts[rows]]))
        pieces.append(arrays.p[used])
        index[rows] = offset + np.searchsorted(used, steps[rows])
        next_index[rows] = offset + np.searchsorted(used, nexts[rows])
        offset += len(used)
    return {
        "frames": np.concatenate(pieces), "index": index, "next_index": next_index,
        "pos_goal": np.stack([a.features[s] for (a, _), s in zip(windows, steps)]),
        "velocity": np.stack([a.targets_mps[t] for a, t in windows]),
        "min_p": np.array([a.min_p[t] for a, t in windows], dtype=np.float32),
        "velocity_change": np.array([a.change_mps[t] for a, t in windows], dtype=np.float32),
        "frame": np.stack([np.append(a.frame[s], a.frame[t + 1]) for (a, t), s in zip(windows, steps)]),
    }


def batches(windows: Iterable[WindowRef], frames: int, batch_size: int, drop_last: bool) -> Iterator[Batch]:
    """Consecutive groups of ``batch_size`` windows, packed (the last partial one kept unless ``drop_last``)."""
    group: list[WindowRef] = []
    for window in windows:
        group.append(window)
        if len(group) == batch_size:
            yield pack_batch(group, frames)
            group = []
    if group and not drop_last:
        yield pack_batch(group, frames)
