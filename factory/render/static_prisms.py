"""Find the vertical prisms among a loaded PyBullet body's visual shapes.

:class:`factory.render.world.World` depth-renders its static map in numpy
(:class:`factory.render.static_depth.StaticDepth`) instead of rasterising it. Rather than trusting a
second description of the scene, it reads back what PyBullet actually loaded: every visual of a
static body is checked, and a link whose visuals are all vertical prisms is handed to the numpy
renderer (and hidden from TinyRenderer); any other link stays rasterised. Recognised:

* boxes (``GEOM_BOX``) rotated about the vertical axis only;
* triangle meshes (``GEOM_MESH``, OBJ files) whose vertices lie on two heights and whose faces are
  horizontal or vertical, with the same footprint on top and bottom — which is exactly what
  :func:`factory.scene.map_urdf.extrude_obj` writes. The footprint is the union of the top faces.

Poses: a visual's local frame is relative to its link's inertial frame, which is what
``getBasePositionAndOrientation`` / ``getLinkState(...)[0:2]`` return.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import shapely
from shapely.geometry import Polygon

from common.quiet import quiet_fds
from factory.render.static_depth import Prism

with quiet_fds(stdout=True, stderr=True):
    import pybullet as pb

logger = logging.getLogger(__name__)

_LEVEL_TOL_M: Final = 1e-6  # vertices this close in height are on the same level
_VERTICAL_TOL: Final = 1e-9  # |R[2, 2] - 1| below this: the frame keeps z vertical
_AREA_TOL: Final = 1e-6  # relative footprint mismatch (top vs bottom faces) still a prism


@dataclass(frozen=True)
class BodyPrisms:
    """A body's visuals, split by how they are drawn.

    Attributes:
        prisms: the prisms of the analytic links, world metres.
        analytic_links: links (``-1`` = base) whose visuals are all prisms.
        raster_links: links with at least one visual that is not (they stay rasterised).
    """

    prisms: tuple[Prism, ...]
    analytic_links: tuple[int, ...]
    raster_links: tuple[int, ...]


def body_prisms(body: int, client: int) -> BodyPrisms:
    """Split a (static, already posed) body's visual shapes into prisms and the rest.

    Args:
        body: PyBullet body unique id.
        client: physicsClientId.
    """
    by_link: dict[int, list[Prism | None]] = {}
    for row in pb.getVisualShapeData(body, physicsClientId=client):
        link, geom, dims, mesh_file, local_pos, local_orn = row[1], row[2], row[3], row[4], row[5], row[6]
        frame = _compose(_link_frame(body, link, client), (local_pos, local_orn))
        name = f"body {body} link {link}"
        prism = None
        if geom == pb.GEOM_BOX:
            prism = _box_prism(frame, dims, name)
        elif geom == pb.GEOM_MESH and mesh_file:
            prism = _mesh_prism(frame, dims, Path(mesh_file.decode()), name)
        by_link.setdefault(link, []).append(prism)
    analytic = tuple(sorted(k for k, v in by_link.items() if all(p is not None for p in v)))
    raster = tuple(sorted(k for k in by_link if k not in analytic))
    prisms = tuple(p for k in analytic for p in by_link[k] if p is not None)
    if raster:
        logger.info("body %d: links %s are not vertical prisms and stay rasterised", body, list(raster))
    return BodyPrisms(prisms, analytic, raster)


# A rigid frame: (position (3,), rotation matrix (3, 3)).
_Frame = tuple[np.ndarray, np.ndarray]


def _link_frame(body: int, link: int, client: int) -> _Frame:
    if link < 0:
        pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=client)
    else:
        pos, orn = pb.getLinkState(body, link, physicsClientId=client)[:2]
    return np.asarray(pos, dtype=np.float64), _rotation(orn)


def _rotation(quat_xyzw: tuple[float, ...]) -> np.ndarray:
    return np.asarray(pb.getMatrixFromQuaternion(quat_xyzw), dtype=np.float64).reshape(3, 3)


def _compose(parent: _Frame, local: tuple[tuple[float, ...], tuple[float, ...]]) -> _Frame:
    pos, rot = parent
    return pos + rot @ np.asarray(local[0], dtype=np.float64), rot @ _rotation(local[1])


def _box_prism(frame: _Frame, size_m: tuple[float, ...], name: str) -> Prism | None:
    pos, rot = frame
    if abs(rot[2, 2] - 1.0) > _VERTICAL_TOL:
        return None
    half = np.asarray(size_m[:2], dtype=np.float64) / 2.0
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
    xy = corners @ rot[:2, :2].T + pos[:2]
    half_z = float(size_m[2]) / 2.0
    return Prism(Polygon(xy), float(pos[2]) - half_z, float(pos[2]) + half_z, name)


def _mesh_prism(frame: _Frame, scale: tuple[float, ...], path: Path, name: str) -> Prism | None:
    pos, rot = frame
    if abs(rot[2, 2] - 1.0) > _VERTICAL_TOL or not path.is_file():
        return None
    vertices, faces = _read_obj(path)
    if len(faces) == 0:
        return None
    world = (vertices * np.asarray(scale, dtype=np.float64)) @ rot.T + pos
    z = world[:, 2]
    low, high = float(z.min()), float(z.max())
    on_low, on_high = np.abs(z - low) <= _LEVEL_TOL_M, np.abs(z - high) <= _LEVEL_TOL_M
    if high - low <= _LEVEL_TOL_M or not np.all(on_low | on_high):
        return None
    tri = world[faces]  # (F, 3, 3)
    e1, e2 = tri[:, 1, :2] - tri[:, 0, :2], tri[:, 2, :2] - tri[:, 0, :2]
    flat_area = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) / 2.0  # xy-projected area
    top, bottom = on_high[faces].all(axis=1), on_low[faces].all(axis=1)
    vertical = flat_area <= 1e-12
    if not np.all(top | bottom | vertical):
        return None
    roof = _union(tri[top & ~vertical, :, :2])
    floor = _union(tri[bottom & ~vertical, :, :2])
    if roof.is_empty or roof.symmetric_difference(floor).area > _AREA_TOL * roof.area:
        return None
    return Prism(roof, low, high, name)


def _union(triangles: np.ndarray) -> shapely.Geometry:
    polygons = [Polygon(t) for t in triangles]
    return shapely.union_all(polygons, grid_size=None) if polygons else Polygon()


def _read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and triangles (F, 3) of an OBJ file (polygons fanned into triangles)."""
    vertices: list[list[float]] = []
    faces: list[list[int]] = []
    for line in path.read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            vertices.append([float(v) for v in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) for p in parts[1:]]
            idx = [i - 1 if i > 0 else len(vertices) + i for i in idx]
            faces += [[idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1)]
    return np.asarray(vertices, dtype=np.float64).reshape(-1, 3), np.asarray(faces, dtype=np.int64).reshape(-1, 3)
