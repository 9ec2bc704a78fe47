"""Ground-truth replay of a scene's pedestrians on the frame grid (non-reactive, as the factory poses them)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from factory.render.world import HumanPose
from factory.sources.population import PosedTrack


@dataclass(frozen=True)
class CrowdFrame:
    """The replayed pedestrians present at one frame (the evaluated one excluded).

    Attributes:
        keys: (M,) body keys.
        positions_m: (M, 2) metres; velocities_mps: (M, 2) m/s; headings_rad: (M,).
        group_ids: (M,) int, -1 = alone.
        gait_phase_rad: (M,); walking: (M,) bool.
    """

    keys: tuple[str, ...]
    positions_m: np.ndarray
    velocities_mps: np.ndarray
    headings_rad: np.ndarray
    group_ids: np.ndarray
    gait_phase_rad: np.ndarray
    walking: np.ndarray

    def poses(self) -> dict[str, HumanPose]:
        """Body poses for :meth:`World.set_humans`."""
        return {
            key: HumanPose(float(x), float(y), float(h), float(g), bool(w))
            for key, (x, y), h, g, w in zip(
                self.keys, self.positions_m, self.headings_rad, self.gait_phase_rad, self.walking
            )
        }


class CrowdReplay:
    """Ground-truth replay of a scene's pedestrians on the frame grid."""

    def __init__(self, population: Sequence[PosedTrack]) -> None:
        self.population = tuple(population)
        self._first = np.array([p.first_frame for p in self.population], dtype=np.int64)
        self._last = np.array([p.last_frame for p in self.population], dtype=np.int64)

    def at(self, frame: int, exclude: str | None = None) -> CrowdFrame:
        """Everyone present at ``frame`` except ``exclude``, in population order."""
        present = [
            self.population[i] for i in np.flatnonzero((self._first <= frame) & (self._last >= frame))
            if self.population[i].key != exclude
        ]
        local = [frame - p.first_frame for p in present]
        if not present:
            empty = np.zeros((0, 2))
            return CrowdFrame((), empty, empty, np.zeros(0), np.zeros(0, np.int64), np.zeros(0), np.zeros(0, bool))
        return CrowdFrame(
            keys=tuple(p.key for p in present),
            positions_m=np.array([p.track.positions_m[i] for p, i in zip(present, local)]),
            velocities_mps=np.array([p.track.velocities_mps[i] for p, i in zip(present, local)]),
            headings_rad=np.array([p.headings_rad[i] for p, i in zip(present, local)]),
            group_ids=np.array([p.track.group_id for p in present], dtype=np.int64),
            gait_phase_rad=np.array([p.gait_phase_rad[i] for p, i in zip(present, local)]),
            walking=np.array([p.walking[i] for p, i in zip(present, local)], dtype=bool),
        )
