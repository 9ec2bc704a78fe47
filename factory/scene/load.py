"""A scene, loaded and checked: tracks, obstacles, authored geometry and the map URDFs the world loads.

Everything here comes from the raw dataset files (through the scene's homography, applied once)
and ``scenes/<name>/geometry.yaml``; generated URDFs go to the cache, rebuilt when inputs change.
:func:`load_scene` is the scene build, in this order, refusing bad input before anything is
written anywhere:

1. the scene config names its files (``name``, ``source.type``, ``source.path``);
2. the tracks are read (:func:`factory.sources.registry.load_scene_tracks`);
3. the homography must not mirror the place (:func:`factory.scene.checks.check_handedness`);
4. the obstacles are placed (``map.png``, a ``.vsp`` obstacle section) and tracks that cannot be
   real are dropped and counted (:mod:`factory.sources.plausibility`);
5. metric tracks shipped beside the pixel ones must agree (:mod:`factory.sources.world_tracks`);
6. authored geometry must stay off the walkways, and the tracks inside the bounds
   (:func:`factory.scene.checks.check_walkway`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig, OmegaConf

from common.errors import ConfigError
from common.hashing import sha256_file
from common.paths import SCENES_DIR, cache_dir, group_options
from common.schemas import to_typed
from factory.scene.checks import WalkwayLimits, WalkwayReport, check_handedness, check_walkway, walkway_report
from factory.scene.geometry import Box, load_scene_geometry
from factory.scene.map_urdf import build_map_urdf, ground_plane_urdf
from factory.scene.obstacles import ObstacleMap, load_obstacle_map
from factory.sources.parsing import resolve_input, scene_homography
from factory.sources.plausibility import PlausibilityRules, drop_implausible
from factory.sources.registry import load_scene_tracks, registered_sources
from factory.sources.tracks import TrackSet
from factory.sources.world_tracks import Agreement, check_world_tracks

if TYPE_CHECKING:
    from factory.config import SceneConfig

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Scene:
    """Attributes:
    name: scene name (``hotel``, ``eth``, ``zara01``...).
    tracks: the dataset's raw (unresampled) world-frame tracks that passed the plausibility rules
        (``tracks.skipped`` counts the others, per reason).
    obstacles: obstacle polygons and map bounds, world metres.
    boxes: hand-authored static geometry, world metres.
    map_urdf: URDF of the static obstacles and authored geometry.
    ground_urdf: URDF of the ground plane (z = 0), kept apart so the camera can treat it analytically.
    inputs: {file path relative to its root: sha256} of every input read (recorded in the manifest).
    walkway: where the track points stand (boxes, obstacles, bounds).
    world_tracks: agreement with the metric tracks shipped beside the pixel ones, if any.
    """

    name: str
    tracks: TrackSet
    obstacles: ObstacleMap
    boxes: tuple[Box, ...]
    map_urdf: Path
    ground_urdf: Path
    inputs: dict[str, str]
    walkway: WalkwayReport | None = None
    world_tracks: Agreement | None = None


_REQUIRED_KEYS = ("name", "source.type", "source.path")


def check_scene_config(scene_cfg: SceneConfig) -> None:
    """A scene config must name the scene and its track file; ``+scene=schema`` (which Hydra lists
    as an option of the group) is the group's schema, not a scene.

    Raises:
        ConfigError: the first unset key.
    """
    for key in _REQUIRED_KEYS:
        if _value(scene_cfg, key) is not None:
            continue
        if key == "name":
            raise ConfigError("scene.name", "not set: a scene option must name its scene (+scene=schema is the scene "
                              f"group's schema, not a scene; options: {', '.join(group_options('scene'))})")
        if key == "source.type":
            raise ConfigError("scene.source.type", f"not set: say which reader reads scene {_value(scene_cfg, 'name')}'s "
                              f"tracks (one of {', '.join(registered_sources())}; scenes/README.md)")
        raise ConfigError(f"scene.{key}", f"not set: the track file of scene {_value(scene_cfg, 'name')}, "
                          "relative to data_root")


def _value(node: Any, dotted: str) -> Any:
    """``node.<dotted>``, ``None`` when unset (``???``) or absent."""
    if isinstance(node, DictConfig):
        return OmegaConf.select(node, dotted, throw_on_missing=False)
    for part in dotted.split("."):
        node = getattr(node, part, None)
    return None if node == "???" else node


def _input_files(scene_cfg: SceneConfig, data_root: Path) -> dict[str, Path]:
    rel = {
        "source": scene_cfg.source.path,
        "groups": scene_cfg.source.groups,
        "world_tracks": scene_cfg.source.world_tracks,
        "homography": scene_cfg.homography,
        "obstacle_map": scene_cfg.obstacle_map,
    }
    files = {f"data/{p}": data_root / p for p in rel.values() if p}
    if scene_cfg.geometry:
        files[f"scenes/{scene_cfg.geometry}"] = SCENES_DIR / scene_cfg.geometry
    return files


def _sha256(path: Path) -> str:
    return sha256_file(path) if path.is_file() else "missing"


def load_scene(scene_cfg: SceneConfig, data_root: Path, cache_root: Path | None = None) -> Scene:
    """Read and check a scene (module docstring) and build (or reuse) its URDFs.

    Raises:
        FactoryError: any input file is missing or malformed, or a check refuses the scene (the
            message names the file or setting at fault).
    """
    check_scene_config(scene_cfg)
    data_root = Path(data_root)
    raw = load_scene_tracks(scene_cfg, data_root)
    started = time.perf_counter()
    if scene_cfg.homography and raw.tracks:
        check_handedness(scene_cfg, data_root, scene_homography(scene_cfg, data_root), raw)
    tracks, obstacles = _plausible_tracks(scene_cfg, data_root, raw)
    agreement = check_world_tracks(scene_cfg, data_root, tracks)
    geometry_path = SCENES_DIR / scene_cfg.geometry if scene_cfg.geometry else None
    boxes = load_scene_geometry(geometry_path) if geometry_path else ()
    walkway = walkway_report(tracks, obstacles, boxes)
    limits = to_typed(WalkwayLimits, scene_cfg.walkway, "scene.walkway")
    check_walkway(scene_cfg, walkway, limits, obstacles.bounds_m, geometry_path)
    log.info("scene %s: checks done in %.2f s", scene_cfg.name, time.perf_counter() - started)
    cache_root = cache_root or cache_dir()
    map_urdf = build_map_urdf(obstacles, boxes, scene_cfg.obstacle_height_m, cache_root)
    ground = ground_plane_urdf(obstacles.bounds_m, cache_root)
    inputs = {name: _sha256(path) for name, path in _input_files(scene_cfg, data_root).items()}
    return Scene(
        name=scene_cfg.name,
        tracks=tracks,
        obstacles=obstacles,
        boxes=boxes,
        map_urdf=map_urdf,
        ground_urdf=ground,
        inputs=inputs,
        walkway=walkway,
        world_tracks=agreement,
    )


def _plausible_tracks(scene_cfg: SceneConfig, data_root: Path, raw: TrackSet) -> tuple[TrackSet, ObstacleMap]:
    """The tracks that pass ``scene.plausibility``, and the obstacles (bounds from the map or the
    config when given, else from those tracks)."""
    rules = to_typed(PlausibilityRules, scene_cfg.plausibility, "scene.plausibility")
    source = resolve_input(data_root, scene_cfg.source.path, "scene.source.path")
    if scene_cfg.obstacle_map or scene_cfg.bounds_m is not None:
        obstacles = load_obstacle_map(scene_cfg, data_root, tracks=raw)
        return drop_implausible(raw, rules, obstacles.bounds_m, source), obstacles
    tracks = drop_implausible(raw, rules, None, source)
    return tracks, load_obstacle_map(scene_cfg, data_root, tracks=tracks)
