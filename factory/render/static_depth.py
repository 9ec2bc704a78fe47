"""Planar depth of the static scene computed in numpy: vertical prisms seen by a level camera.

Every static obstacle of a scene is a vertical prism — a footprint polygon (holes allowed)
extruded from ``base_z_m`` to ``top_z_m`` (map blobs, authored boxes and walls) — and the camera
is level, so a pixel's ray and a prism meet in closed form, column by column. This replaces
TinyRenderer's rasterisation of the map (7-13 ms per 320x240 frame on Hotel/ETH) by ~0.5 ms of
numpy (CPU, Hotel; ETH ~0.3 ms). The semantics follow what TinyRenderer draws:

* Faces are one-sided (TinyRenderer culls back faces): a camera inside a prism does not see it
  (it sees what lies beyond, as TinyRenderer does); a wall is drawn only where its outward side
  faces the camera.
* Surfaces nearer than ``near_m`` are clipped; anything at or beyond ``max_range_m`` reads
  ``max_range_m``.
* Pixels are sampled where TinyRenderer samples them
  (:meth:`~factory.render.camera.CameraSpec.column_left_slopes`, ``row_up_slopes``).

Two kinds of prism are handled differently:

* **Spanning** prisms (``base_z_m <= eye <= top_z_m``, nearly all of them): the first visible
  surface along a column is the nearest front-facing wall crossing; it covers one contiguous
  band of rows (from where the ray passes under the top to where it passes over the base).
  Prisms sharing (base, top) form one group: per group, the nearest crossing of each column,
  drawn over its band.
* **Off-level** prisms (entirely above or below the eye: canopies, roofs, benches): their caps
  are visible, so each convex piece of their footprint (the footprint itself if convex, else its
  constrained triangulation) is intersected as a solid: Cyrus-Beck clipping of each column's
  ray, then each row's height interval.

Bound, measured against TinyRenderer's rasterisation of the same URDFs
(tests/factory/render/test_static_depth.py; 450 views of Hotel, ETH and Zara01 from track points and
random poses): no pixel off by more than 1 cm, and at most 0.07 mm elsewhere (float32 z-buffer
precision). A pixel on a silhouette edge can in principle flip (the rasteriser's coverage test and
the closed form round differently); the tests allow 1e-4 of the pixels for that.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from factory.render.camera import CameraSpec

logger = logging.getLogger(__name__)

_EPS_M: Final = 1e-9  # heights closer than this count as equal (prism spans the eye level)
_INF32: Final = np.float32(np.inf)


@dataclass(frozen=True)
class Prism:
    """A vertical prism, world metres.

    Attributes:
        footprint: ground-plane polygon (holes allowed), world (x, y) metres.
        base_z_m: height of the bottom face.
        top_z_m: height of the top face (> base_z_m).
        name: for messages.
    """

    footprint: Polygon
    base_z_m: float
    top_z_m: float
    name: str = ""

    def spans(self, eye_height_m: float) -> bool:
        """True if the eye level passes through the prism (its caps are never seen)."""
        return self.base_z_m <= eye_height_m + _EPS_M and self.top_z_m >= eye_height_m - _EPS_M


@dataclass(frozen=True)
class _Walls:
    """Oriented boundary edges of the spanning prisms, grouped by (base, top); (E, ...) arrays."""

    start_m: np.ndarray  # (E, 2) edge start A
    step_m: np.ndarray  # (E, 2) B - A; the outward side is to the right (CCW shells, CW holes)
    group: np.ndarray  # (E,) int, sorted
    base_z_m: np.ndarray  # (G,)
    top_z_m: np.ndarray  # (G,)


@dataclass(frozen=True)
class _Piece:
    """A convex piece of an off-level prism's footprint (Cyrus-Beck half-planes)."""

    point_m: np.ndarray  # (K, 2) a point on each edge line
    normal: np.ndarray  # (K, 2) outward edge normals
    centre_m: np.ndarray  # (2,) bounding-circle centre
    radius_m: float
    base_z_m: float
    top_z_m: float


@dataclass(frozen=True)
class _Rays:
    """One view's column rays: origin, forward and left unit vectors, per-column slopes."""

    origin_m: np.ndarray  # (2,)
    forward: np.ndarray  # (2,)
    left: np.ndarray  # (2,)
    slopes: np.ndarray = field(repr=False)  # (W,) left per forward


