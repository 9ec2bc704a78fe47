"""Work units: deterministic blocks of recorded pedestrians, dispatched longest first."""

from __future__ import annotations

import numpy as np

from factory.render.humans import HumansConfig
from factory.run.units import longest_first, plan_units
from factory.sources.population import pose_track
from factory.sources.tracks import Track


def _posed(ped_id: int, first_frame: int, n_frames: int):
    frames = np.arange(first_frame, first_frame + n_frames)
    positions = np.stack([frames * 0.1, np.zeros(n_frames)], axis=1)
    track = Track(ped_id, frames / 10.0, positions, np.tile([1.0, 0.0], (n_frames, 1)), positions[-1], frames=frames)
    return pose_track(f"s_real_{ped_id:06d}", track, HumansConfig(), "train")


def test_units_are_blocks_in_order_with_their_frame_spans() -> None:
    recorded = [_posed(i, first_frame=10 * i, n_frames=5 + i) for i in range(7)]
    units = plan_units(recorded, unit_size=3)
    assert [u.keys for u in units] == [tuple(t.key for t in recorded[s:s + 3]) for s in (0, 3, 6)]
    assert [(u.first_frame, u.last_frame, u.n_frames) for u in units] == [(0, 26, 18), (30, 59, 27), (60, 70, 11)]


def test_longest_units_are_dispatched_first_ties_by_index() -> None:
    recorded = [_posed(i, 0, n) for i, n in enumerate([5, 9, 5, 9, 2, 2])]
    units = plan_units(recorded, unit_size=1)
    assert [u.index for u in longest_first(units)] == [1, 3, 0, 2, 4, 5]
    assert sorted(longest_first(units), key=lambda u: u.index) == units
