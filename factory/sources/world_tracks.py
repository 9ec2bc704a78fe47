"""Metric tracks shipped beside pixel annotations, checked against the converted ones at scene build.

UCY collections often add world-coordinate ``.txt`` files (``frame id x y``, metres) to the
``.vsp`` splines; set ``scene.source.world_tracks`` to one and the scene build compares it with
the tracks the reader made through ``H.txt``: each of its rows is matched by pedestrian id (the
1-based spline index, as those files number them) and time (``frame / frame rate of the source``)
to the converted track, whose raw observations are interpolated *linearly* in time (how those
files sample the splines). Rows whose id has no track, or whose time lies outside the track, are
counted as unmatched.

``scene.source.world_tracks_frame`` says what the file is:

- ``same`` (default): the same world frame; the worst distance must be at most
  ``scene.source.world_tracks_tolerance_m``.
- ``other``: another calibration of the same place (the common trajectory-prediction copies of
  zara01 are an affine map of ours, scale 0.81 x 1.10); only the best affine map between the two
  is checked: it must fit within the tolerance and keep the handedness.

Either way a file that is a **mirror image** of the converted tracks (the best affine map between
them has a negative determinant) is refused: one of the two conventions is wrong.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np

from common.errors import ConfigError, InputFileError
from factory.sources.parsing import integer_ids, read_table, resolve_input
from factory.sources.tracks import TrackSet

if TYPE_CHECKING:
    from factory.config import SceneConfig

log = logging.getLogger(__name__)

WORLD_COLUMNS: Final = 4  # frame id x y
WORLD_FRAMES: Final = ("same", "other")
TIME_MATCH_S: Final = 1e-6  # a row's time inside a track's span up to float rounding


@dataclass(frozen=True)
class Agreement:
    """How a world-track file compares with the converted tracks.

    Attributes:
        matched: rows compared; unmatched: rows without a track at their id and time.
        worst_m, median_m: distance between the file's position and the converted one, metres.
        worst_at: (ped id, t_s) of the worst row.
        fit_det: determinant of the linear part of the best affine map converted -> file.
        fit_worst_m: worst residual of that map, metres.
    """

    matched: int
    unmatched: int
    worst_m: float
    median_m: float
    worst_at: tuple[int, float]
    fit_det: float
    fit_worst_m: float

    def summary(self) -> str:
        ped, t_s = self.worst_at
        return (f"{self.matched} rows matched ({self.unmatched} unmatched): worst {self.worst_m:.3g} m "
                f"(pedestrian {ped} at t = {t_s:.6g} s), median {self.median_m:.3g} m; best affine map: "
                f"determinant {self.fit_det:.3g}, worst residual {self.fit_worst_m:.3g} m")


def compare_world_tracks(path: Path, tracks: TrackSet, frame_rate_hz: float) -> Agreement:
    """Match every row of a ``frame id x y`` file to the converted tracks (module docstring).

    Raises:
        InputFileError: the file is missing or malformed, or fewer than three of its rows match a
            track (ids or frame rate do not correspond).
    """
    values, lines = read_table(path, WORLD_COLUMNS)
    ids = integer_ids(path, values[:, 1], lines)
    times_s = values[:, 0] / frame_rate_hz
    by_id = {t.ped_id: t for t in tracks.tracks}
    ours, theirs, where = [], [], []
    for ped_id in np.unique(ids):
        track = by_id.get(int(ped_id))
        if track is None:
            continue
        rows = np.flatnonzero(ids == ped_id)
        t = times_s[rows]
        inside = (t >= track.times_s[0] - TIME_MATCH_S) & (t <= track.times_s[-1] + TIME_MATCH_S)
        t = np.clip(t[inside], track.times_s[0], track.times_s[-1])
        ours.append(np.column_stack([np.interp(t, track.times_s, track.positions_m[:, k]) for k in (0, 1)]))
        theirs.append(values[rows[inside]][:, 2:4])
        where += [(int(ped_id), float(v)) for v in t]
    matched = sum(len(o) for o in ours)
    if matched < 3:
        raise InputFileError(path, f"only {matched} of its {len(values)} rows match a converted track by pedestrian id "
                             f"and time (frame / {frame_rate_hz:g} fps): ids or frame rate do not correspond")
    a, b = np.vstack(ours), np.vstack(theirs)
    errors = np.hypot(*(a - b).T)
    design = np.column_stack([a, np.ones(len(a))])
    coef = np.linalg.lstsq(design, b, rcond=None)[0]  # (3, 2): b ~ design @ coef
    worst = int(np.argmax(errors))
    return Agreement(
        matched=matched, unmatched=len(values) - matched, worst_m=float(errors[worst]),
        median_m=float(np.median(errors)), worst_at=where[worst], fit_det=float(np.linalg.det(coef[:2])),
        fit_worst_m=float(np.hypot(*(design @ coef - b).T).max()),
    )


def check_world_tracks(scene_cfg: SceneConfig, data_root: Path, tracks: TrackSet) -> Agreement | None:
    """Compare ``scene.source.world_tracks`` (if set) with the converted tracks; refuse a mirror or a mismatch.

    Returns:
        The agreement (also logged), or ``None`` when the scene has no world-track file.

    Raises:
        ConfigError: a bad ``world_tracks_frame`` or tolerance, or a source without a frame rate.
        InputFileError: the file is a mirror image of the converted tracks, or disagrees with them.
    """
    source = scene_cfg.source
    if not source.world_tracks:
        return None
    frame = source.world_tracks_frame
    if frame not in WORLD_FRAMES:
        raise ConfigError("scene.source.world_tracks_frame", f"must be {' or '.join(WORLD_FRAMES)}, got {frame!r}")
    tolerance = float(source.world_tracks_tolerance_m)
    if not tolerance > 0:
        raise ConfigError("scene.source.world_tracks_tolerance_m", f"must be > 0, got {tolerance:g}")
    if tracks.frame_rate_hz is None:
        raise ConfigError("scene.source.world_tracks", f"source type {source.type} has no frame numbers to match")
    path = resolve_input(data_root, source.world_tracks, "scene.source.world_tracks")
    agreement = compare_world_tracks(path, tracks, tracks.frame_rate_hz)
    if agreement.fit_det < 0:
        raise InputFileError(path, f"is a mirror image of the tracks converted through the homography ({agreement.summary()}"
                             "): one of the two conventions is wrong; the converted tracks pass the handedness check "
                             "unless scene.accept_mirrored is set, so check how this file was made")
    problem = _disagreement(agreement, frame, tolerance)
    if problem:
        raise InputFileError(path, f"{problem} ({agreement.summary()})")
    log.info("scene %s: world tracks %s (%s frame) agree with the converted tracks: %s", scene_cfg.name,
             source.world_tracks, frame, agreement.summary())
    return agreement


def _disagreement(agreement: Agreement, frame: str, tolerance_m: float) -> str | None:
    """Why the agreement fails ``frame``'s rule (module docstring), or ``None``."""
    fits = agreement.fit_worst_m <= tolerance_m
    if frame == "same" and agreement.worst_m > tolerance_m:
        hint = ("they agree after an affine map with the same handedness: the file is in another world frame "
                "(set scene.source.world_tracks_frame=other)" if fits else "the tracks do not correspond")
        return (f"differs from the converted tracks by up to {agreement.worst_m:.3g} m, more than "
                f"scene.source.world_tracks_tolerance_m = {tolerance_m:g}: {hint}")
    if frame == "other" and not fits:
        return (f"is not an affine map of the converted tracks within scene.source.world_tracks_tolerance_m = "
                f"{tolerance_m:g}: the tracks do not correspond")
    return None
