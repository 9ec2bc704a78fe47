"""Obstacle maps: a dataset's ``map.png`` -> obstacle polygons in world metres.

The mask (non-zero pixels = obstacle) is traced with ``cv2.findContours(RETR_CCOMP)``, one
outer contour per connected blob plus its holes. Contours run through pixel *centres*, so each
blob is grown by half a pixel (mitred) in image space to follow the pixel *edges*; lines one
pixel wide keep their width. (Holes are traced through the obstacle pixels around them, so each
hole corner loses a quarter-pixel triangle.) The outlines are then mapped through the scene's
homography (a projective map keeps edges straight, so mapping the vertices is exact),
simplified in metres, and blobs smaller than ``scene.min_obstacle_area_m2`` are dropped and
counted. Obstacle polylines of the track source (the obstacle section of a UCY ``.vsp``, already
in world metres) become walls ``scene.obstacle_line_width_m`` thick (:func:`line_obstacles`), so a
scene without a map still gets its real obstacles. Without a map the bounds come from
``scene.bounds_m``, else the tracks (and obstacle lines) plus ``TRACK_BOUNDS_MARGIN_M``.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Final

import cv2
import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from common.errors import ConfigError, InputFileError
from factory.sources.homography import Homography, image_box_px
from factory.sources.parsing import scene_homography
from factory.sources.tracks import TrackSet

if TYPE_CHECKING:
    from factory.config import SceneConfig

logger = logging.getLogger(__name__)

Bounds = tuple[float, float, float, float]  # (xmin, xmax, ymin, ymax), world metres
# Contours join pixel centres; an obstacle pixel reaches half a pixel further out.
_HALF_PIXEL: Final = 0.5
# Margin around the tracks when a scene has neither a map nor ``bounds_m`` (a body radius and more).
TRACK_BOUNDS_MARGIN_M: Final = 1.0


@dataclass(frozen=True, eq=False)
class ObstacleMap:
    """Static obstacles of one scene, world metres.

    Attributes:
        polygons: outer boundaries, each (K, 2) float64 world (x, y) metres, counter-clockwise,
            without a repeated closing point.
        bounds_m: (xmin, xmax, ymin, ymax), metres: the map image's extent (axis-aligned box
            of its corners through the homography), or the configured / track-derived bounds.
        dropped: blobs smaller than ``min_obstacle_area_m2`` that were dropped.
        holes: per polygon, its holes, each (M, 2) float64 metres, clockwise, no closing point.
    """

    polygons: tuple[np.ndarray, ...]
    bounds_m: Bounds
    dropped: int = 0
    holes: tuple[tuple[np.ndarray, ...], ...] = ()
    _union: BaseGeometry = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        holes = self.holes or tuple(() for _ in self.polygons)
        if len(holes) != len(self.polygons):
            raise ValueError(f"{len(holes)} hole lists for {len(self.polygons)} polygons")
        object.__setattr__(self, "holes", holes)
        union = shapely.union_all([Polygon(p, h) for p, h in zip(self.polygons, holes)])
        shapely.prepare(union)
        object.__setattr__(self, "_union", union)

    def __setstate__(self, state: dict) -> None:
        """Unpickling (e.g. in a worker process): restore the fields and re-prepare the union."""
        self.__dict__.update(state)
        shapely.prepare(self._union)

    def shapes(self) -> tuple[Polygon, ...]:
        """The obstacles as shapely polygons (with holes), world metres."""
        return tuple(Polygon(p, h) for p, h in zip(self.polygons, self.holes))

    def contains(self, xy_m: np.ndarray) -> np.ndarray:
        """Which points lie inside an obstacle (boundary included).

        Args:
            xy_m: (N, 2) float, world metres.

        Returns:
            (N,) bool.
        """
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        if self._union.is_empty:
            return np.zeros(len(xy), dtype=bool)
        return shapely.intersects_xy(self._union, xy[:, 0], xy[:, 1])

    def inside_bounds(self, xy_m: np.ndarray) -> np.ndarray:
        """Which points lie inside ``bounds_m`` (edges included): (N, 2) metres -> (N,) bool."""
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        xmin, xmax, ymin, ymax = self.bounds_m
        return (xy[:, 0] >= xmin) & (xy[:, 0] <= xmax) & (xy[:, 1] >= ymin) & (xy[:, 1] <= ymax)

    def free(self, xy_m: np.ndarray) -> np.ndarray:
        """Walkable points: inside the bounds and outside every obstacle. (N, 2) m -> (N,) bool."""
        return self.inside_bounds(xy_m) & ~self.contains(xy_m)


def load_obstacle_map(scene_cfg: SceneConfig, data_root: Path, tracks: TrackSet | None = None) -> ObstacleMap:
    """Read a scene's obstacles into world polygons: ``map.png`` through the homography, and the
    obstacle polylines of the track source (a ``.vsp`` obstacle section) as walls
    ``scene.obstacle_line_width_m`` thick.

    Args:
        scene_cfg: a ``scene`` config node (:class:`factory.config.SceneConfig`).
        data_root: dataset root the scene's paths are relative to.
        tracks: the scene's tracks: their obstacle polylines, and the bounds when there is
            neither a map nor ``scene.bounds_m``.

    Raises:
        InputFileError: the map image is missing, unreadable or has no free space; the
            homography is missing, malformed or singular.
        ConfigError: a map without ``scene.homography``, a bad homography setting, or no way to
            know the bounds.
    """
    configured = _configured_bounds(scene_cfg)
    walls = line_obstacles(tracks.obstacle_lines_m if tracks else (), scene_cfg.obstacle_line_width_m)
    if not scene_cfg.obstacle_map:
        bounds = configured or _track_bounds(tracks, walls)
        logger.info("scene %s: no obstacle map, %d obstacle lines, bounds %s", scene_cfg.name, len(walls), _fmt(bounds))
        return ObstacleMap(tuple(p for p, _ in walls), bounds, 0, tuple(h for _, h in walls))
    if not scene_cfg.homography:
        raise ConfigError("scene.homography", "needed to place scene.obstacle_map in world metres")
    homography = scene_homography(scene_cfg, data_root)
    mask = read_mask(Path(data_root) / scene_cfg.obstacle_map)
    traced = mask_to_obstacles(mask, homography, scene_cfg.simplify_tolerance_m, scene_cfg.min_obstacle_area_m2)
    obstacle_map = ObstacleMap(traced.polygons + tuple(p for p, _ in walls), configured or traced.bounds_m,
                               traced.dropped, traced.holes + tuple(h for _, h in walls))
    logger.info(
        "scene %s: %d obstacle polygons (%d small blobs dropped), %d obstacle lines, bounds %s",
        scene_cfg.name, len(traced.polygons), traced.dropped, len(walls), _fmt(obstacle_map.bounds_m),
    )
    return obstacle_map


def line_obstacles(
    lines_m: Sequence[np.ndarray], width_m: float
) -> list[tuple[np.ndarray, tuple[np.ndarray, ...]]]:
    """Obstacle polylines as walls ``width_m`` thick: one (CCW outline, CW holes) pair per polyline
    (a closed polyline, last point = first, is a ring of wall with one hole), world metres.

    Raises:
        ConfigError: a non-positive ``scene.obstacle_line_width_m`` where there are lines.
    """
    if lines_m and not width_m > 0:
        raise ConfigError("scene.obstacle_line_width_m", f"must be > 0, got {width_m:g}")
    walls = []
    for line in lines_m:
        wall = LineString(line).buffer(width_m / 2, cap_style="square", join_style="mitre", mitre_limit=2.0)
        for part in getattr(wall, "geoms", [wall]):
            walls.append(polygon_rings(part))
    return walls


def read_mask(path: Path) -> np.ndarray:
    """Read an obstacle image: (H, W) bool, True where any channel is non-zero.

    Raises:
        InputFileError: missing or unreadable file, or no free (zero) pixel at all.
    """
    if not path.is_file():
        raise InputFileError(path, "obstacle map image not found")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None or image.size == 0:
        raise InputFileError(path, "not a readable image (expected a PNG mask, non-zero = obstacle)")
    mask = image != 0 if image.ndim == 2 else np.any(image != 0, axis=2)
    if mask.all():
        raise InputFileError(path, "obstacle map has no free space (every pixel is non-zero)")
    return mask


def mask_to_obstacles(
    mask: np.ndarray, homography: Homography, simplify_tolerance_m: float, min_area_m2: float
) -> ObstacleMap:
    """Trace a mask and map it to world polygons.

    Args:
        mask: (H, W) bool, True = obstacle pixel.
        homography: pixel -> world map of the mask's image.
        simplify_tolerance_m: Douglas-Peucker tolerance in metres (0 = none).
        min_area_m2: blobs with a smaller world area are dropped (and counted).
    """
    polygons: list[np.ndarray] = []
    holes: list[tuple[np.ndarray, ...]] = []
    dropped = 0
    for blob_px in trace_blobs(mask):
        blob_m = _to_world(blob_px, homography, simplify_tolerance_m)
        if blob_m.area < min_area_m2:
            dropped += 1
            continue
        for part in getattr(blob_m, "geoms", [blob_m]):
            if isinstance(part, Polygon) and not part.is_empty:
                outer, inner = polygon_rings(part)
                polygons.append(outer)
                holes.append(inner)
    height, width = mask.shape
    return ObstacleMap(tuple(polygons), image_bounds(homography, width, height), dropped, tuple(holes))


def trace_blobs(mask: np.ndarray) -> list[BaseGeometry]:
    """One pixel-space geometry per connected obstacle blob, outlined along pixel edges.

    Coordinates are image ``(column, row)`` with pixel centres on integers.
    """
    contours, hierarchy = cv2.findContours(mask.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hierarchy is None:
        return []
    links = hierarchy[0]  # per contour: [next, previous, first_child, parent]
    blobs = []
    for index, contour in enumerate(contours):
        if links[index][3] != -1:
            continue  # a hole; handled with its parent
        hole_rings = []
        child = links[index][2]
        while child != -1:
            hole_rings.append(contours[child][:, 0, :].astype(np.float64))
            child = links[child][0]
        blobs.append(_pixel_blob(contour[:, 0, :].astype(np.float64), hole_rings))
    return blobs


def _pixel_blob(shell: np.ndarray, hole_rings: list[np.ndarray]) -> BaseGeometry:
    """Centre-line contour -> area along the pixel edges (grown by half a pixel, mitred)."""
    if len(shell) == 1:
        return Point(shell[0]).buffer(_HALF_PIXEL, cap_style="square")
    if len(shell) == 2:
        return LineString(shell).buffer(_HALF_PIXEL, cap_style="square", join_style="mitre")
    holes = [h for h in hole_rings if len(h) >= 3]
    centre_line = shapely.make_valid(Polygon(shell, holes))
    # A contour through one-pixel-wide parts degenerates to lines; the mitred buffer restores them.
    return centre_line.buffer(_HALF_PIXEL, join_style="mitre", mitre_limit=2.0)


def _to_world(blob_px: BaseGeometry, homography: Homography, tolerance_m: float) -> BaseGeometry:
    """Map a pixel-space blob to world metres, orient it, simplify it."""
    world = shapely.transform(blob_px, homography.pixels_to_world)
    world = shapely.make_valid(world)
    if tolerance_m > 0:
        world = world.simplify(tolerance_m, preserve_topology=True)
    return world


def polygon_rings(polygon: Polygon) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """(K, 2) CCW exterior and (M, 2) CW holes of a polygon, without closing points."""
    oriented = orient(polygon, sign=1.0)
    outer = np.asarray(oriented.exterior.coords, dtype=np.float64)[:-1]
    inner = tuple(np.asarray(r.coords, dtype=np.float64)[:-1] for r in oriented.interiors)
    return outer, inner


def image_bounds(homography: Homography, width_px: int, height_px: int) -> Bounds:
    """Axis-aligned world box of an image's corner edges through its homography, metres."""
    c0, r0, c1, r1 = image_box_px(width_px, height_px)
    world = homography.pixels_to_world(np.array([[c0, r0], [c1, r0], [c0, r1], [c1, r1]]))
    xmin, ymin = world.min(axis=0)
    xmax, ymax = world.max(axis=0)
    return float(xmin), float(xmax), float(ymin), float(ymax)


