"""World-frame pedestrian tracks, the one type every track source produces.

A :class:`Track` holds one pedestrian's raw observations (dataset rate); :func:`resample`
turns it into the factory's fixed-rate grid (default 10 Hz), by interpolation only.
:func:`headings_rad` gives what the animated bodies need for their yaw (their gait phase comes from
``common.geometry.distance_walked_m``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Final

import numpy as np
from scipy.interpolate import PchipInterpolator

NO_GROUP: Final = -1  # group_id of a pedestrian walking alone (or with unknown group)
# Float rounding of frame / fps (~1e-13 frames); far below any real time offset.
GRID_TOLERANCE_FRAMES: Final = 1e-6


@dataclass(frozen=True)
class Track:
    """One pedestrian's trajectory in world metres.

    Attributes:
        ped_id: identifier, unique within (scene, source).
        times_s: (N,) float64 seconds, strictly increasing.
        positions_m: (N, 2) float64 world (x, y) metres.
        velocities_mps: (N, 2) float64 world (vx, vy) m/s.
        goal_m: (2,) float64 goal; the last observed position by default.
        group_id: id of the group the pedestrian walks with, ``NO_GROUP`` if none.
        source: ``"real"`` (dataset replay) or ``"synthetic"`` (generated agent).
        frames: (N,) int64 frame index on the factory grid (``times_s = frames / rate_hz``)
            for resampled tracks; ``None`` for raw observations.
    """

    ped_id: int
    times_s: np.ndarray
    positions_m: np.ndarray
    velocities_mps: np.ndarray
    goal_m: np.ndarray
    group_id: int = NO_GROUP
    source: str = "real"
    frames: np.ndarray | None = field(default=None)

    def __len__(self) -> int:
        return len(self.times_s)


@dataclass(frozen=True)
class TrackSet:
    """What a track source returns for one scene.

    Attributes:
        tracks: usable tracks (at least two observations each), sorted by ``ped_id``.
        skipped: reason -> number of pedestrians dropped for it (e.g. ``"one_observation"``).
        groups: list of groups, each a tuple of ped ids walking together.
        obstacle_lines_m: static obstacles the annotation file itself describes (the obstacle
            section of a UCY ``.vsp``), each a (K, 2) float64 world polyline, metres.
        frame_rate_hz: rate of the file's frame numbers (``t = frame / frame_rate_hz``), if it has any.
    """

    tracks: tuple[Track, ...]
    skipped: dict[str, int]
    groups: tuple[tuple[int, ...], ...] = ()
    obstacle_lines_m: tuple[np.ndarray, ...] = ()
    frame_rate_hz: float | None = None


def finite_difference_velocities(times_s: np.ndarray, positions_m: np.ndarray) -> np.ndarray:
    """Velocities by finite differences, second-order central inside, one-sided at the ends.

    This is ``np.gradient`` on a possibly non-uniform time axis; it reproduces the velocity
    columns of BIWI ``obsmat.txt`` to 1e-7 m/s, so all sources share one definition.

    Args:
        times_s: (N,) float64 seconds, strictly increasing, N >= 2.
        positions_m: (N, 2) float64 world metres.

    Returns:
        (N, 2) float64 m/s.
    """
    return np.gradient(np.asarray(positions_m, dtype=np.float64), np.asarray(times_s, dtype=np.float64), axis=0)


def grid_frames(t0_s: float, t1_s: float, rate_hz: float) -> np.ndarray:
    """Frames ``k`` of the global grid ``k / rate_hz`` lying inside ``[t0_s, t1_s]``.

    ``k = ceil(t0 * rate) .. floor(t1 * rate)``, where a product within ``GRID_TOLERANCE_FRAMES``
    of an integer counts as that integer: at 7.5 Hz, frame 62 of a 15 fps video gives
    ``62 / 15 * 7.5 = 31.000000000000004`` in floating point, and grid frame 31 (the very
    same instant) must not be lost to that rounding.

    Returns:
        (K,) int64 frame indices, possibly empty.
    """
    first = int(np.ceil(t0_s * rate_hz - GRID_TOLERANCE_FRAMES))
    last = int(np.floor(t1_s * rate_hz + GRID_TOLERANCE_FRAMES))
    return np.arange(first, last + 1, dtype=np.int64)


def resample(track: Track, rate_hz: float) -> Track | None:
    """Resample a track onto the global grid ``times_s = frames / rate_hz`` (interpolation only).

    Positions are interpolated with PCHIP (piecewise cubic Hermite, shape-preserving) per
    coordinate: unlike a cubic spline it never overshoots the neighbouring observations
    (each coordinate stays within the range of the two samples around it), and unlike linear
    interpolation its velocity is continuous, so the replayed walk has no speed jumps at the
    0.4 s annotation knots. Nothing is extrapolated: the grid covers ``[t0, t1]`` only.
    Velocities are ``np.gradient`` of the resampled positions over the grid, i.e. consistent
    with what is replayed (not with the source's own velocity columns).

    Args:
        track: raw track (at least two observations).
        rate_hz: grid rate, Hz (> 0).

    Returns:
        The resampled track (``frames`` set, ``ped_id``/``goal_m``/``group_id``/``source``
        kept), or ``None`` if fewer than two grid frames fall inside the track's time span.
    """
    if rate_hz <= 0:
        raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
    frames = grid_frames(float(track.times_s[0]), float(track.times_s[-1]), rate_hz)
    if len(frames) < 2:
        return None
    times_s = frames / rate_hz
    interp = PchipInterpolator(track.times_s, track.positions_m, axis=0, extrapolate=False)
    # Grid times lie inside the span up to float rounding (see grid_frames); the clip keeps
    # the interpolator from returning NaN for a time one ulp outside.
    positions_m = interp(np.clip(times_s, track.times_s[0], track.times_s[-1]))
    velocities_mps = np.gradient(positions_m, 1.0 / rate_hz, axis=0)
    return replace(track, times_s=times_s, positions_m=positions_m, velocities_mps=velocities_mps, frames=frames)


def resample_tracks(track_set: TrackSet, rate_hz: float) -> TrackSet:
    """:func:`resample` every track; the ones shorter than two grid frames are counted.

    Returns:
        A TrackSet of resampled tracks with ``skipped["too_short"]`` added (0 if none).
    """
    resampled = [resample(track, rate_hz) for track in track_set.tracks]
    kept = tuple(track for track in resampled if track is not None)
    skipped = dict(track_set.skipped)
    skipped["too_short"] = skipped.get("too_short", 0) + len(resampled) - len(kept)
    return replace(track_set, tracks=kept, skipped=skipped)


def headings_rad(velocities_mps: np.ndarray, standing_speed_mps: float) -> np.ndarray:
    """Direction of motion, held while the pedestrian stands.

    A sample is moving when its speed is at least ``standing_speed_mps``. Standing samples keep
    the heading of the last moving sample before them; standing samples before the first
    moving one take its heading (back-filled). A track that never moves faces 0 rad (+x).

    Args:
        velocities_mps: (N, 2) float world (vx, vy), m/s.
        standing_speed_mps: speed threshold, m/s.

    Returns:
        (N,) float64 headings, radians in (-pi, pi], counter-clockwise from +x.
    """
    velocities_mps = np.asarray(velocities_mps, dtype=np.float64).reshape(-1, 2)
    moving = np.hypot(velocities_mps[:, 0], velocities_mps[:, 1]) >= standing_speed_mps
    if not moving.any():
        return np.zeros(len(velocities_mps))
    raw = np.arctan2(velocities_mps[:, 1], velocities_mps[:, 0])
    # Index of the latest moving sample at or before each sample (-1 before the first one).
    last_moving = np.maximum.accumulate(np.where(moving, np.arange(len(raw)), -1))
    last_moving[last_moving < 0] = int(np.argmax(moving))
    return raw[last_moving]


