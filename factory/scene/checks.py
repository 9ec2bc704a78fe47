"""What a scene build verifies before anything is rendered: an unmirrored world, and free walkways.

- :func:`check_handedness`: the pixel -> world map of the scene's homography must not mirror the
  place (:func:`factory.sources.homography.handedness`) over the scene's image, i.e. the first of
  ``source.image_size_px``, ``map.png``, ``reference_image`` whose size is known, else the region
  the tracks cover in pixels (1st-99th percentile, so that one absurd row, dropped later as
  implausible, does not stretch it). A mirrored scene is refused with the setting to fix
  (``scene.homography_input`` for a ``.vsp`` source, ``scene.pixel_order`` otherwise) unless
  ``scene.accept_mirrored`` says to keep it.
- :func:`walkway_report` / :func:`check_walkway`: the tracks, sampled at ``CHECK_RATE_HZ``, must
  not stand in hand-authored geometry, nor outside the scene bounds: at most
  ``scene.walkway.max_in_box_fraction`` of the points inside the footprint of any one box that
  blocks walking (overhead boxes are exempt), at most ``scene.walkway.max_outside_bounds_fraction``
  outside ``bounds_m``. Above either the scene is refused naming the boxes (or the bounds); the
  fractions, and those inside map obstacles (reported, not refused), are logged.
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

from common.errors import ConfigError, InputFileError
from factory.scene.geometry import Box
from factory.scene.obstacles import Bounds, ObstacleMap
from factory.sources.homography import Homography, handedness, image_box_px
from factory.sources.parsing import image_size_px
from factory.sources.tracks import TrackSet, grid_frames

if TYPE_CHECKING:
    from factory.config import SceneConfig

log = logging.getLogger(__name__)

# Track points for the walkway fractions: the factory's default grid (rate_hz); the fractions
# barely depend on it, and the check must not depend on how a run is configured.
CHECK_RATE_HZ: Final = 10.0
TRACK_REGION_PERCENTILES: Final = (1.0, 99.0)  # the handedness region when no image size is known


@dataclass
class WalkwayLimits:  # not frozen: a node of SceneConfig, which Hydra builds from the class
    """``scene.walkway``: how much of the tracks authored geometry and the bounds may take.

    Attributes:
        max_in_box_fraction: largest fraction of the track points inside any one box that blocks
            walking (0.005: a few points clipping a corner, not a box across a path).
        max_outside_bounds_fraction: largest fraction of the track points outside ``bounds_m``.
    """

    max_in_box_fraction: float = 0.005
    max_outside_bounds_fraction: float = 0.005

    def __post_init__(self) -> None:
        for name in ("max_in_box_fraction", "max_outside_bounds_fraction"):
            if not 0 <= getattr(self, name) <= 1:
                raise ConfigError(name, f"must be in [0, 1], got {getattr(self, name):g}")


@dataclass(frozen=True)
class WalkwayReport:
    """Where a scene's track points stand (:func:`track_points_m` at ``CHECK_RATE_HZ``).

    Attributes:
        points: number of track points.
        in_box: {box name: fraction of the points inside its footprint}, boxes that block walking.
        in_obstacles: fraction inside an obstacle of the map (``map.png``, a ``.vsp`` obstacle section).
        outside_bounds: fraction outside ``bounds_m``.
    """

    points: int
    in_box: dict[str, float] = field(default_factory=dict)
    in_obstacles: float = 0.0
    outside_bounds: float = 0.0

    def summary(self) -> str:
        boxes = ", ".join(f"{name} {share:.2%}" for name, share in self.in_box.items()) or "no boxes"
        return (f"{self.points} track points: in authored boxes {boxes}; in map obstacles {self.in_obstacles:.2%}; "
                f"outside the bounds {self.outside_bounds:.2%}")


def check_handedness(scene_cfg: SceneConfig, data_root: Path, homography: Homography, tracks: TrackSet) -> None:
    """Refuse a scene whose homography mirrors the place (module docstring).

    Raises:
        ConfigError: the world would be mirrored (naming the setting to fix), or the homography's
            horizon crosses the image (``scene.homography``).
    """
    box, over = _image_region(scene_cfg, data_root, homography, tracks)
    result = handedness(homography, box)
    low, high = result.det_range
    if result.horizon_inside:
        raise ConfigError("scene.homography", f"{homography.describe()} has its horizon inside {over}: the "
                          "pixel -> world map flips there, so it is not this image's ground-plane homography")
    if not result.mirrored:
        log.info("scene %s: %s is not mirrored over %s (pixel -> world Jacobian determinant %.3g .. %.3g "
                 "m^2/px^2 in (col, row), row down)", scene_cfg.name, homography.describe(), over, low, high)
        return
    if scene_cfg.accept_mirrored:
        log.warning("scene %s: %s maps %s to a MIRROR IMAGE of the place (kept: scene.accept_mirrored=true)",
                    scene_cfg.name, homography.describe(), over)
        return
    if scene_cfg.source.type == "ucy_vsp":
        other = "image" if homography.input == "centred_y_up" else "centred_y_up"
        key, fix = "scene.homography_input", f"if H.txt takes {_INPUT_WORDS[other]} set scene.homography_input={other}"
    else:
        other = "row_col" if homography.pixel_order == "col_row" else "col_row"
        key, fix = "scene.pixel_order", f"if H.txt takes [{other.replace('_', ', ')}, 1] set scene.pixel_order={other}"
    raise ConfigError(key, f"{homography.describe()} maps {over} to a mirror image of the place (pixel -> world "
                      f"Jacobian determinant {low:.3g} > 0 in (col, row) with row down; a camera looking down sees "
                      f"it < 0): {fix} (scenes/README.md, 'Which coordinates H.txt takes'); to keep a mirrored "
                      "world set scene.accept_mirrored=true")


_INPUT_WORDS: Final = {"image": "image pixels (origin top-left, row down)",
                       "centred_y_up": "the .vsp's centre-origin y-up coordinates"}


def _image_region(
    scene_cfg: SceneConfig, data_root: Path, homography: Homography, tracks: TrackSet
) -> tuple[tuple[float, float, float, float], str]:
    """The pixel region the handedness is checked over, and its description (module docstring)."""
    if scene_cfg.source.image_size_px is not None:
        width, height = image_size_px(scene_cfg)
        return image_box_px(width, height), f"the {width:g}x{height:g} video (scene.source.image_size_px)"
    for key in ("obstacle_map", "reference_image"):
        relative = getattr(scene_cfg, key)
        image = cv2.imread(str(Path(data_root) / relative), cv2.IMREAD_UNCHANGED) if relative else None
        if image is not None:
            height, width = image.shape[:2]
            return image_box_px(width, height), f"the {width}x{height} image {relative} (scene.{key})"
    # Percentiles, not extremes: this check runs before implausible tracks are dropped, and one row at
    # 1e9 m must not stretch the region over a horizon (it is dropped and counted afterwards).
    pixels = homography.world_to_pixels(np.vstack([t.positions_m for t in tracks.tracks]))
    finite = pixels[np.isfinite(pixels).all(axis=1)]
    pixels = finite if len(finite) else np.zeros((1, 2))
    (c0, r0), (c1, r1) = np.percentile(pixels, TRACK_REGION_PERCENTILES, axis=0)
    return (float(c0), float(r0), float(c1), float(r1)), "the pixels the tracks cover (1st-99th percentile)"


def walkway_report(tracks: TrackSet, obstacles: ObstacleMap, boxes: Sequence[Box]) -> WalkwayReport:
    """Fractions of the track points (:func:`track_points_m` at ``CHECK_RATE_HZ``) in each blocking
    box, in map obstacles and outside the bounds."""
    xy = track_points_m(tracks, CHECK_RATE_HZ)
    if not len(xy):
        return WalkwayReport(points=0)
    x, y = xy[:, 0], xy[:, 1]
    in_box = {box.name: float(np.mean(shapely.intersects_xy(shapely.Polygon(box.corners_m()), x, y)))
              for box in boxes if box.blocks_walking}
    return WalkwayReport(points=len(xy), in_box=in_box, in_obstacles=float(np.mean(obstacles.contains(xy))),
                         outside_bounds=float(np.mean(~obstacles.inside_bounds(xy))))


def track_points_m(tracks: TrackSet, rate_hz: float) -> np.ndarray:
    """Every track's position at the grid times ``k / rate_hz`` inside its span, interpolated
    linearly between observations (the replay's PCHIP differs by centimetres, at 20x the cost).

    Returns:
        (N, 2) float64 world metres.
    """
    points = [np.empty((0, 2))]
    for track in tracks.tracks:
        times_s = grid_frames(float(track.times_s[0]), float(track.times_s[-1]), rate_hz) / rate_hz
        times_s = np.clip(times_s, track.times_s[0], track.times_s[-1])
        points.append(np.column_stack([np.interp(times_s, track.times_s, track.positions_m[:, k]) for k in (0, 1)]))
    return np.vstack(points)


def check_walkway(
    scene_cfg: SceneConfig, report: WalkwayReport, limits: WalkwayLimits, bounds_m: Bounds, geometry_path: Path | None
) -> None:
    """Refuse boxes that stand where people walk, and bounds that leave the people out (module docstring).

    Raises:
        InputFileError: boxes hold more than ``max_in_box_fraction`` of the points (the geometry file,
            naming every such box).
        ConfigError: more than ``max_outside_bounds_fraction`` of the points are outside the bounds.
    """
    log.info("scene %s: %s", scene_cfg.name, report.summary())
    blocking = {name: share for name, share in report.in_box.items() if share > limits.max_in_box_fraction}
    if blocking:
        named = ", ".join(f"{name} ({share:.2%})" for name, share in sorted(blocking.items(), key=lambda kv: -kv[1]))
        raise InputFileError(geometry_path or "scene geometry", f"box(es) standing where people walk: {named} of the "
                             f"{report.points} track points (at {CHECK_RATE_HZ:g} Hz) are inside, more than "
                             f"scene.walkway.max_in_box_fraction = {limits.max_in_box_fraction:g}: move them off the "
                             f"walkway (or set base_z_m >= 2.2 for what hangs overhead)")
    if report.outside_bounds > limits.max_outside_bounds_fraction:
        xmin, xmax, ymin, ymax = bounds_m
        if scene_cfg.bounds_m is not None:
            key, origin = "scene.bounds_m", "scene.bounds_m"
        else:
            key, origin = "scene.pixel_order", "scene.obstacle_map through the homography"
        raise ConfigError(key, f"{report.outside_bounds:.2%} of the {report.points} track points lie outside the "
                          f"scene bounds x [{xmin:.2f}, {xmax:.2f}], y [{ymin:.2f}, {ymax:.2f}] m (from {origin}), "
                          f"more than scene.walkway.max_outside_bounds_fraction = "
                          f"{limits.max_outside_bounds_fraction:g}: check scene.pixel_order, "
                          "scene.homography_input (scenes/README.md) and the bounds")
