"""What every track reader shares: reading and parsing text, grouping rows into tracks.

Rules shared by every reader (implemented once, here):

- missing file, empty file, a line with the wrong number of fields, a field that is not a
  number, a non-finite value, or the same timestamp twice for one pedestrian
  -> :class:`~common.errors.InputFileError` naming the file and the 1-based line;
- a pedestrian observed once is skipped and counted in ``skipped["one_observation"]``;
- tracks are sorted by ``ped_id``, observations by time; the goal is the last position.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from common.errors import ConfigError, InputFileError
from factory.sources.homography import HOMOGRAPHY_INPUTS, PIXEL_ORDERS, Homography, load_homography
from factory.sources.tracks import NO_GROUP, Track, TrackSet, finite_difference_velocities

if TYPE_CHECKING:
    from factory.config import SceneConfig


@dataclass(frozen=True)
class Observations:
    """Flat observation rows of one file, before grouping into tracks.

    Attributes:
        ped_ids: (N,) int64 pedestrian ids.
        times_s: (N,) float64 seconds.
        positions_m: (N, 2) float64 world metres.
        lines: (N,) int64 1-based line number of each row (for error messages).
        velocities_mps: (N, 2) float64 from the file, or ``None`` to use finite differences.
    """

    ped_ids: np.ndarray
    times_s: np.ndarray
    positions_m: np.ndarray
    lines: np.ndarray
    velocities_mps: np.ndarray | None = None


def resolve_input(data_root: Path, relative: str | None, key: str) -> Path:
    """``data_root / relative``; a missing setting is a ConfigError naming ``key``."""
    if not relative:
        raise ConfigError(key, "not set")
    return Path(data_root) / str(relative)


def read_lines(path: Path) -> list[str]:
    """All lines of a text file; a missing or unreadable file is an InputFileError."""
    if not path.is_file():
        raise InputFileError(path, "file not found")
    try:
        return path.read_text(encoding="utf-8", errors="strict").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"cannot read ({exc})") from None


def parse_numbers(path: Path, line_no: int, fields: Sequence[str], expected: int) -> list[float]:
    """``expected`` finite floats from one line's fields, else an InputFileError at that line."""
    if len(fields) != expected:
        raise InputFileError(path, f"expected {expected} numbers, found {len(fields)} fields", line_no)
    try:
        values = [float(field) for field in fields]
    except ValueError:
        bad = next(f for f in fields if not _is_float(f))
        raise InputFileError(path, f"not a number: {bad!r}", line_no) from None
    if not all(np.isfinite(values)):
        raise InputFileError(path, f"non-finite value in {' '.join(fields)!r}", line_no)
    return values


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_table(path: Path, n_columns: int) -> tuple[np.ndarray, np.ndarray]:
    """Whitespace-separated numeric table; blank lines are ignored.

    Returns:
        values: (N, n_columns) float64, all finite.
        lines: (N,) int64 1-based line numbers of the rows.

    Raises:
        InputFileError: missing file, no rows, or a malformed / non-finite row (with its line).
    """
    rows: list[list[float]] = []
    lines: list[int] = []
    for line_no, text in enumerate(read_lines(path), start=1):
        fields = text.split()
        if fields:
            rows.append(parse_numbers(path, line_no, fields, n_columns))
            lines.append(line_no)
    if not rows:
        raise InputFileError(path, "no observations (empty file)")
    return np.asarray(rows, dtype=np.float64), np.asarray(lines, dtype=np.int64)


def integer_ids(path: Path, values: np.ndarray, lines: np.ndarray, what: str = "pedestrian id") -> np.ndarray:
    """Column of integer-valued floats -> int64; a fractional value is an error at its line."""
    ids = np.rint(values)
    bad = np.flatnonzero(ids != values)
    if len(bad):
        raise InputFileError(path, f"{what} must be an integer, got {float(values[bad[0]]):g}", int(lines[bad[0]]))
    return ids.astype(np.int64)


def scene_homography(scene_cfg: SceneConfig, data_root: Path) -> Homography:
    """The scene's pixel -> world homography (``scene.homography``, ``scene.pixel_order``,
    ``scene.homography_input``; ``scene.source.image_size_px`` where ``H`` takes centred coordinates).

    Raises:
        ConfigError: a setting is unset or not one of its values (naming the setting).
        InputFileError: ``H.txt`` is missing, malformed or singular.
    """
    order = scene_cfg.pixel_order
    if order not in PIXEL_ORDERS:
        raise ConfigError("scene.pixel_order", f"must be {' or '.join(PIXEL_ORDERS)}, got {order!r}")
    kind = scene_cfg.homography_input
    if kind not in HOMOGRAPHY_INPUTS:
        raise ConfigError("scene.homography_input", f"must be {' or '.join(HOMOGRAPHY_INPUTS)}, got {kind!r}")
    size = image_size_px(scene_cfg) if kind == "centred_y_up" else None
    path = resolve_input(data_root, scene_cfg.homography, "scene.homography")
    return load_homography(path, order, kind, size)


