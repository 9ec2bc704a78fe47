"""Static world URDFs: obstacle polygons extruded to meshes, authored boxes, and a ground plane.

:func:`build_map_urdf` writes one link per obstacle polygon (a closed triangle mesh OBJ: walls,
top and bottom caps, holes respected) and one link per authored box, all fixed to an empty
root link. It has *no* ground: :func:`ground_plane_urdf` is a separate thin box so the world can
load (and the camera treat) the floor on its own. Collision shapes mirror the visuals (meshes
as concave static triangle meshes), so ``rayTest`` sees what the camera sees.

Files go to ``<cache_root>/<kind>/<sha256 of the inputs>/``, built in a temporary directory
and moved into place with one ``os.replace``: a worker sees a complete directory or none,
and an unchanged input is never rebuilt. All coordinates are world metres, z up, ground z = 0.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Final, Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from common.errors import ConfigError
from factory.scene.geometry import Box
from factory.scene.obstacles import Bounds, ObstacleMap

logger = logging.getLogger(__name__)

# Bump when the files written here change in any way, so old caches are not reused.
FORMAT_VERSION: Final = 1
MAP_URDF_NAME: Final = "map.urdf"
GROUND_URDF_NAME: Final = "ground.urdf"
OBSTACLE_COLOUR: Final = (0.55, 0.45, 0.40)  # brownish: obstacle-map blobs (benches, walls, poles)
GROUND_COLOUR: Final = (0.45, 0.45, 0.45)
# The floor extends past the map bounds by more than the camera range (7 m), so a walker at the
# edge of the map never sees it end.
GROUND_MARGIN_M: Final = 10.0
GROUND_THICKNESS_M: Final = 0.1  # the top face is at z = 0, the rest below ground


def build_map_urdf(
    obstacle_map: ObstacleMap, boxes: Sequence[Box], obstacle_height_m: float, cache_root: Path
) -> Path:
    """The URDF of a scene's static geometry (no ground), built once per distinct input.

    Args:
        obstacle_map: obstacle polygons (with holes), world metres.
        boxes: authored boxes, world metres.
        obstacle_height_m: height the obstacle polygons are extruded to, metres (> 0).
        cache_root: cache directory (``common.paths.cache_dir()`` or a test's tmp_path).

    Returns:
        Path of ``map.urdf``; its meshes sit next to it.

    Raises:
        ConfigError: a non-positive obstacle height.
    """
    if not obstacle_height_m > 0:
        raise ConfigError("scene.obstacle_height_m", f"must be > 0, got {obstacle_height_m}")
    shapes = obstacle_map.shapes()
    key = _digest(
        {
            "version": FORMAT_VERSION,
            "height_m": float(obstacle_height_m),
            "polygons": [_polygon_key(p) for p in shapes],
            "boxes": [_box_key(b) for b in boxes],
        }
    )
    files = {f"obstacle_{i}.obj": extrude_obj(p, obstacle_height_m) for i, p in enumerate(shapes)}
    files[MAP_URDF_NAME] = _map_urdf_text(len(shapes), boxes)
    out_dir = _publish(Path(cache_root) / "map_urdf" / key, files)
    logger.debug("map URDF for %d obstacles + %d boxes: %s", len(shapes), len(boxes), out_dir)
    return out_dir / MAP_URDF_NAME


def ground_plane_urdf(bounds_m: Bounds, cache_root: Path, margin_m: float = GROUND_MARGIN_M) -> Path:
    """A thin static box whose top face (z = 0) covers ``bounds_m`` plus ``margin_m`` all round.

    Args:
        bounds_m: (xmin, xmax, ymin, ymax), world metres.
        cache_root: cache directory.
        margin_m: extra floor beyond the bounds on every side, metres.
    """
    xmin, xmax, ymin, ymax = (float(v) for v in bounds_m)
    size = (xmax - xmin + 2 * margin_m, ymax - ymin + 2 * margin_m, GROUND_THICKNESS_M)
    origin = ((xmin + xmax) / 2, (ymin + ymax) / 2, -GROUND_THICKNESS_M / 2)
    key = _digest({"version": FORMAT_VERSION, "size": size, "origin": origin})
    body = _box_link("ground", size, origin, 0.0, GROUND_COLOUR)
    text = f'<?xml version="1.0"?>\n<robot name="ground">\n{body}</robot>\n'
    out_dir = _publish(Path(cache_root) / "ground_urdf" / key, {GROUND_URDF_NAME: text})
    return out_dir / GROUND_URDF_NAME


def extrude_obj(polygon: Polygon, height_m: float) -> str:
    """A closed, outward-facing triangle mesh of ``polygon`` from z = 0 to ``height_m``, as OBJ text.

    Args:
        polygon: footprint in world metres; holes become inner walls.
        height_m: extrusion height, metres.
    """
    polygon = orient(polygon, sign=1.0)  # exterior CCW, holes CW
    vertices: list[tuple[float, float, float]] = []
    index: dict[tuple[float, float, float], int] = {}

    def vid(x: float, y: float, z: float) -> int:
        key = (float(x), float(y), float(z))
        if key not in index:
            index[key] = len(vertices)
            vertices.append(key)
        return index[key]

    faces: list[tuple[int, int, int]] = []
    for ring in [polygon.exterior, *polygon.interiors]:
        pts = np.asarray(ring.coords)[:-1]
        for (ax, ay), (bx, by) in zip(pts, np.roll(pts, -1, axis=0)):
            a0, b0, b1, a1 = vid(ax, ay, 0), vid(bx, by, 0), vid(bx, by, height_m), vid(ax, ay, height_m)
            faces += [(a0, b0, b1), (a0, b1, a1)]  # normal to the right of a->b: outward
    for tri in shapely.constrained_delaunay_triangles(polygon).geoms:
        (x0, y0), (x1, y1), (x2, y2) = np.asarray(tri.exterior.coords)[:3]
        if (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0) < 0:
            (x1, y1), (x2, y2) = (x2, y2), (x1, y1)
        faces.append((vid(x0, y0, height_m), vid(x1, y1, height_m), vid(x2, y2, height_m)))  # top, up
        faces.append((vid(x0, y0, 0), vid(x2, y2, 0), vid(x1, y1, 0)))  # bottom, down
    return _obj_text(np.array(vertices), faces)


def _obj_text(vertices: np.ndarray, faces: list[tuple[int, int, int]]) -> str:
    """OBJ with one flat normal per face (1-based indices)."""
    lines = ["# socnav-factory extruded obstacle, world metres"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    tri = vertices[np.array(faces)]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in normals]
    lines += [f"f {a + 1}//{k + 1} {b + 1}//{k + 1} {c + 1}//{k + 1}" for k, (a, b, c) in enumerate(faces)]
    return "\n".join(lines) + "\n"


def _map_urdf_text(n_obstacles: int, boxes: Sequence[Box]) -> str:
    parts = ['<?xml version="1.0"?>\n<robot name="map">\n  <link name="base"/>\n']
    for i in range(n_obstacles):
        parts.append(_mesh_link(f"obstacle_{i}", f"obstacle_{i}.obj", OBSTACLE_COLOUR))
        parts.append(_fixed_joint(f"obstacle_{i}"))
    for k, box in enumerate(boxes):
        name = f"box_{k}_{_safe(box.name)}"
        origin = (box.centre_m[0], box.centre_m[1], box.base_z_m + box.size_m[2] / 2)
        parts.append(_box_link(name, box.size_m, origin, math.radians(box.yaw_deg), box.colour))
        parts.append(_fixed_joint(name))
    parts.append("</robot>\n")
    return "".join(parts)


# Mass 0: static links (and PyBullet only uses concave triangle meshes for static shapes).
_STATIC_INERTIAL: Final = (
    '    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>\n'
)


def _material(name: str, rgb: Sequence[float]) -> str:
    r, g, b = rgb
    return f'<material name="{name}"><color rgba="{r:.3f} {g:.3f} {b:.3f} 1"/></material>'


def _mesh_link(name: str, filename: str, rgb: Sequence[float]) -> str:
    geometry = f'<geometry><mesh filename="{filename}" scale="1 1 1"/></geometry>'
    return (
        f'  <link name="{name}">\n{_STATIC_INERTIAL}'
        f"    <visual>{geometry}{_material(name, rgb)}</visual>\n"
        f'    <collision concave="yes">{geometry}</collision>\n  </link>\n'
    )


def _box_link(name: str, size: Sequence[float], xyz: Sequence[float], yaw_rad: float, rgb: Sequence[float]) -> str:
    origin = '<origin xyz="{:.6f} {:.6f} {:.6f}" rpy="0 0 {:.9f}"/>'.format(*xyz, yaw_rad)
    geometry = '<geometry><box size="{:.6f} {:.6f} {:.6f}"/></geometry>'.format(*size)
    return (
        f'  <link name="{name}">\n{_STATIC_INERTIAL}'
        f"    <visual>{origin}{geometry}{_material(name, rgb)}</visual>\n"
        f"    <collision>{origin}{geometry}</collision>\n  </link>\n"
    )


def _fixed_joint(child: str) -> str:
    return f'  <joint name="{child}_joint" type="fixed"><parent link="base"/><child link="{child}"/></joint>\n'


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", name)


def _polygon_key(polygon: Polygon) -> dict:
    return {
        "exterior": np.asarray(polygon.exterior.coords).round(9).tolist(),
        "holes": [np.asarray(r.coords).round(9).tolist() for r in polygon.interiors],
    }


def _box_key(box: Box) -> list:
    return [box.name, list(box.centre_m), list(box.size_m), box.yaw_deg, box.base_z_m, list(box.colour)]


def _digest(inputs: dict) -> str:
    """First 24 hex digits (96 bits) of the sha256 of the inputs' canonical JSON."""
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()[:24]


def _publish(out_dir: Path, files: dict[str, str]) -> Path:
    """Write ``files`` into ``out_dir`` all at once, unless a complete copy is already there.

    The files are written to a temporary sibling directory, then renamed to ``out_dir`` in one
    ``os.replace``; if another process got there first, its (identical) copy is kept.
    """
    marker = out_dir / next(n for n in files if n.endswith(".urdf"))
    if marker.is_file():
        return out_dir
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}-", dir=out_dir.parent))
    try:
        for name, text in files.items():
            (tmp / name).write_text(text)
        if out_dir.exists() and not marker.is_file():
            shutil.rmtree(out_dir, ignore_errors=True)  # left incomplete by hand; never by us
        try:
            os.replace(tmp, out_dir)
            logger.info("wrote %s", out_dir)
        except OSError:
            if not marker.is_file():  # lost a race but the winner's copy is not there: a real error
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out_dir
