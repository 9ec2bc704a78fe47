"""Everyone who walks in a factory world, posed on the frame grid.

A :class:`PosedTrack` is a resampled :class:`~factory.sources.tracks.Track` plus what the renderer needs
at every frame (heading, gait phase) and what the writer records (split). Building these once in
the main process keeps the workers' per-frame loop to indexing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from common.geometry import distance_walked_m
from common.hashing import unit_hash
from factory.render.humans import HumansConfig, gait_phase_rad
from factory.sources.tracks import Track, headings_rad


@dataclass(frozen=True)
class PosedTrack:
    """One pedestrian on the frame grid.

    Attributes:
        key: sample key ``<scene>_<source>_<ped_id:06d>`` (also the body key in the World).
        track: the resampled track (``frames`` set, consecutive).
        headings_rad: (N,) body yaw, world frame.
        gait_phase_rad: (N,) walking-cycle phase (advances with distance walked).
        walking: (N,) bool, False while standing (gait frozen).
        split: ``"train"`` or ``"test"``.
        outcome: ``"replayed"`` for real tracks, ``"goal"``/``"timeout"`` for synthetic agents.
    """

    key: str
    track: Track
    headings_rad: np.ndarray
    gait_phase_rad: np.ndarray
    walking: np.ndarray
    split: str
    outcome: str = "replayed"

    @property
    def first_frame(self) -> int:
        return int(self.track.frames[0])

    @property
    def last_frame(self) -> int:
        return int(self.track.frames[-1])


def split_of(scene: str, source: str, ped_id: int, seed: int, test_fraction: float) -> str:
    """Assign a trajectory to ``train`` or ``test`` by a seeded hash of (scene, source, id).

    The assignment depends on nothing else, so it never changes when more data is added.
    """
    return "test" if unit_hash(f"{seed}/{scene}/{source}/{ped_id}") < test_fraction else "train"


def gait_offset_rad(key: str) -> float:
    """A fixed per-pedestrian gait phase offset in [0, 2 pi) from its key, so companions don't march in step."""
    return 2.0 * np.pi * unit_hash(f"gait/{key}")


def pose_track(
    key: str, track: Track, humans: HumansConfig, split: str, outcome: str = "replayed"
) -> PosedTrack:
    """Compute headings and gait phase of a resampled track (``humans``: standing speed, stride length)."""
    speeds = np.linalg.norm(track.velocities_mps, axis=1)
    return PosedTrack(
        key=key,
        track=track,
        headings_rad=headings_rad(track.velocities_mps, humans.standing_speed_mps),
        gait_phase_rad=np.mod(
            gait_offset_rad(key) + gait_phase_rad(distance_walked_m(track.positions_m), humans.stride_length_m),
            2.0 * np.pi,
        ),
        walking=speeds >= humans.standing_speed_mps,
        split=split,
        outcome=outcome,
    )


def max_concurrent(tracks: Sequence[PosedTrack]) -> int:
    """Largest number of pedestrians present at the same frame (sizes the body pool)."""
    if not tracks:
        return 0
    events = np.concatenate(
        [np.stack([[t.first_frame, 1], [t.last_frame + 1, -1]]) for t in tracks]
    )
    order = np.lexsort((events[:, 1], events[:, 0]))
    return int(np.cumsum(events[order, 1]).max())
