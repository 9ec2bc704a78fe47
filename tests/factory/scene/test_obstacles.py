"""Obstacle maps (map.png -> world polygons) and hand-authored scene geometry, on the real data."""

from __future__ import annotations

import pickle
from pathlib import Path

import cv2
import numpy as np
import pytest
import shapely
from omegaconf import OmegaConf

from common.errors import ConfigError, InputFileError
from common.paths import resolve_data_root
from factory.config import SceneConfig, SourceConfig
from factory.scene.geometry import Box, Wall, load_scene_geometry
from factory.scene.obstacles import TRACK_BOUNDS_MARGIN_M, ObstacleMap, load_obstacle_map, mask_to_obstacles
from factory.sources.homography import Homography
from factory.sources.tracks import Track, TrackSet
from tests.factory.conftest import compose_factory

DATA_ROOT = resolve_data_root(None)
BIWI = {"hotel": "ewap_dataset/seq_hotel/obsmat.txt", "eth": "ewap_dataset/seq_eth/obsmat.txt"}
IDENTITY = Homography(np.eye(3), "col_row")


def _scene_cfg(name: str):
    return compose_factory([f"+scene={name}"]).scene


@pytest.fixture(scope="module")
def maps() -> dict[str, ObstacleMap]:
    return {name: load_obstacle_map(_scene_cfg(name), DATA_ROOT) for name in ("hotel", "eth", "zara01")}


# --- real maps -----------------------------------------------------------------------------------


@pytest.mark.parametrize("scene", sorted(BIWI))
def test_biwi_track_points_are_free_and_inside_bounds(maps: dict[str, ObstacleMap], scene: str) -> None:
    obsmat = np.loadtxt(DATA_ROOT / BIWI[scene])  # frame id x z y vx vz vy
    xy = obsmat[:, [2, 4]]
    obstacle_map = maps[scene]
    free = float(np.mean(~obstacle_map.contains(xy)))
    inside = float(np.mean(obstacle_map.inside_bounds(xy)))
    both = float(np.mean(obstacle_map.free(xy)))
    assert free >= 0.99 and inside >= 0.99 and both >= 0.99, (scene, free, inside, both)


def test_hotel_map_is_the_bench_and_three_poles(maps: dict[str, ObstacleMap]) -> None:
    hotel = maps["hotel"]
    areas = sorted(p.area for p in hotel.shapes())
    assert len(areas) == 4 and hotel.dropped == 0
    assert areas[-1] == pytest.approx(1.9, abs=0.2)  # the bench blob, about 0.85 m x 2.5 m
    assert all(a == pytest.approx(0.053, abs=0.02) for a in areas[:3])  # poles, ~0.23 m across
    bench = max(hotel.shapes(), key=lambda p: p.area)
    assert bench.centroid.x == pytest.approx(-1.0, abs=0.1) and bench.centroid.y == pytest.approx(-8.9, abs=0.2)
    assert hotel.bounds_m == pytest.approx((-6.15, 5.69, -10.41, 5.38), abs=0.02)


def test_eth_map_is_the_two_entrance_walls(maps: dict[str, ObstacleMap]) -> None:
    eth = maps["eth"]
    assert len(eth.polygons) == 2 and eth.dropped == 0
    walls = sorted(eth.shapes(), key=lambda p: p.centroid.y)
    assert walls[0].bounds[1] == pytest.approx(-0.85, abs=0.1)  # west wall along y ~ -0.8
    assert walls[1].bounds[3] == pytest.approx(13.1, abs=0.1)  # east wall along y ~ 13
    door = np.array([[14.2, 5.6]])  # the gap between the walls' feet at the facade
    assert not eth.contains(door)[0] and eth.contains(np.array([[14.1, 2.0]]))[0]


def test_polygons_are_ccw_without_closing_point(maps: dict[str, ObstacleMap]) -> None:
    for obstacle_map in maps.values():
        for poly in obstacle_map.polygons:
            assert poly.dtype == np.float64 and poly.shape[1] == 2
            assert not np.allclose(poly[0], poly[-1])
            x, y = poly[:, 0], poly[:, 1]
            assert np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) > 0  # shoelace: CCW


def test_zara01_has_no_map_and_configured_bounds(maps: dict[str, ObstacleMap]) -> None:
    zara = maps["zara01"]
    assert zara.polygons == () and zara.dropped == 0
    assert zara.bounds_m == (-11.5, 8.5, 4.0, 18.7)
    assert not zara.contains(np.array([[0.0, 13.0]]))[0] and zara.free(np.array([[0.0, 13.0]]))[0]
    assert not zara.free(np.array([[30.0, 13.0]]))[0]


# --- tracing -------------------------------------------------------------------------------------


