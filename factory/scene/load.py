"""A scene, loaded: tracks, obstacles, authored geometry and the map URDFs the world loads.

Everything here comes from the raw dataset files (through the scene's homography, applied once)
and ``scenes/<name>/geometry.yaml``; generated URDFs go to the cache, rebuilt when inputs change.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from common.hashing import sha256_file
from common.paths import SCENES_DIR, cache_dir
from factory.scene.geometry import Box, load_scene_geometry
from factory.scene.map_urdf import build_map_urdf, ground_plane_urdf
from factory.scene.obstacles import ObstacleMap, load_obstacle_map
from factory.sources.registry import load_scene_tracks
from factory.sources.tracks import TrackSet

if TYPE_CHECKING:
    from factory.config import SceneConfig


@dataclass(frozen=True)
class Scene:
    """Attributes:
    name: scene name (``hotel``, ``eth``, ``zara01``...).
    tracks: the dataset's raw (unresampled) world-frame tracks.
    obstacles: obstacle polygons and map bounds, world metres.
    boxes: hand-authored static geometry, world metres.
    map_urdf: URDF of the static obstacles and authored geometry.
    ground_urdf: URDF of the ground plane (z = 0), kept apart so the camera can treat it analytically.
    inputs: {file path relative to its root: sha256} of every input read (recorded in the manifest).
    """

    name: str
    tracks: TrackSet
    obstacles: ObstacleMap
    boxes: tuple[Box, ...]
    map_urdf: Path
    ground_urdf: Path
    inputs: dict[str, str]


def _input_files(scene_cfg: SceneConfig, data_root: Path) -> dict[str, Path]:
    rel = {
        "source": scene_cfg.source.path,
        "groups": scene_cfg.source.groups,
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
    """Read a scene's tracks and map and build (or reuse) its URDFs.

    Raises:
        FactoryError: any input file is missing or malformed (the message names it).
    """
    cache_root = cache_root or cache_dir()
    tracks = load_scene_tracks(scene_cfg, data_root)
    obstacles = load_obstacle_map(scene_cfg, data_root, tracks=tracks)
    boxes = load_scene_geometry(SCENES_DIR / scene_cfg.geometry) if scene_cfg.geometry else ()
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
    )
