"""Hand-authored static scene geometry (``scenes/<name>/geometry.yaml``), world metres.

The obstacle maps only outline what blocks walking at ground level; the authored geometry adds
what a walker *sees* (building fronts, shelters, parked cars) so first-person depth views are
not empty plains. The file holds two lists::

    boxes:
      - name: bench                  # unique, used in error messages and URDF link names
        centre_m: [-1.0, -8.9]       # x, y of the footprint centre
        size_m: [0.8, 2.5, 0.9]      # along the box's own x, y (before yaw) and height z
        yaw_deg: 0.0                 # optional, rotation about +z, counter-clockwise
        base_z_m: 0.0                # optional, height of the bottom face (> 0 for roofs)
        colour: [0.5, 0.5, 0.5]      # optional, RGB in [0, 1]
    walls:
      - name: facade
        points_m: [[5.2, -10.5], [5.2, 5.0]]   # polyline, >= 2 points
        thickness_m: 0.3
        height_m: 3.5
        base_z_m: 0.0                # optional
        colour: [0.8, 0.8, 0.75]     # optional

Walls become one box per segment (each lengthened by half the thickness at both ends so that
corners close). :func:`load_scene_geometry` returns boxes only. Boxes with ``base_z_m`` at or
above ``OVERHEAD_CLEARANCE_M`` (canopies, roofs) are seen by the camera but do not block walking:
:func:`walking_footprints` gives the footprints of the others, for planners and checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Sequence

import numpy as np
import yaml

from common.errors import InputFileError
from common.paths import SCENES_DIR

DEFAULT_COLOUR: Final = (0.6, 0.6, 0.6)  # neutral grey (only RGB previews see colours)
# A box whose bottom face is at least this high is overhead (canopy, roof, lintel): people walk
# under it. Above the tallest body the factory animates (humans.height_m = 1.75 m) plus headroom.
OVERHEAD_CLEARANCE_M: Final = 2.2
_BOX_KEYS: Final = {"name", "centre_m", "size_m", "yaw_deg", "base_z_m", "colour"}
_WALL_KEYS: Final = {"name", "points_m", "thickness_m", "height_m", "base_z_m", "colour"}
_TOP_KEYS: Final = {"boxes", "walls"}


@dataclass(frozen=True)
class Box:
    """A static box, world metres.

    Attributes:
        name: unique within the scene.
        centre_m: (x, y) of the footprint centre.
        size_m: (length along the box's x, width along its y, height), all > 0.
        yaw_deg: rotation of the box about +z, counter-clockwise, degrees.
        base_z_m: height of the bottom face above the ground (0 = standing on it).
        colour: (r, g, b) in [0, 1].
    """

    name: str
    centre_m: tuple[float, float]
    size_m: tuple[float, float, float]
    yaw_deg: float = 0.0
    base_z_m: float = 0.0
    colour: tuple[float, float, float] = DEFAULT_COLOUR

    def corners_m(self) -> np.ndarray:
        """Footprint corners: (4, 2) float64 world metres, counter-clockwise."""
        half = np.array([self.size_m[0], self.size_m[1]]) / 2
        local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
        yaw = math.radians(self.yaw_deg)
        rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        return local @ rot.T + np.asarray(self.centre_m, dtype=np.float64)

    @property
    def top_z_m(self) -> float:
        """Height of the top face, metres."""
        return self.base_z_m + self.size_m[2]

    @property
    def blocks_walking(self) -> bool:
        """True unless the box is overhead (bottom face at or above ``OVERHEAD_CLEARANCE_M``)."""
        return self.base_z_m < OVERHEAD_CLEARANCE_M


@dataclass(frozen=True)
class Wall:
    """A wall along a polyline, world metres.

    Attributes:
        name: unique within the scene.
        points_m: ((x, y), ...) polyline vertices, at least two.
        thickness_m: wall thickness (centred on the polyline), > 0.
        height_m: wall height, > 0.
        base_z_m: height of the bottom face.
        colour: (r, g, b) in [0, 1].
    """

    name: str
    points_m: tuple[tuple[float, float], ...]
    thickness_m: float
    height_m: float
    base_z_m: float = 0.0
    colour: tuple[float, float, float] = DEFAULT_COLOUR

    def to_boxes(self) -> tuple[Box, ...]:
        """One box per segment, named ``<name>_<k>``, lengthened by the thickness to close corners."""
        boxes = []
        for k, (a, b) in enumerate(zip(self.points_m[:-1], self.points_m[1:])):
            dx, dy = b[0] - a[0], b[1] - a[1]
            boxes.append(
                Box(
                    name=f"{self.name}_{k}",
                    centre_m=((a[0] + b[0]) / 2, (a[1] + b[1]) / 2),
                    size_m=(math.hypot(dx, dy) + self.thickness_m, self.thickness_m, self.height_m),
                    yaw_deg=math.degrees(math.atan2(dy, dx)),
                    base_z_m=self.base_z_m,
                    colour=self.colour,
                )
            )
        return tuple(boxes)


def load_scene_geometry(path: str | Path) -> tuple[Box, ...]:
    """Read a geometry YAML into boxes (walls converted), in file order: boxes, then walls.

    Args:
        path: the YAML file; a relative path is taken relative to ``scenes/``.

    Raises:
        InputFileError: missing file, bad YAML, or a bad entry (the message names the item).
    """
    path = Path(path)
    if not path.is_absolute():
        path = SCENES_DIR / path
    if not path.is_file():
        raise InputFileError(path, "scene geometry file not found")
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        line = exc.problem_mark.line + 1 if getattr(exc, "problem_mark", None) else None
        raise InputFileError(path, f"not valid YAML ({getattr(exc, 'problem', exc)})", line) from None
    if not isinstance(doc, dict) or set(doc) - _TOP_KEYS:
        extra = sorted(set(doc) - _TOP_KEYS) if isinstance(doc, dict) else type(doc).__name__
        raise InputFileError(path, f"expected a mapping with 'boxes' and/or 'walls', got {extra}")
    boxes = [_parse_box(path, i, item) for i, item in enumerate(_items(path, doc, "boxes"))]
    walls = [_parse_wall(path, i, item) for i, item in enumerate(_items(path, doc, "walls"))]
    _check_unique(path, [b.name for b in boxes] + [w.name for w in walls])
    result = tuple(boxes) + tuple(b for wall in walls for b in wall.to_boxes())
    _check_unique(path, [b.name for b in result])  # a box named like a wall segment, e.g. facade_0
    return result


def walking_footprints(boxes: Sequence[Box]) -> tuple[np.ndarray, ...]:
    """Footprints of the boxes that block walking: each (4, 2) float64 world metres, CCW."""
    return tuple(b.corners_m() for b in boxes if b.blocks_walking)


def _items(path: Path, doc: dict, key: str) -> list:
    items = doc.get(key) or []
    if not isinstance(items, list):
        raise InputFileError(path, f"'{key}' must be a list, got {type(items).__name__}")
    return items


def _parse_box(path: Path, index: int, item: Any) -> Box:
    where = _Where(path, "boxes", index, item)
    fields = where.mapping(_BOX_KEYS, required={"name", "centre_m", "size_m"})
    size = where.numbers(fields["size_m"], "size_m", count=3)
    if min(size) <= 0:
        where.fail(f"size_m must be positive, got {list(size)}")
    return Box(
        name=where.name,
        centre_m=where.numbers(fields["centre_m"], "centre_m", count=2),
        size_m=size,
        yaw_deg=where.number(fields.get("yaw_deg", 0.0), "yaw_deg"),
        base_z_m=where.number(fields.get("base_z_m", 0.0), "base_z_m"),
        colour=where.colour(fields.get("colour", DEFAULT_COLOUR)),
    )


def _parse_wall(path: Path, index: int, item: Any) -> Wall:
    where = _Where(path, "walls", index, item)
    fields = where.mapping(_WALL_KEYS, required={"name", "points_m", "thickness_m", "height_m"})
    points = fields["points_m"]
    if not isinstance(points, list) or len(points) < 2:
        where.fail("points_m must be a list of at least two [x, y] points")
    vertices = tuple(where.numbers(p, f"points_m[{k}]", count=2) for k, p in enumerate(points))
    if any(a == b for a, b in zip(vertices[:-1], vertices[1:])):
        where.fail("points_m has two consecutive equal points (a zero-length segment)")
    thickness = where.number(fields["thickness_m"], "thickness_m")
    height = where.number(fields["height_m"], "height_m")
    if thickness <= 0 or height <= 0:
        where.fail(f"thickness_m and height_m must be positive, got {thickness}, {height}")
    return Wall(
        name=where.name,
        points_m=vertices,
        thickness_m=thickness,
        height_m=height,
        base_z_m=where.number(fields.get("base_z_m", 0.0), "base_z_m"),
        colour=where.colour(fields.get("colour", DEFAULT_COLOUR)),
    )


class _Where:
    """Error reporting for one YAML item: ``<file>: walls[2] 'facade': <problem>``."""

    def __init__(self, path: Path, section: str, index: int, item: Any) -> None:
        self.path, self.item = path, item
        name = item.get("name") if isinstance(item, dict) else None
        self.name = str(name) if name is not None else ""
        self.label = f"{section}[{index}]" + (f" '{self.name}'" if self.name else "")

    def fail(self, problem: str) -> None:
        raise InputFileError(self.path, f"{self.label}: {problem}")

    def mapping(self, allowed: set[str], required: set[str]) -> dict:
        if not isinstance(self.item, dict):
            self.fail(f"expected a mapping, got {type(self.item).__name__}")
        unknown = sorted(set(self.item) - allowed)
        if unknown:
            self.fail(f"unknown key(s) {unknown} (allowed: {sorted(allowed)})")
        missing = sorted(required - set(self.item))
        if missing:
            self.fail(f"missing key(s) {missing}")
        if not self.name.strip():
            self.fail("name must be a non-empty string")
        return self.item

    def number(self, value: Any, key: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(f"{key} must be a finite number, got {value!r}")
        return float(value)

    def numbers(self, value: Any, key: str, count: int) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or len(value) != count:
            self.fail(f"{key} must be a list of {count} numbers, got {value!r}")
        return tuple(self.number(v, key) for v in value)

    def colour(self, value: Any) -> tuple[float, float, float]:
        rgb = self.numbers(value, "colour", count=3)
        if not all(0.0 <= c <= 1.0 for c in rgb):
            self.fail(f"colour must be RGB in [0, 1], got {list(rgb)}")
        return rgb  # type: ignore[return-value]


def _check_unique(path: Path, names: list[str]) -> None:
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise InputFileError(path, f"item name '{name}' is used twice (names must be unique)")
        seen.add(name)