class StaticDepth:
    """Depth images of a fixed set of prisms (plus, optionally, the flat ground) from any pose.

    Args:
        camera: the level depth camera.
        prisms: the static scene.
        ground: composite the infinite ground plane z = 0 (``CameraSpec.ground_depth_m``).
    """

    def __init__(self, camera: CameraSpec, prisms: Sequence[Prism], ground: bool = True) -> None:
        self.camera = camera
        self.prisms = tuple(prisms)
        self._ground = ground
        eye = camera.eye_height_m
        self._walls = _build_walls([p for p in self.prisms if p.spans(eye)])
        self._pieces = tuple(piece for p in self.prisms if not p.spans(eye) for piece in _convex_pieces(p))
        slopes = camera.row_up_slopes()
        self._n_up = int(np.count_nonzero(slopes >= 0.0))  # rows 0.._n_up-1 look level or up
        self._up_slopes = slopes[: self._n_up]
        self._down_slopes = -slopes[self._n_up :]  # > 0, increasing
        self._up_slopes32 = self._up_slopes.astype(np.float32)[:, None]
        self._down_slopes32 = self._down_slopes.astype(np.float32)[:, None]
        self._piece_rows = [self._rows_of_piece(piece) for piece in self._pieces]
        self._blank = np.full((camera.height_px, camera.width_px), np.float32(camera.max_range_m))
        if ground:
            np.minimum(self._blank, camera.ground_depth_m(), out=self._blank)
        logger.debug(
            "static depth: %d prisms, %d wall edges in %d groups, %d off-level pieces",
            len(self.prisms), len(self._walls.group), len(self._walls.top_z_m), len(self._pieces),
        )  # fmt: skip

    def depth_m(self, x_m: float, y_m: float, heading_rad: float) -> np.ndarray:
        """Planar depth of the prisms (and ground) from a level camera at eye height.

        Args:
            x_m, y_m: camera ground position, world metres.
            heading_rad: viewing direction, counter-clockwise from world +x.

        Returns:
            (H, W) float32 metres (a new array); ``max_range_m`` where nothing is in range.
        """
        cos_h, sin_h = math.cos(heading_rad), math.sin(heading_rad)
        rays = _Rays(
            origin_m=np.array([x_m, y_m]),
            forward=np.array([cos_h, sin_h]),
            left=np.array([-sin_h, cos_h]),
            slopes=self.camera.column_left_slopes(),
        )
        image = self._blank.copy()
        self._draw_walls(rays, image)
        for index in range(len(self._pieces)):
            self._draw_piece(rays, index, image)
        return image

    # ----------------------------------------------------------------------------- walls

    def _draw_walls(self, rays: _Rays, image: np.ndarray) -> None:
        """Nearest front-facing wall per column and group, drawn over its band of rows.

        A group's wall at planar depth ``d`` is seen on the level/up rows while the ray is still
        below its top (``slope * d <= top - eye``) and on the down rows until the ray passes under
        its base (``-slope * d <= eye - base``); with the ground drawn and the base on it, the
        rows past the base see the nearer ground anyway, so the down rows need no test.
        """
        nearest = self._nearest_walls(rays)
        if nearest is None:
            return
        groups, depth = nearest  # (G',), (W, G') metres, inf = no wall
        eye, n_up = self.camera.eye_height_m, self._n_up
        floor = np.full(self.camera.width_px, np.inf, dtype=np.float32)
        for j, g in enumerate(groups):
            hit = np.flatnonzero(np.isfinite(depth[:, j]))
            if hit.size == 0:
                continue
            cols = slice(int(hit[0]), int(hit[-1]) + 1)
            d = depth[cols, j].astype(np.float32)
            up = image[:n_up, cols]
            with np.errstate(invalid="ignore"):  # 0 * inf on the level row: no wall there anyway
                band = self._up_slopes32 * d <= np.float32(self._walls.top_z_m[g] - eye)
            np.minimum(up, np.where(band, d, _INF32), out=up)
            base = self._walls.base_z_m[g]
            if self._ground and base <= 0.0:
                np.minimum(floor[cols], d, out=floor[cols])
                continue
            down = image[n_up:, cols]
            with np.errstate(invalid="ignore"):
                band = self._down_slopes32 * d <= np.float32(eye - base)
            np.minimum(down, np.where(band, d, _INF32), out=down)
        np.minimum(image[n_up:], floor[None, :], out=image[n_up:])

    def _nearest_walls(self, rays: _Rays) -> tuple[np.ndarray, np.ndarray] | None:
        """Per column, the planar depth of the nearest front-facing crossing of each wall group.

        Returns:
            (group indices present, (W, G') float64 metres with inf where no crossing), or None.
        """
        walls, cam = self._walls, self.camera
        w = walls.start_m - rays.origin_m  # (E, 2) eye -> edge start
        u = walls.step_m
        cross_wu = w[:, 0] * u[:, 1] - w[:, 1] * u[:, 0]  # < 0: the eye is on the outward side
        keep = (cross_wu < 0) & _segment_in_frustum(w, w + u, rays, cam)
        if not keep.any():
            return None
        w, u, cross_wu, group = w[keep], u[keep], cross_wu[keep], walls.group[keep]
        slopes = rays.slopes[:, None]
        # Ray direction dir = forward + slope * left; den = cross(dir, u) < 0 for a front face.
        den = _cross(rays.forward, u)[None, :] + slopes * _cross(rays.left, u)[None, :]
        # Position along the edge s = cross(w, dir) / den must lie in [0, 1].
        s_num = _cross_rows(w, rays.forward)[None, :] + slopes * _cross_rows(w, rays.left)[None, :]
        ok = (den < 0) & (s_num <= 0) & (s_num >= den) & (cross_wu[None, :] <= cam.near_m * den)
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = np.where(ok, cross_wu[None, :] / den, np.inf)
        starts = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
        return group[starts], np.minimum.reduceat(depth, starts, axis=1)

    # ----------------------------------------------------------------------------- off-level

    def _draw_piece(self, rays: _Rays, index: int, image: np.ndarray) -> None:
        """A convex off-level solid: its first surface on each row of the columns it is under/over."""
        cam, piece = self.camera, self._pieces[index]
        if not cam.in_view(*_frustum_coords(piece.centre_m - rays.origin_m, rays), piece.radius_m):
            return
        t_in, t_out = _clip_columns(rays, piece)
        hit = np.flatnonzero((t_in <= t_out) & (t_out >= cam.near_m))
        if hit.size == 0:
            return
        cols = slice(int(hit[0]), int(hit[-1]) + 1)
        rows = slice(0, self._n_up) if piece.base_z_m > cam.eye_height_m else slice(self._n_up, cam.height_px)
        enter, leave = self._piece_rows[index]  # (rows, 1) float32
        start = np.maximum(t_in[cols].astype(np.float32), enter)
        end = np.minimum(t_out[cols].astype(np.float32), leave)
        seen = (start <= end) & (start >= np.float32(cam.near_m))
        block = image[rows, cols]
        np.minimum(block, np.where(seen, start, _INF32), out=block)

    def _rows_of_piece(self, piece: _Piece) -> tuple[np.ndarray, np.ndarray]:
        """Planar depths where the rows' rays reach a piece's near and far face heights.

        Above the eye the rays rise (level/up rows): they reach the base first; below it they fall
        (down rows) and reach the top first. Rows that never reach the piece get inf.

        Returns:
            (enter, leave), each (rows, 1) float32 metres.
        """
        eye = self.camera.eye_height_m
        if piece.base_z_m > eye:
            slopes, near_z, far_z = self._up_slopes, piece.base_z_m, piece.top_z_m
        else:
            slopes, near_z, far_z = -self._down_slopes, piece.top_z_m, piece.base_z_m
        with np.errstate(divide="ignore", invalid="ignore"):
            enter = np.where(slopes != 0, (near_z - eye) / slopes, np.inf)
            leave = np.where(slopes != 0, (far_z - eye) / slopes, np.inf)
        return enter.astype(np.float32)[:, None], leave.astype(np.float32)[:, None]


