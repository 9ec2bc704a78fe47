"""Resampling onto the factory grid, headings and walked distance."""

from __future__ import annotations

import numpy as np
import pytest

from common.geometry import distance_walked_m
from factory.sources.registry import load_scene_tracks
from factory.sources.tracks import (
    Track,
    TrackSet,
    finite_difference_velocities,
    grid_frames,
    headings_rad,
    resample,
    resample_tracks,
)


def make_track(times_s, positions_m, **kwargs) -> Track:
    times_s = np.asarray(times_s, dtype=np.float64)
    positions_m = np.asarray(positions_m, dtype=np.float64)
    return Track(
        ped_id=kwargs.pop("ped_id", 7),
        times_s=times_s,
        positions_m=positions_m,
        velocities_mps=finite_difference_velocities(times_s, positions_m),
        goal_m=positions_m[-1].copy(),
        **kwargs,
    )


def test_resample_real_tracks_never_extrapolates(data_root, scene_cfg) -> None:
    raw = load_scene_tracks(scene_cfg("hotel"), data_root)  # hotel frames 1, 11, ...: off the grid
    resampled = resample_tracks(raw, 10.0)
    assert resampled.skipped == {"one_observation": 1, "too_short": 0}
    by_id = {t.ped_id: t for t in raw.tracks}
    for track in resampled.tracks:
        source = by_id[track.ped_id]
        assert source.times_s[0] - 1e-9 <= track.times_s[0] < source.times_s[0] + 0.1
        assert source.times_s[-1] - 0.1 < track.times_s[-1] <= source.times_s[-1] + 1e-9
        assert np.array_equal(np.diff(track.frames), np.ones(len(track) - 1, dtype=np.int64))
        np.testing.assert_array_equal(track.times_s, track.frames / 10.0)
        np.testing.assert_allclose(np.diff(track.times_s), 0.1)


def test_grid_is_global_and_exact() -> None:
    track = resample(make_track([0.05, 0.45, 0.85], [[0, 0], [1, 0], [2, 0]]), 10.0)
    np.testing.assert_array_equal(track.frames, np.arange(1, 9))
    assert track.frames.dtype == np.int64
    np.testing.assert_array_equal(track.times_s, np.arange(1, 9) / 10.0)
    np.testing.assert_allclose(track.positions_m[:, 0], (track.times_s - 0.05) / 0.4)  # straight line stays straight
    np.testing.assert_allclose(track.velocities_mps, [[2.5, 0.0]] * 8)


def test_grid_keeps_endpoints_lost_to_float_rounding() -> None:
    assert 62 / 15 * 7.5 > 31 and 410 / 25 * 7.5 < 123  # the float rounding this guards against
    np.testing.assert_array_equal(grid_frames(62 / 15, 410 / 25, 7.5), np.arange(31, 124))


def test_too_short_returns_none_and_is_counted() -> None:
    short = make_track([0.01, 0.09], [[0, 0], [0.1, 0]])  # no grid frame inside
    single = make_track([0.05, 0.15], [[0, 0], [0.1, 0]])  # only frame 1
    assert resample(short, 10.0) is None and resample(single, 10.0) is None
    ok = make_track([0.0, 0.4], [[0, 0], [0.5, 0]], ped_id=8)
    result = resample_tracks(TrackSet(tracks=(short, ok), skipped={"one_observation": 2}), 10.0)
    assert [t.ped_id for t in result.tracks] == [8]
    assert result.skipped == {"one_observation": 2, "too_short": 1}


def test_resample_keeps_identity_fields() -> None:
    track = make_track([0.0, 0.4, 0.8], [[0, 0], [1, 0], [1, 1]], ped_id=42, group_id=40, source="synthetic")
    out = resample(track, 10.0)
    assert (out.ped_id, out.group_id, out.source) == (42, 40, "synthetic")
    np.testing.assert_array_equal(out.goal_m, [1.0, 1.0])
    np.testing.assert_allclose(out.positions_m[[0, 4, 8]], track.positions_m)  # passes the observations


def test_resample_does_not_overshoot_a_sudden_stop() -> None:
    # Walk at 2.5 m/s then stand: a cubic spline would swing past x = 2 and back.
    times = np.arange(6) * 0.4
    track = make_track(times, np.column_stack([[0, 1, 2, 2, 2, 2], np.zeros(6)]))
    x = resample(track, 10.0).positions_m[:, 0]
    assert x.max() <= 2.0 + 1e-12 and x.min() >= -1e-12
    assert np.all(np.diff(x) >= -1e-12)  # monotone data stay monotone


def test_resampled_velocities_match_positions() -> None:
    times = np.array([0.0, 0.4, 0.8, 1.2, 1.6])
    track = make_track(times, np.column_stack([np.sin(times), np.cos(times)]))
    out = resample(track, 10.0)
    np.testing.assert_allclose(out.velocities_mps, np.gradient(out.positions_m, 0.1, axis=0))
    np.testing.assert_allclose(np.hypot(*out.velocities_mps.T), 1.0, atol=0.05)  # unit circle


def test_resample_rejects_bad_rate() -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        resample(make_track([0, 1], [[0, 0], [1, 0]]), 0.0)


def test_headings_hold_while_standing_and_backfill() -> None:
    v = np.array([[0, 0], [0.01, 0], [0, 1], [0, 0], [-1, 0], [0.05, 0.05]], dtype=float)
    np.testing.assert_allclose(headings_rad(v, 0.1), [np.pi / 2, np.pi / 2, np.pi / 2, np.pi / 2, np.pi, np.pi])
    assert headings_rad(v, 0.1).dtype == np.float64


def test_headings_all_standing_and_threshold_inclusive() -> None:
    np.testing.assert_array_equal(headings_rad(np.zeros((3, 2)), 0.1), np.zeros(3))
    np.testing.assert_allclose(headings_rad(np.array([[0.0, -0.1]]), 0.1), [-np.pi / 2])


def test_distance_walked() -> None:
    np.testing.assert_allclose(distance_walked_m([[0, 0], [3, 4], [3, 4], [3, 7]]), [0, 5, 5, 8])
    np.testing.assert_array_equal(distance_walked_m(np.zeros((1, 2))), [0.0])


def test_finite_differences_are_central_inside() -> None:
    times = np.array([0.0, 0.5, 1.0, 2.0])
    positions = np.column_stack([times**2, -times])
    v = finite_difference_velocities(times, positions)
    np.testing.assert_allclose(v[1:3, 0], 2 * times[1:3])  # exact for a parabola, even unevenly spaced
    np.testing.assert_allclose(v[:, 1], -1.0)
