"""Map URDFs in a real PyBullet DIRECT client: ray tests against known obstacles, and caching."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from shapely.geometry import LineString, Polygon

from common.errors import ConfigError
from common.paths import resolve_data_root
from common.quiet import quiet_fds
from factory.scene.geometry import Box
from factory.scene.map_urdf import GROUND_MARGIN_M, build_map_urdf, extrude_obj, ground_plane_urdf
from factory.scene.obstacles import ObstacleMap, load_obstacle_map, polygon_rings
from tests.factory.conftest import compose_factory

HEIGHT_M = 2.0


def _load(client: int, urdf: Path) -> int:
    with quiet_fds():
        return p.loadURDF(str(urdf), useFixedBase=True, physicsClientId=client)


def _ray(client: int, start, end) -> tuple[int, np.ndarray]:
    """(body id or -1, hit position (3,)) of the first hit along start -> end."""
    body, _link, _fraction, position, _normal = p.rayTest(start, end, physicsClientId=client)[0]
    return body, np.asarray(position)


def _map_of(*polygons: Polygon) -> ObstacleMap:
    rings = [polygon_rings(poly) for poly in polygons]
    return ObstacleMap(tuple(r[0] for r in rings), (-20.0, 20.0, -20.0, 20.0), 0, tuple(r[1] for r in rings))


@pytest.fixture(scope="module")
def hotel() -> ObstacleMap:
    return load_obstacle_map(compose_factory(["+scene=hotel"]).scene, resolve_data_root(None))


def test_rays_hit_the_hotel_bench_where_the_map_puts_it(hotel: ObstacleMap, client: int, tmp_path: Path) -> None:
    facade = Box("facade", centre_m=(5.0, -2.6), size_m=(0.3, 16.4, 3.5))
    urdf = build_map_urdf(hotel, (facade,), HEIGHT_M, tmp_path)
    body = _load(client, urdf)
    bench = max(hotel.shapes(), key=lambda poly: poly.area)
    # Horizontal ray at knee height along +x through the bench: first hit on its west side.
    expected = LineString([(-3.0, -9.0), (2.0, -9.0)]).intersection(bench.exterior)
    hit_body, hit = _ray(client, [-3.0, -9.0, 0.5], [2.0, -9.0, 0.5])
    assert hit_body == body
    assert hit[0] == pytest.approx(min(pt.x for pt in expected.geoms), abs=0.01) and hit[1] == pytest.approx(-9.0)
    # From above onto the bench: its top at the extrusion height.
    centre = bench.representative_point()
    hit_body, hit = _ray(client, [centre.x, centre.y, 5.0], [centre.x, centre.y, -1.0])
    assert hit_body == body and hit[2] == pytest.approx(HEIGHT_M, abs=1e-3)
    # The authored facade: its west face at x = 5.0 - 0.15.
    hit_body, hit = _ray(client, [2.0, 0.0, 1.0], [8.0, 0.0, 1.0])
    assert hit_body == body and hit[0] == pytest.approx(4.85, abs=1e-3)
    # Free sidewalk: a vertical ray finds nothing (the map URDF has no ground) ...
    assert _ray(client, [2.0, -9.0, 5.0], [2.0, -9.0, -1.0])[0] == -1
    # ... and a horizontal ray along the walkway, between poles and facade, neither.
    assert _ray(client, [1.5, -10.0, 1.0], [1.5, 5.0, 1.0])[0] == -1


def test_concave_polygons_and_holes_stay_open(client: int, tmp_path: Path) -> None:
    ell = Polygon([(0, 0), (4, 0), (4, 1), (1, 1), (1, 4), (0, 4)])  # an L: its notch is free
    ring = Polygon([(10, 0), (14, 0), (14, 4), (10, 4)], [[(11, 1), (11, 3), (13, 3), (13, 1)]])
    body = _load(client, build_map_urdf(_map_of(ell, ring), (), HEIGHT_M, tmp_path))
    assert _ray(client, [2.0, 2.0, 5.0], [2.0, 2.0, -1.0])[0] == -1  # in the notch, inside its hull
    assert _ray(client, [12.0, 2.0, 5.0], [12.0, 2.0, -1.0])[0] == -1  # down the ring's hole
    hit_body, hit = _ray(client, [12.0, 2.0, 1.0], [20.0, 2.0, 1.0])  # from inside the hole, east
    assert hit_body == body and hit[0] == pytest.approx(13.0, abs=1e-3)
    hit_body, hit = _ray(client, [0.5, 0.5, 5.0], [0.5, 0.5, -1.0])
    assert hit_body == body and hit[2] == pytest.approx(HEIGHT_M, abs=1e-3)


def test_extruded_mesh_is_closed_and_outward(tmp_path: Path) -> None:
    poly = Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(1, 1), (1, 2), (2, 2), (2, 1)]])
    lines = extrude_obj(poly, 3.0).splitlines()
    vertices = np.array([[float(v) for v in ln.split()[1:]] for ln in lines if ln.startswith("v ")])
    faces = [[int(tok.split("//")[0]) - 1 for tok in ln.split()[1:]] for ln in lines if ln.startswith("f ")]
    edges = Counter((a, b) for f in faces for a, b in zip(f, f[1:] + f[:1]))
    assert all(edges[(b, a)] == 1 for (a, b), n in edges.items() if n == 1)  # every edge used once each way
    assert all(n == 1 for n in edges.values())
    tri = vertices[np.array(faces)]
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
    assert volume == pytest.approx(poly.area * 3.0)  # positive: the normals point out


def test_ground_plane_covers_bounds_plus_margin(client: int, tmp_path: Path) -> None:
    urdf = ground_plane_urdf((-5.0, 5.0, -2.0, 3.0), tmp_path)
    body = _load(client, urdf)
    hit_body, hit = _ray(client, [4.0, 2.0, 3.0], [4.0, 2.0, -3.0])
    assert hit_body == body and hit[2] == pytest.approx(0.0, abs=1e-6)
    inside_margin = 5.0 + GROUND_MARGIN_M - 0.1
    assert _ray(client, [inside_margin, 0.0, 3.0], [inside_margin, 0.0, -3.0])[0] == body
    assert _ray(client, [inside_margin + 0.2, 0.0, 3.0], [inside_margin + 0.2, 0.0, -3.0])[0] == -1


def test_urdfs_are_rebuilt_only_when_inputs_change(hotel: ObstacleMap, tmp_path: Path) -> None:
    box = Box("kiosk", centre_m=(3.0, 0.0), size_m=(1.0, 1.0, 2.5))
    first = build_map_urdf(hotel, (box,), HEIGHT_M, tmp_path)
    stamps = {f: f.stat().st_mtime_ns for f in first.parent.iterdir()}
    again = build_map_urdf(hotel, (box,), HEIGHT_M, tmp_path)
    assert again == first and {f: f.stat().st_mtime_ns for f in again.parent.iterdir()} == stamps
    moved = Box("kiosk", centre_m=(3.0, 0.5), size_m=(1.0, 1.0, 2.5))
    variants = {
        build_map_urdf(hotel, (moved,), HEIGHT_M, tmp_path),
        build_map_urdf(hotel, (box,), HEIGHT_M + 0.5, tmp_path),
        build_map_urdf(hotel, (), HEIGHT_M, tmp_path),
        build_map_urdf(_map_of(*hotel.shapes()[:2]), (box,), HEIGHT_M, tmp_path),
    }
    assert len(variants) == 4 and first not in variants
    assert ground_plane_urdf(hotel.bounds_m, tmp_path) == ground_plane_urdf(hotel.bounds_m, tmp_path)
    assert ground_plane_urdf(hotel.bounds_m, tmp_path) != ground_plane_urdf((0, 1, 0, 1), tmp_path)
    leftovers = [d for d in (tmp_path / "map_urdf").iterdir() if d.name.startswith(".")]
    assert leftovers == []  # temporary build directories are gone


def test_stale_incomplete_cache_dir_is_replaced(client: int, tmp_path: Path) -> None:
    urdf = build_map_urdf(_map_of(Polygon([(0, 0), (1, 0), (1, 1)])), (), HEIGHT_M, tmp_path)
    urdf.unlink()  # as if someone deleted it by hand
    rebuilt = build_map_urdf(_map_of(Polygon([(0, 0), (1, 0), (1, 1)])), (), HEIGHT_M, tmp_path)
    assert rebuilt == urdf and rebuilt.is_file() and (rebuilt.parent / "obstacle_0.obj").is_file()
    _load(client, rebuilt)


def test_empty_map_loads_and_bad_height_is_refused(client: int, tmp_path: Path) -> None:
    empty = ObstacleMap((), (0.0, 1.0, 0.0, 1.0))
    body = _load(client, build_map_urdf(empty, (), HEIGHT_M, tmp_path))
    assert p.getNumJoints(body, physicsClientId=client) == 0 and empty.shapes() == ()
    with pytest.raises(ConfigError, match="scene.obstacle_height_m"):
        build_map_urdf(empty, (), 0.0, tmp_path)
