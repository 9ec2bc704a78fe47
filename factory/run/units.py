"""Deterministic work units: blocks of recorded pedestrians, the grain of parallelism and resume.

A unit renders the frames of its own pedestrians only, but the world it renders contains every
pedestrian present at each frame, so a unit's output does not depend on which worker runs it,
nor on what other units exist.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from factory.sources.population import PosedTrack


@dataclass(frozen=True)
class WorkUnit:
    """Attributes:
    index: position in the run (names the unit's partial output).
    keys: sample keys of the pedestrians this unit records, in output order.
    first_frame / last_frame: frame span covering them (inclusive).
    n_frames: frames this unit renders (sum of its trajectories' lengths).
    """

    index: int
    keys: tuple[str, ...]
    first_frame: int
    last_frame: int
    n_frames: int

    def describe(self) -> str:
        return f"unit {self.index} ({len(self.keys)} pedestrians: {self.keys[0]} .. {self.keys[-1]})"


def plan_units(recorded: Sequence[PosedTrack], unit_size: int) -> list[WorkUnit]:
    """Split recorded pedestrians (in their given order) into blocks of ``unit_size``.

    Consecutive pedestrians by id tend to overlap in time, so a block's frame span stays short.
    """
    units = []
    for start in range(0, len(recorded), unit_size):
        block = recorded[start : start + unit_size]
        units.append(
            WorkUnit(
                index=len(units),
                keys=tuple(t.key for t in block),
                first_frame=min(t.first_frame for t in block),
                last_frame=max(t.last_frame for t in block),
                n_frames=sum(len(t.track) for t in block),
            )
        )
    return units


def longest_first(units: Sequence[WorkUnit]) -> list[WorkUnit]:
    """Units in dispatch order for a pool: most frames first (ties by index), so the run does not end
    with one worker rendering a long unit while the others idle. Output bytes do not depend on it:
    shards are assembled in unit index order."""
    return sorted(units, key=lambda u: (-u.n_frames, u.index))