def scene_prisms(polygons: Sequence[Polygon], height_m: float, boxes: Sequence) -> tuple[Prism, ...]:
    """The prisms of a scene: obstacle polygons extruded from 0 to ``height_m`` plus boxes.

    Args:
        polygons: obstacle footprints, world metres (``ObstacleMap.shapes()``).
        height_m: obstacle extrusion height (``scene.obstacle_height_m``).
        boxes: :class:`factory.scene.geometry.Box` items.
    """
    prisms = [Prism(p, 0.0, float(height_m), f"obstacle_{i}") for i, p in enumerate(polygons)]
    prisms += [Prism(Polygon(b.corners_m()), float(b.base_z_m), float(b.top_z_m), b.name) for b in boxes]
    return tuple(prisms)


# --------------------------------------------------------------------------------- geometry


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """cross(a, b) for one vector ``a`` (2,) and rows ``b`` (N, 2)."""
    return a[0] * b[:, 1] - a[1] * b[:, 0]


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """cross(a, b) for rows ``a`` (N, 2) and one vector ``b`` (2,)."""
    return a[:, 0] * b[1] - a[:, 1] * b[0]


def _frustum_coords(points: np.ndarray, rays: _Rays) -> tuple[np.ndarray, np.ndarray]:
    """(forward, left) camera coordinates of eye-relative points (N, 2)."""
    return points @ rays.forward, points @ rays.left