def _configured_bounds(scene_cfg: SceneConfig) -> Bounds | None:
    bounds = scene_cfg.bounds_m
    if bounds is None:
        return None
    values = [float(v) for v in bounds]
    if len(values) != 4 or not (values[0] < values[1] and values[2] < values[3]):
        raise ConfigError("scene.bounds_m", f"expected [xmin, xmax, ymin, ymax] with min < max, got {values}")
    return values[0], values[1], values[2], values[3]


def _track_bounds(tracks: TrackSet | None, walls: Sequence[tuple[np.ndarray, tuple[np.ndarray, ...]]]) -> Bounds:
    """The tracks' (and the obstacle lines') extent plus ``TRACK_BOUNDS_MARGIN_M``."""
    if tracks is None or not tracks.tracks:
        raise ConfigError("scene.bounds_m", "scene has no obstacle_map and no tracks: set bounds_m")
    xy = np.vstack([t.positions_m for t in tracks.tracks] + [outline for outline, _ in walls])
    (xmin, ymin), (xmax, ymax) = xy.min(axis=0), xy.max(axis=0)
    m = TRACK_BOUNDS_MARGIN_M
    return float(xmin - m), float(xmax + m), float(ymin - m), float(ymax + m)


def _fmt(bounds: Bounds) -> str:
    return "x [{:.2f}, {:.2f}] y [{:.2f}, {:.2f}] m".format(*bounds)
