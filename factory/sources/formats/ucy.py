"""UCY Crowds-by-Example (Lerner et al., 2007): ``annotation.vsp`` spline reader.

Format: a count line ``N - the number of splines``, then per pedestrian a line
``K - Num of control points`` and K lines ``x y frame gaze_deg - (2D point, m_id)``; text
from a lone ``-`` to the end of a line is a comment. ``frame`` counts 25 fps video frames
(``source.video_fps`` overrides); ``gaze_deg`` is ignored. Pedestrian ids are the 1-based
spline index. Velocities are finite differences of the control points.

After the last spline a file may carry an **obstacle section**: a count line ``M - ...`` (the
number of obstacles), then per obstacle a count line ``K - ...`` (K >= 2 points) and K lines
``x y ...`` in the same coordinates as the control points (numbers after ``x y`` on a point line,
if any, are not used). Each obstacle is a polyline (closed when its last point repeats its first);
it is mapped to world metres like the tracks and returned in ``TrackSet.obstacle_lines_m``, and
the scene turns it into a wall ``scene.obstacle_line_width_m`` thick, extruded like the obstacle
map (:mod:`factory.scene.obstacles`). Anything after the last announced obstacle is an error.

Pixel convention, found on the zara01 data (see ``tests/factory/sources/test_sources.py``):

- ``x`` grows to the right and ``y`` grows *up*, origin at the image centre. Drawn on
  ``reference.png`` with ``row = H/2 - y``, 1.1 % of the 1520 control points fall on the
  shop front (the block left of column 450, above row 240) and the rest on the pavement and
  the side street; with ``row = H/2 + y`` 42 % would be on the shop front. So the points are
  turned into ordinary image pixels first, ``(col, row) = (x + W/2, H/2 - y)`` with
  ``[W, H] = source.image_size_px`` (:func:`vsp_to_image_px`), and the scene's homography takes it
  from there (:class:`~factory.sources.homography.Homography` takes image pixels and converts them
  to what ``H.txt`` expects: ``scene.homography_input: image`` for zara01's ``H.txt``, which maps
  ``[col, row, 1]``; ``centred_y_up`` for the published homographies that map the ``.vsp``
  ``(x, y)`` themselves).
- zara01's ``H.txt`` is affine (last row ``[0, 0, 1]``), so the choice of pixel origin shifts the
  world by a constant and changes no speed: median control-point speed 1.42 m/s. With image
  pixels the world is the image turned by about 180 degrees (Jacobian determinant < 0 in
  ``(col, row)``: not mirrored; image right is world -x, the shop front at image row 240 is
  y ~ 10.5 m, the road at the image bottom y ~ 17 m); zara01 scene geometry must be authored in
  this frame. Applying that ``H.txt`` to the raw centre-origin ``(x, y)`` instead (as some
  loaders, and a first draft of this module, do) gives a mirror image of the street, which the
  scene's handedness check refuses (:func:`factory.sources.homography.handedness`).
- The calibration is rough: the parked BMW (187 x 72 px) comes out 4.1 x 1.9 m (real
  4.8 x 1.8 m).

Control points: a point repeating the previous one exactly (same frame and position) is
dropped; the same frame with another position, or a frame going back in time, is an
:class:`~common.errors.InputFileError` at that line.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np

from common.errors import ConfigError, InputFileError
from factory.sources.parsing import (
    Observations,
    assemble_tracks,
    image_size_px,
    parse_numbers,
    read_lines,
    resolve_input,
    scene_homography,
)
from factory.sources.registry import register_source
from factory.sources.tracks import TrackSet

if TYPE_CHECKING:
    from factory.config import SceneConfig

log = logging.getLogger(__name__)

UCY_VIDEO_FPS: Final = 25.0  # frame rate of the Crowds-by-Example videos (dataset README)
POINT_FIELDS: Final = 4  # x y frame gaze_deg
OBSTACLE_FIELDS: Final = 2  # x y of an obstacle polyline point


@dataclass(frozen=True)
class VspFile:
    """The contents of a ``.vsp`` file, in its own coordinates (centre origin, y up).

    Attributes:
        splines: one (K, 4) float64 array per spline: ``x_px, y_px``, ``frame``, and the 1-based
            line number of the point.
        obstacles: one (K, 3) float64 array per obstacle polyline: ``x_px, y_px`` and the line number.
    """

    splines: list[np.ndarray]
    obstacles: list[np.ndarray]


@register_source("ucy_vsp")
def read_ucy_vsp(scene_cfg: SceneConfig, data_root: Path) -> TrackSet:
    """Read a UCY scene: ``source.path`` (annotation.vsp), ``source.image_size_px``, ``homography``."""
    source = scene_cfg.source
    path = resolve_input(data_root, source.path, "scene.source.path")
    video_fps = UCY_VIDEO_FPS if source.video_fps is None else float(source.video_fps)
    if video_fps <= 0:
        raise ConfigError("scene.source.video_fps", f"must be > 0, got {video_fps:g}")
    size = image_size_px(scene_cfg)
    homography = scene_homography(scene_cfg, data_root)
    vsp = parse_vsp(path)
    if not vsp.splines:
        raise InputFileError(path, "no splines (the count line says 0)")
    ped_ids = np.concatenate([np.full(len(points), index + 1) for index, points in enumerate(vsp.splines)])
    points = np.concatenate(vsp.splines)  # (N, 4): x_px, y_px, frame, line
    obs = Observations(
        ped_ids=ped_ids.astype(np.int64),
        times_s=points[:, 2] / video_fps,
        positions_m=homography.pixels_to_world(vsp_to_image_px(points[:, :2], size)),
        lines=points[:, 3].astype(np.int64),
    )
    lines_m = tuple(homography.pixels_to_world(vsp_to_image_px(o[:, :2], size)) for o in vsp.obstacles)
    return replace(assemble_tracks(path, obs, frame_rate_hz=video_fps), obstacle_lines_m=lines_m)


def parse_vsp(path: Path) -> VspFile:
    """The control points of every spline, and the polylines of the obstacle section if there is one.

    Raises:
        InputFileError: missing or empty file, a malformed count or point line, fewer splines or
            obstacles (or points) than announced, or data after the last obstacle.
    """
    lines = _Lines(path)
    first = next(lines, None)
    if first is None:
        raise InputFileError(path, "empty file")
    n_splines = _count(path, *first, what="number of splines")
    splines = [_read_spline(path, lines, index, n_splines) for index in range(n_splines)]
    obstacles: list[np.ndarray] = []
    header = next(lines, None)
    if header is not None:
        n_obstacles = _count(path, *header, what=f"number of obstacles (after the last of {n_splines} splines)")
        obstacles = [_read_obstacle(path, lines, index, n_obstacles) for index in range(n_obstacles)]
        extra = next(lines, None)
        if extra is not None:
            raise InputFileError(path, f"unexpected data after the last of {n_obstacles} obstacles", extra[0])
    return VspFile(splines=splines, obstacles=obstacles)


class _Lines:
    """The content lines of a file, remembering the number of the last one read (for messages)."""

    def __init__(self, path: Path) -> None:
        self._lines = _numbered_fields(path)
        self.last: int | None = None

    def __iter__(self) -> _Lines:
        return self

    def __next__(self) -> tuple[int, list[str]]:
        item = next(self._lines)
        self.last = item[0]
        return item


def _block_size(path: Path, lines: _Lines, what: str, index: int, count: int, minimum: int) -> int:
    """The point count of block ``index`` of ``count`` (``what``: ``spline`` or ``obstacle``)."""
    header = next(lines, None)
    if header is None:
        raise InputFileError(path, f"file ends after {index} of {count} {what}s", lines.last)
    n_points = _count(path, *header, what="number of control points" if what == "spline" else "number of points")
    if n_points < minimum:
        needs = "has no control points" if minimum == 1 else f"has {n_points} point(s) (a polyline needs {minimum})"
        raise InputFileError(path, f"{what} {index + 1} {needs}", header[0])
    return n_points


def _point_line(path: Path, lines: _Lines, what: str, index: int, read: int, n_points: int) -> tuple[int, list[str]]:
    item = next(lines, None)
    if item is None:
        raise InputFileError(path, f"{what} {index + 1} ends after {read} of {n_points} points", lines.last)
    return item


def _read_spline(path: Path, lines: _Lines, index: int, count: int) -> np.ndarray:
    """Spline ``index`` of ``count``: (K, 4) float64 ``x_px, y_px, frame, line``."""
    n_points = _block_size(path, lines, "spline", index, count, minimum=1)
    points: list[list[float]] = []
    for _ in range(n_points):
        line_no, fields = _point_line(path, lines, "spline", index, len(points), n_points)
        _append_point(path, points, line_no, parse_numbers(path, line_no, fields, POINT_FIELDS))
    return np.asarray(points, dtype=np.float64).reshape(-1, 4)


def _read_obstacle(path: Path, lines: _Lines, index: int, count: int) -> np.ndarray:
    """Obstacle ``index`` of ``count``: (K, 3) float64 ``x_px, y_px, line``."""
    n_points = _block_size(path, lines, "obstacle", index, count, minimum=2)
    points: list[list[float]] = []
    for read in range(n_points):
        line_no, fields = _point_line(path, lines, "obstacle", index, read, n_points)
        if len(fields) < OBSTACLE_FIELDS:
            raise InputFileError(path, f"expected at least {OBSTACLE_FIELDS} numbers (x y), found "
                                       f"{len(fields)} field(s)", line_no)
        x_px, y_px = parse_numbers(path, line_no, fields, len(fields))[:OBSTACLE_FIELDS]
        points.append([x_px, y_px, float(line_no)])
    return np.asarray(points, dtype=np.float64)


def _numbered_fields(path: Path) -> Iterator[tuple[int, list[str]]]:
    """(line number, fields before any ``-`` comment) of every non-blank line."""
    for line_no, text in enumerate(read_lines(path), start=1):
        fields = text.split()
        if "-" in fields:
            fields = fields[: fields.index("-")]
        if fields:
            yield line_no, fields


def _count(path: Path, line_no: int, fields: list[str], what: str) -> int:
    if len(fields) != 1 or not fields[0].isdigit():
        raise InputFileError(path, f"expected the {what} (one integer), got {' '.join(fields)!r}", line_no)
    return int(fields[0])


def _append_point(path: Path, points: list[list[float]], line_no: int, values: list[float]) -> None:
    """Add one control point, dropping an exact repeat; a frame going back is an error."""
    x_px, y_px, frame, _gaze_deg = values
    if points:
        prev_x, prev_y, prev_frame, prev_line = points[-1]
        if frame == prev_frame and (x_px, y_px) == (prev_x, prev_y):
            log.debug("%s:%d: repeated control point dropped", path, line_no)
            return
        if frame == prev_frame:
            raise InputFileError(path, f"frame {frame:g} has two positions (also line {int(prev_line)})", line_no)
        if frame < prev_frame:
            raise InputFileError(
                path, f"frame {frame:g} goes back in time (line {int(prev_line)} has frame {prev_frame:g})", line_no
            )
    points.append([x_px, y_px, frame, float(line_no)])


def vsp_to_image_px(xy_px: np.ndarray, image_size_px: tuple[int, int] | list[int]) -> np.ndarray:
    """vsp coordinates (centre origin, y up) -> image ``(column, row)`` (top-left origin, row down).

    Args:
        xy_px: (N, 2) vsp ``(x, y)`` pixels.
        image_size_px: ``[width, height]`` of the video (``scene.source.image_size_px``).

    Returns:
        (N, 2) float64 image ``(column, row)``.
    """
    width, height = (float(v) for v in image_size_px)
    xy = np.asarray(xy_px, dtype=np.float64).reshape(-1, 2)
    return np.column_stack([xy[:, 0] + width / 2, height / 2 - xy[:, 1]])


def image_px_to_vsp(cols_rows: np.ndarray, image_size_px: tuple[int, int] | list[int]) -> np.ndarray:
    """Inverse of :func:`vsp_to_image_px`: image ``(column, row)`` -> vsp ``(x, y)``."""
    width, height = (float(v) for v in image_size_px)
    cr = np.asarray(cols_rows, dtype=np.float64).reshape(-1, 2)
    return np.column_stack([cr[:, 0] - width / 2, height / 2 - cr[:, 1]])