def test_tracing_follows_pixel_edges_with_holes_lines_and_single_pixels() -> None:
    mask = np.zeros((30, 30), dtype=bool)
    mask[10:20, 10:20] = True  # a ring: 10x10 square with a 4x4 hole
    mask[13:17, 13:17] = False
    mask[3, 3] = True  # a single pixel
    mask[25, 2:12] = True  # a line one pixel wide
    result = mask_to_obstacles(mask, IDENTITY, simplify_tolerance_m=0.0, min_area_m2=0.0)
    areas = sorted(round(p.area, 6) for p in result.shapes())
    # The ring is 100 - 16 = 84 px; its hole is traced through the obstacle pixels around it
    # (8-connected), which cuts a quarter-pixel triangle off each of its 4 corners: 85.
    assert areas == [1.0, 10.0, 85.0]
    ring = max(result.shapes(), key=lambda p: p.area)
    assert len(ring.interiors) == 1 and ring.bounds == (9.5, 9.5, 19.5, 19.5)
    hole_index = [len(h) for h in result.holes].index(1)
    hole = result.holes[hole_index][0]
    x, y = hole[:, 0], hole[:, 1]
    assert np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) < 0  # holes run clockwise
    probe = np.array([[15.0, 15.0], [11.0, 15.0], [3.0, 3.0], [7.0, 25.0], [25.0, 25.0]])
    assert result.contains(probe).tolist() == [False, True, True, True, False]
    assert result.bounds_m == (-0.5, 29.5, -0.5, 29.5)


def test_obstacle_map_survives_pickling_for_worker_processes(maps: dict[str, ObstacleMap]) -> None:
    hotel = maps["hotel"]
    copy = pickle.loads(pickle.dumps(hotel))
    probe = np.random.default_rng(0).uniform([-2.0, -11.0], [1.0, 3.0], size=(500, 2))
    assert copy.contains(probe).tolist() == hotel.contains(probe).tolist()
    assert hotel.contains(probe).any() and copy.bounds_m == hotel.bounds_m


def test_small_blobs_are_dropped_and_counted() -> None:
    mask = np.zeros((20, 20), dtype=bool)
    mask[2, 2] = mask[2, 8] = True  # two 1-pixel blobs
    mask[10:14, 10:14] = True  # one 16-pixel blob
    result = mask_to_obstacles(mask, IDENTITY, simplify_tolerance_m=0.0, min_area_m2=2.0)
    assert result.dropped == 2 and len(result.polygons) == 1


def test_simplification_reduces_vertices_within_tolerance() -> None:
    yy, xx = np.mgrid[0:200, 0:200]
    mask = (xx - 100) ** 2 + (yy - 100) ** 2 < 80**2
    raw = mask_to_obstacles(mask, IDENTITY, 0.0, 0.0).shapes()[0]
    simple = mask_to_obstacles(mask, IDENTITY, 2.0, 0.0).shapes()[0]
    assert len(simple.exterior.coords) < len(raw.exterior.coords) / 3
    assert shapely.hausdorff_distance(raw, simple) <= 2.0 + 1e-9


# --- errors --------------------------------------------------------------------------------------


def _write_homography(path: Path, matrix: np.ndarray) -> None:
    np.savetxt(path, matrix)


def _tmp_scene(tmp_path: Path, **overrides):
    scene = SceneConfig(name="tmp", source=SourceConfig(type="plain_txt", path="tracks.txt"))
    cfg = OmegaConf.structured(scene)
    for key, value in overrides.items():
        setattr(cfg, key, value)
    return cfg


@pytest.fixture
def map_scene(tmp_path: Path):
    _write_homography(tmp_path / "H.txt", np.diag([0.05, 0.05, 1.0]))
    mask = np.zeros((40, 60), dtype=np.uint8)
    mask[10:20, 10:20] = 255
    cv2.imwrite(str(tmp_path / "map.png"), mask)
    return _tmp_scene(tmp_path, homography="H.txt", obstacle_map="map.png", pixel_order="col_row")


def test_small_map_loads(tmp_path: Path, map_scene) -> None:
    result = load_obstacle_map(map_scene, tmp_path)
    assert len(result.polygons) == 1
    assert result.shapes()[0].area == pytest.approx(100 * 0.05**2)
    assert result.bounds_m == pytest.approx((-0.025, 2.975, -0.025, 1.975))


def test_missing_map_names_the_file(tmp_path: Path, map_scene) -> None:
    (tmp_path / "map.png").unlink()
    with pytest.raises(InputFileError, match=r"map\.png: obstacle map image not found"):
        load_obstacle_map(map_scene, tmp_path)


def test_unreadable_map_names_the_file(tmp_path: Path, map_scene) -> None:
    (tmp_path / "map.png").write_bytes(b"this is not a png")
    with pytest.raises(InputFileError, match=r"map\.png: not a readable image"):
        load_obstacle_map(map_scene, tmp_path)


def test_map_without_free_space_is_an_error(tmp_path: Path, map_scene) -> None:
    cv2.imwrite(str(tmp_path / "map.png"), np.full((10, 10), 7, dtype=np.uint8))
    with pytest.raises(InputFileError, match="no free space"):
        load_obstacle_map(map_scene, tmp_path)


