"""Tracks that cannot be real: the plausibility rules a scene's tracks pass before anything is rendered.

A mistyped row (``x = 1e9``), a wrong frame rate or a re-used id makes a track no pedestrian could
walk. Such a track is dropped, counted under its rule in ``TrackSet.skipped`` (and so in the run
summary and the manifest's ``skipped``) and named in a warning; it is never written. Past
``max_dropped_fraction`` of a scene's tracks the data or the scene's settings are wrong, and the
scene is refused. Each track is judged on its raw observations (the dataset's own rate), by the
first rule it breaks:

========================  =====================================================================
``implausible_speed``     a step between consecutive observations faster than ``max_speed_mps``,
                          or a velocity (the file's own column, or the finite differences) faster
``implausible_step``      two consecutive observations more than ``max_step_m`` apart, at any
                          time gap (a teleport, or one id used for two people)
``far_outside_bounds``    a position more than ``max_outside_m`` outside the scene bounds (only
                          where the bounds are given: by ``map.png`` or ``scene.bounds_m``)
========================  =====================================================================

The defaults pass every track of hotel, eth and zara01 (fastest step 4.6 m/s, a runner in eth;
longest step 6.75 m, 4.2 s between two zara01 spline control points; nothing outside the bounds).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Final

import numpy as np

from common.errors import ConfigError, InputFileError
from factory.sources.parsing import regroup
from factory.sources.tracks import Track, TrackSet

log = logging.getLogger(__name__)

Bounds = tuple[float, float, float, float]  # (xmin, xmax, ymin, ymax), world metres
RULES: Final = ("implausible_speed", "implausible_step", "far_outside_bounds")  # skipped-count keys
_NAMED_DROPS: Final = 5  # drops named one by one in the log; the rest are counted


@dataclass
class PlausibilityRules:  # not frozen: a node of SceneConfig, which Hydra builds from the class
    """``scene.plausibility``: what a real pedestrian track cannot do.

    Attributes:
        max_speed_mps: fastest speed between two observations, m/s (7: a fast run; the fastest BIWI
            step is 4.6 m/s, world-class sprinters reach 12).
        max_step_m: farthest distance between two consecutive observations, metres, at any time gap.
        max_outside_m: farthest a position may lie outside the scene bounds, metres.
        max_dropped_fraction: the scene is refused when a larger fraction of its tracks is dropped.
    """

    max_speed_mps: float = 7.0
    max_step_m: float = 15.0
    max_outside_m: float = 5.0
    max_dropped_fraction: float = 0.05

    def __post_init__(self) -> None:
        for name in ("max_speed_mps", "max_step_m", "max_outside_m"):
            if not getattr(self, name) > 0:
                raise ConfigError(name, f"must be > 0, got {getattr(self, name):g}")
        if not 0 <= self.max_dropped_fraction <= 1:
            raise ConfigError("max_dropped_fraction", f"must be in [0, 1], got {self.max_dropped_fraction:g}")


@dataclass(frozen=True)
class Verdict:
    """Why one track was dropped: its ``rule`` (a :data:`RULES` key) and the evidence, for messages."""

    ped_id: int
    rule: str
    detail: str


def judge(track: Track, rules: PlausibilityRules, bounds_m: Bounds | None) -> Verdict | None:
    """The first rule ``track`` breaks (module docstring), or ``None`` for a plausible track."""
    steps_m = np.hypot(*np.diff(track.positions_m, axis=0).T)
    step_speeds = steps_m / np.diff(track.times_s)
    speeds = np.concatenate([step_speeds, np.hypot(*track.velocities_mps.T)])
    fastest = int(np.argmax(speeds))
    if speeds[fastest] > rules.max_speed_mps:
        is_step = fastest < len(step_speeds)
        i, what = (fastest, "step") if is_step else (fastest - len(step_speeds), "velocity")
        return Verdict(track.ped_id, "implausible_speed", f"{what} of {speeds[fastest]:.3g} m/s at t = "
                       f"{track.times_s[i]:.6g} s (scene.plausibility.max_speed_mps = {rules.max_speed_mps:g})")
    longest = int(np.argmax(steps_m))
    if steps_m[longest] > rules.max_step_m:
        return Verdict(track.ped_id, "implausible_step", f"{steps_m[longest]:.3g} m between t = "
                       f"{track.times_s[longest]:.6g} s and {track.times_s[longest + 1]:.6g} s "
                       f"(scene.plausibility.max_step_m = {rules.max_step_m:g})")
    if bounds_m is not None:
        outside = outside_distance_m(track.positions_m, bounds_m)
        farthest = int(np.argmax(outside))
        if outside[farthest] > rules.max_outside_m:
            x, y = track.positions_m[farthest]
            return Verdict(track.ped_id, "far_outside_bounds", f"({x:.4g}, {y:.4g}) m at t = "
                           f"{track.times_s[farthest]:.6g} s is {outside[farthest]:.3g} m outside the scene bounds "
                           f"(scene.plausibility.max_outside_m = {rules.max_outside_m:g})")
    return None


def outside_distance_m(xy_m: np.ndarray, bounds_m: Bounds) -> np.ndarray:
    """How far each point lies outside ``bounds_m`` (0 inside): (N, 2) metres -> (N,) metres."""
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    xmin, xmax, ymin, ymax = bounds_m
    dx = np.maximum.reduce([xmin - xy[:, 0], xy[:, 0] - xmax, np.zeros(len(xy))])
    dy = np.maximum.reduce([ymin - xy[:, 1], xy[:, 1] - ymax, np.zeros(len(xy))])
    return np.hypot(dx, dy)


def drop_implausible(
    track_set: TrackSet, rules: PlausibilityRules, bounds_m: Bounds | None, source: str | Path
) -> TrackSet:
    """Drop and count the tracks that break a rule; refuse the scene past ``max_dropped_fraction``.

    Args:
        track_set: a reader's tracks (raw observations).
        rules: ``scene.plausibility``.
        bounds_m: the scene bounds where they are given (map or ``scene.bounds_m``), else ``None``.
        source: the annotation file (named in messages).

    Returns:
        The plausible tracks, groups restricted to them, ``skipped`` with a count per rule
        (:data:`RULES`, 0 where none).

    Raises:
        InputFileError: more than ``max_dropped_fraction`` of the tracks broke a rule.
    """
    verdicts = [v for v in (judge(t, rules, bounds_m) for t in track_set.tracks) if v is not None]
    skipped = dict(track_set.skipped)
    for rule in RULES:
        skipped[rule] = skipped.get(rule, 0) + sum(v.rule == rule for v in verdicts)
    if not verdicts:
        return replace(track_set, skipped=skipped)
    total = len(track_set.tracks)
    counts = ", ".join(f"{rule} {sum(v.rule == rule for v in verdicts)}" for rule in RULES
                       if any(v.rule == rule for v in verdicts))
    if len(verdicts) > rules.max_dropped_fraction * total:
        first = verdicts[0]
        raise InputFileError(source, f"{len(verdicts)} of {total} tracks ({len(verdicts) / total:.1%}) cannot be "
                             f"real ({counts}; first: pedestrian {first.ped_id}, {first.detail}), more than "
                             f"scene.plausibility.max_dropped_fraction = {rules.max_dropped_fraction:g}: check the "
                             "file, its frame rate (scene.source.video_fps), the homography and the bounds")
    for verdict in verdicts[:_NAMED_DROPS]:
        log.warning("%s: pedestrian %d dropped (%s): %s", source, verdict.ped_id, verdict.rule, verdict.detail)
    log.warning("%s: %d of %d tracks dropped as implausible (%s)", source, len(verdicts), total, counts)
    dropped = {v.ped_id for v in verdicts}
    tracks, groups = regroup([t for t in track_set.tracks if t.ped_id not in dropped], track_set.groups)
    return replace(track_set, tracks=tuple(tracks), skipped=skipped, groups=groups)