def _segment_in_frustum(a: np.ndarray, b: np.ndarray, rays: _Rays, cam: CameraSpec) -> np.ndarray:
    """(N,) False where segment a-b (eye-relative) lies wholly outside one frustum half-plane."""
    fa, la = _frustum_coords(a, rays)
    fb, lb = _frustum_coords(b, rays)
    tan_half = math.tan(math.radians(cam.hfov_deg) / 2.0)
    outside = (
        ((fa < cam.near_m) & (fb < cam.near_m))
        | ((fa > cam.max_range_m) & (fb > cam.max_range_m))
        | ((la > fa * tan_half) & (lb > fb * tan_half))
        | ((-la > fa * tan_half) & (-lb > fb * tan_half))
    )
    return ~outside


def _clip_columns(rays: _Rays, piece: _Piece) -> tuple[np.ndarray, np.ndarray]:
    """Cyrus-Beck: planar-depth interval of each column ray inside a convex footprint, (W,) x 2."""
    rel = piece.point_m - rays.origin_m  # (K, 2)
    num = np.einsum("kj,kj->k", piece.normal, rel)  # inside: normal . (p - point) <= 0
    den = (piece.normal @ rays.forward)[None, :] + rays.slopes[:, None] * (piece.normal @ rays.left)[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = num[None, :] / den
    t_in = np.where(den < 0, bound, -np.inf).max(axis=1)
    t_out = np.where(den > 0, bound, np.inf).min(axis=1)
    parallel_outside = ((den == 0) & (num[None, :] < 0)).any(axis=1)
    t_in[parallel_outside] = np.inf
    return t_in, t_out


def _build_walls(prisms: Sequence[Prism]) -> _Walls:
    keys = sorted({(p.base_z_m, p.top_z_m) for p in prisms})
    index = {k: i for i, k in enumerate(keys)}
    starts, steps, groups = [], [], []
    for prism in sorted(prisms, key=lambda p: index[(p.base_z_m, p.top_z_m)]):
        g = index[(prism.base_z_m, prism.top_z_m)]
        for part in _polygons(prism.footprint):
            oriented = orient(part, sign=1.0)  # exterior CCW, holes CW: outward is on the right
            for ring in (oriented.exterior, *oriented.interiors):
                xy = np.asarray(ring.coords, dtype=np.float64)  # closed: last == first
                starts.append(xy[:-1])
                steps.append(np.diff(xy, axis=0))
                groups.append(np.full(len(xy) - 1, g))
    if not starts:
        empty = np.zeros((0, 2))
        return _Walls(empty, empty, np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))
    return _Walls(
        start_m=np.vstack(starts),
        step_m=np.vstack(steps),
        group=np.concatenate(groups),
        base_z_m=np.array([k[0] for k in keys]),
        top_z_m=np.array([k[1] for k in keys]),
    )


def _convex_pieces(prism: Prism) -> list[_Piece]:
    """The footprint as convex pieces: itself if convex, else its constrained triangulation."""
    pieces = []
    for part in _polygons(prism.footprint):
        convex = not part.interiors and part.convex_hull.area - part.area <= 1e-12 * max(part.area, 1.0)
        shapes = [part] if convex else list(shapely.constrained_delaunay_triangles(part).geoms)
        for shape in shapes:
            ring = np.asarray(orient(shape, sign=1.0).exterior.coords, dtype=np.float64)
            step = np.diff(ring, axis=0)
            keep = np.hypot(step[:, 0], step[:, 1]) > 0
            normal = np.stack([step[keep, 1], -step[keep, 0]], axis=1)  # right of a->b: outward
            centre = ring[:-1].mean(axis=0)
            radius = float(np.hypot(*(ring[:-1] - centre).T).max())
            pieces.append(_Piece(ring[:-1][keep], normal, centre, radius, prism.base_z_m, prism.top_z_m))
    return pieces


def _polygons(geometry: object) -> list[Polygon]:
    """The non-empty polygons of a Polygon or MultiPolygon."""
    parts = getattr(geometry, "geoms", [geometry])
    return [p for p in parts if isinstance(p, Polygon) and not p.is_empty]