def test_missing_or_singular_homography(tmp_path: Path, map_scene) -> None:
    (tmp_path / "H.txt").unlink()
    with pytest.raises(InputFileError, match=r"H\.txt: homography file not found"):
        load_obstacle_map(map_scene, tmp_path)
    _write_homography(tmp_path / "H.txt", np.array([[1.0, 2.0, 0.0], [2.0, 4.0, 0.0], [0.0, 0.0, 1.0]]))
    with pytest.raises(InputFileError, match="singular"):
        load_obstacle_map(map_scene, tmp_path)
    map_scene.homography = None
    with pytest.raises(ConfigError, match="scene.homography"):
        load_obstacle_map(map_scene, tmp_path)


def test_bounds_without_map_come_from_config_then_tracks(tmp_path: Path) -> None:
    configured = _tmp_scene(tmp_path, bounds_m=[-1.0, 2.0, -3.0, 4.0])
    assert load_obstacle_map(configured, tmp_path).bounds_m == (-1.0, 2.0, -3.0, 4.0)
    track = Track(
        ped_id=1,
        times_s=np.array([0.0, 1.0]),
        positions_m=np.array([[0.0, 0.0], [3.0, -2.0]]),
        velocities_mps=np.zeros((2, 2)),
        goal_m=np.array([3.0, -2.0]),
    )
    from_tracks = load_obstacle_map(_tmp_scene(tmp_path), tmp_path, tracks=TrackSet((track,), {}))
    m = TRACK_BOUNDS_MARGIN_M
    assert from_tracks.bounds_m == (-m, 3.0 + m, -2.0 - m, m)
    with pytest.raises(ConfigError, match="scene.bounds_m"):
        load_obstacle_map(_tmp_scene(tmp_path), tmp_path)
    with pytest.raises(ConfigError, match="scene.bounds_m"):
        load_obstacle_map(_tmp_scene(tmp_path, bounds_m=[1.0, 0.0, 0.0, 1.0]), tmp_path)


# --- authored geometry ---------------------------------------------------------------------------


def test_wall_polyline_becomes_closed_boxes() -> None:
    wall = Wall("w", ((0.0, 0.0), (4.0, 0.0), (4.0, 2.0)), thickness_m=0.2, height_m=3.0)
    first, second = wall.to_boxes()
    assert (first.name, second.name) == ("w_0", "w_1")
    assert first.centre_m == (2.0, 0.0) and first.size_m == pytest.approx((4.2, 0.2, 3.0))
    assert second.centre_m == (4.0, 1.0) and second.yaw_deg == pytest.approx(90.0)
    corner = shapely.Point(4.05, -0.05)  # outer corner of the L: covered by both lengthened boxes
    assert all(shapely.Polygon(b.corners_m()).covers(corner) for b in (first, second))


def test_box_corners_are_rotated_and_ccw() -> None:
    box = Box("b", centre_m=(1.0, 2.0), size_m=(2.0, 1.0, 1.0), yaw_deg=90.0)
    corners = box.corners_m()
    assert corners == pytest.approx(np.array([[1.5, 1.0], [1.5, 3.0], [0.5, 3.0], [0.5, 1.0]]))
    assert shapely.Polygon(corners).exterior.is_ccw
    assert box.blocks_walking and not Box("roof", (0, 0), (1, 1, 0.1), base_z_m=2.5).blocks_walking


def _geometry(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "geometry.yaml"
    path.write_text(text)
    return path


GOOD_BOX = "  - {name: a, centre_m: [0, 0], size_m: [1, 1, 1]}\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("boxes:\n  - {name: a, centre_m: [0, 0], size_m: [1, -1, 1]}\n", r"boxes\[0\] 'a': size_m must be positive"),
        ("boxes:\n" + GOOD_BOX + "  - {name: b, centre: [0, 0], size_m: [1, 1, 1]}\n", r"boxes\[1\] 'b': unknown key"),
        ("boxes:\n  - {name: a, size_m: [1, 1, 1]}\n", r"boxes\[0\] 'a': missing key\(s\) \['centre_m'\]"),
        ("boxes:\n  - {name: a, centre_m: [0, x], size_m: [1, 1, 1]}\n", r"boxes\[0\] 'a': centre_m must be a finite"),
        ("boxes:\n  - {name: a, centre_m: [0, 0], size_m: [1, 1, 1], colour: [2, 0, 0]}\n", "colour must be RGB"),
        ("walls:\n  - {name: w, points_m: [[0, 0]], thickness_m: 0.2, height_m: 2}\n", r"walls\[0\] 'w': points_m"),
        ("walls:\n  - {name: w, points_m: [[0, 0], [1, 0]], height_m: 2}\n", r"walls\[0\] 'w': missing key"),
        ("boxes:\n" + GOOD_BOX + GOOD_BOX, "'a' is used twice"),
        ("boxes: [\n", "not valid YAML"),
        ("floors: []\n", "expected a mapping with 'boxes' and/or 'walls'"),
    ],
)
def test_bad_geometry_entries_name_file_and_item(tmp_path: Path, text: str, message: str) -> None:
    path = _geometry(tmp_path, text)
    with pytest.raises(InputFileError, match=message) as info:
        load_scene_geometry(path)
    assert str(info.value).startswith(str(path))


def test_missing_geometry_file(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="scene geometry file not found"):
        load_scene_geometry(tmp_path / "nope.yaml")
