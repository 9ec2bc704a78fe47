"""Ground-truth replay of a scene's pedestrians on the frame grid (non-reactive, as the factory poses them)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from evaluate.types import CrowdFrame
from factory.sources.population import PosedTrack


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
