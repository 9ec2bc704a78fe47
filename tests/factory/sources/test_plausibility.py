"""Tracks that cannot be real are dropped and counted, or the scene refused past a threshold."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from common.errors import ConfigError, InputFileError
from common.schemas import to_typed
from factory.sources.plausibility import RULES, PlausibilityRules, drop_implausible, judge, outside_distance_m
from factory.sources.tracks import NO_GROUP, Track, TrackSet, finite_difference_velocities

RULES_DEFAULT = PlausibilityRules()
BOUNDS = (-10.0, 10.0, -10.0, 10.0)


def track(ped_id: int, xy: list[tuple[float, float]], dt_s: float = 0.4, group_id: int = NO_GROUP) -> Track:
    times = np.arange(len(xy)) * dt_s
    positions = np.asarray(xy, dtype=np.float64)
    return Track(ped_id, times, positions, finite_difference_velocities(times, positions), positions[-1].copy(),
                 group_id=group_id)


WALK = [(0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (1.5, 0.1)]  # 1.25 m/s


@pytest.mark.parametrize(
    ("xy", "dt_s", "rule", "detail"),
    [
        (WALK, 0.4, None, None),
        ([(0.0, 0.0), (1e9, 0.0), (1.0, 0.0)], 0.4, "implausible_speed", "step of 2.5e+09 m/s at t = 0 s"),
        ([(0.0, 0.0), (3.2, 0.0), (6.4, 0.0)], 0.4, "implausible_speed", "step of 8 m/s"),
        ([(0.0, 0.0), (9.0, 0.0)], 4.0, None, None),  # a long, slow step between two spline knots
        ([(0.0, 0.0), (12.0, 12.0), (0.0, 0.0)], 10.0, "implausible_step", "17 m between t = 0 s and 10 s"),
        ([(9.0, 0.0), (13.0, 0.0)], 10.0, None, None),  # 3 m outside: kept (and counted by the walkway check)
        ([(9.0, 0.0), (16.0, 0.0)], 10.0, "far_outside_bounds", "(16, 0) m at t = 10 s is 6 m outside"),
    ],
    ids=["walk", "one-row-1e9", "too-fast", "slow-long-step", "teleport", "slightly-out", "far-out"],
)
def test_rules(xy, dt_s: float, rule: str | None, detail: str | None) -> None:
    verdict = judge(track(7, xy, dt_s), RULES_DEFAULT, BOUNDS)
    assert (verdict.rule if verdict else None) == rule
    if detail:
        assert detail in verdict.detail and verdict.ped_id == 7


def test_velocity_columns_count_too() -> None:
    bad = track(3, WALK)
    bad.velocities_mps[2] = [0.0, 9.0]  # a file's own velocity column, e.g. BIWI obsmat
    verdict = judge(bad, RULES_DEFAULT, None)
    assert verdict.rule == "implausible_speed" and verdict.detail.startswith("velocity of 9 m/s at t = 0.8 s")


def test_outside_needs_given_bounds_and_measures_distance() -> None:
    assert judge(track(1, [(100.0, 0.0), (100.5, 0.0)]), RULES_DEFAULT, None) is None
    np.testing.assert_allclose(outside_distance_m(np.array([[0, 0], [13, 14], [-12, 0.0]]), BOUNDS), [0, 5, 2])


def test_dropped_tracks_are_counted_and_groups_follow(caplog: pytest.LogCaptureFixture) -> None:
    tracks = [track(p, [(x + p * 0.01, y) for x, y in WALK], group_id=1 if p in (1, 2) else NO_GROUP)
              for p in range(1, 41)]
    tracks[1] = track(2, [(0.0, 0.0), (1e9, 0.0)], group_id=1)  # the only companion of pedestrian 1
    track_set = TrackSet(tuple(tracks), {"one_observation": 3}, groups=((1, 2),))
    with caplog.at_level(logging.WARNING):
        kept = drop_implausible(track_set, RULES_DEFAULT, BOUNDS, "obs.txt")
    assert [t.ped_id for t in kept.tracks] == [1] + list(range(3, 41))
    assert kept.skipped == {"one_observation": 3, "implausible_speed": 1, "implausible_step": 0,
                            "far_outside_bounds": 0}
    assert kept.groups == () and kept.tracks[0].group_id == NO_GROUP
    assert "obs.txt: pedestrian 2 dropped (implausible_speed): step of 2.5e+09 m/s" in caplog.text
    clean = drop_implausible(TrackSet(tuple(tracks[:1]), {}), RULES_DEFAULT, BOUNDS, "obs.txt")
    assert clean.skipped == dict.fromkeys(RULES, 0)


def test_past_the_threshold_the_scene_is_refused() -> None:
    tracks = tuple(track(p, [(0.0, 0.0), (1e9, 0.0)] if p <= 3 else WALK) for p in range(1, 41))
    with pytest.raises(InputFileError) as caught:
        drop_implausible(TrackSet(tracks, {}), RULES_DEFAULT, BOUNDS, "obs.txt")
    assert str(caught.value) == (
        "obs.txt: 3 of 40 tracks (7.5%) cannot be real (implausible_speed 3; first: pedestrian 1, step of 2.5e+09 "
        "m/s at t = 0 s (scene.plausibility.max_speed_mps = 7)), more than scene.plausibility.max_dropped_fraction = "
        "0.05: check the file, its frame rate (scene.source.video_fps), the homography and the bounds")
    loose = PlausibilityRules(max_dropped_fraction=0.1)
    assert len(drop_implausible(TrackSet(tracks, {}), loose, BOUNDS, "obs.txt").tracks) == 37


def test_bad_rule_settings_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"^config 'scene.plausibility.max_speed_mps': must be > 0, got -1$"):
        to_typed(PlausibilityRules, {"max_speed_mps": -1.0}, "scene.plausibility")
    with pytest.raises(ConfigError, match=r"^config 'scene.plausibility.max_dropped_fraction': must be in \[0, 1\]"):
        to_typed(PlausibilityRules, {"max_dropped_fraction": 2.0}, "scene.plausibility")