def image_size_px(scene_cfg: SceneConfig) -> tuple[float, float]:
    """``scene.source.image_size_px`` as ``(width, height)``; unset or not two positive numbers is a ConfigError."""
    size = scene_cfg.source.image_size_px
    values = None if size is None else [float(v) for v in size]
    if values is None or len(values) != 2 or min(values) <= 0:
        shown = "not set" if values is None else f"got {', '.join(f'{v:g}' for v in values)}"
        raise ConfigError("scene.source.image_size_px", f"needs [width, height] > 0 of the video, {shown}")
    return values[0], values[1]


def assemble_tracks(
    path: Path, obs: Observations, groups: Iterable[Sequence[int]] = (), frame_rate_hz: float | None = None
) -> TrackSet:
    """Group observation rows into tracks (the shared rules of the module docstring).

    Groups are merged where they share a member (:func:`merge_groups`) and restricted to the
    pedestrians that have a track; a group left with one member is dropped. A member's
    ``group_id`` is the smallest ped id of its group, ``NO_GROUP`` for everyone else.

    Args:
        path: the annotation file (for error messages).
        obs: all rows of the file, in any order.
        groups: ids walking together, as listed in the dataset.
        frame_rate_hz: rate of the file's frame numbers (recorded in the TrackSet).

    Raises:
        InputFileError: one pedestrian has the same timestamp twice (at the second line).
    """
    tracks: list[Track] = []
    one_observation = 0
    for ped_id in np.unique(obs.ped_ids):
        rows = np.flatnonzero(obs.ped_ids == ped_id)
        if len(rows) < 2:
            one_observation += 1
            continue
        tracks.append(_track_from_rows(path, obs, rows[np.argsort(obs.times_s[rows], kind="stable")]))
    tracks, kept_groups = regroup(tracks, merge_groups(groups))
    return TrackSet(tracks=tuple(tracks), skipped={"one_observation": one_observation}, groups=kept_groups,
                    frame_rate_hz=frame_rate_hz)


def regroup(
    tracks: Sequence[Track], groups: Iterable[Sequence[int]]
) -> tuple[list[Track], tuple[tuple[int, ...], ...]]:
    """Restrict disjoint ``groups`` to the pedestrians of ``tracks`` and set every ``group_id``.

    A group left with one member is dropped; a member's ``group_id`` is the smallest ped id of its
    group, ``NO_GROUP`` for everyone else.

    Returns:
        (the tracks with their ``group_id`` set, the groups kept, each sorted).
    """
    kept = {track.ped_id for track in tracks}
    kept_groups = tuple(
        members for members in (tuple(sorted(p for p in group if p in kept)) for group in groups) if len(members) >= 2
    )
    group_of = {ped: group[0] for group in kept_groups for ped in group}
    return [replace(t, group_id=group_of.get(t.ped_id, NO_GROUP)) for t in tracks], kept_groups


def _track_from_rows(path: Path, obs: Observations, rows: np.ndarray) -> Track:
    """One pedestrian's track from its rows (already sorted by time)."""
    ped_id = int(obs.ped_ids[rows[0]])
    times_s = obs.times_s[rows]
    repeated = np.flatnonzero(np.diff(times_s) <= 0)
    if len(repeated):
        first, second = sorted(obs.lines[rows[repeated[0] : repeated[0] + 2]])
        raise InputFileError(
            path, f"pedestrian {ped_id} has time {times_s[repeated[0]]:g} s twice (also on line {first})", int(second)
        )
    positions_m = obs.positions_m[rows]
    if obs.velocities_mps is None:
        velocities_mps = finite_difference_velocities(times_s, positions_m)
    else:
        velocities_mps = obs.velocities_mps[rows]
    return Track(
        ped_id=ped_id,
        times_s=times_s,
        positions_m=positions_m,
        velocities_mps=velocities_mps,
        goal_m=positions_m[-1].copy(),
    )


def merge_groups(groups: Iterable[Sequence[int]]) -> tuple[tuple[int, ...], ...]:
    """Merge groups sharing a member (BIWI eth lists e.g. 238 in two groups) into one.

    Returns:
        Disjoint groups of two or more distinct ids, each sorted, ordered by smallest id.
    """
    parent: dict[int, int] = {}

    def root(ped: int) -> int:
        while parent[ped] != ped:
            parent[ped] = parent[parent[ped]]
            ped = parent[ped]
        return ped

    for group in groups:
        members = [int(p) for p in group]
        for ped in members:
            parent.setdefault(ped, ped)
        for ped in members[1:]:
            a, b = root(members[0]), root(ped)
            if a != b:
                parent[max(a, b)] = min(a, b)
    components: dict[int, list[int]] = {}
    for ped in parent:
        components.setdefault(root(ped), []).append(ped)
    return tuple(sorted(tuple(sorted(c)) for c in components.values() if len(c) >= 2))
