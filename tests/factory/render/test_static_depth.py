"""Numpy depth of vertical prisms vs TinyRenderer's rasterisation of the same URDFs (real PyBullet).

The documented bound (factory/render/static_depth.py): identical up to float rounding, except pixels on
silhouette edges. Measured here on the real scenes: <= 1e-4 of the pixels differ by more than
1 cm (typically none or one pixel in ~30 views), every other pixel within 1 mm.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon

from factory.render.camera import CameraSpec
from factory.render.humans import HumansConfig
from factory.render.static_depth import Prism, StaticDepth, scene_prisms
from factory.render.static_prisms import body_prisms
from factory.render.world import RenderOptions, World
from factory.scene.load import load_scene

CAM = CameraSpec()
RASTER = RenderOptions(cull=False, analytic_ground=True, analytic_static=False, crop=False, lazy_poses=False)
EDGE_FRACTION = 1e-4  # pixels allowed to differ by > 1 cm (silhouette edges)


def box_link(name: str, size_m: tuple[float, float, float], xyz_m: tuple[float, float, float], yaw_rad: float = 0.0,
             rpy_extra: str = "0 0") -> str:
    origin = f'<origin xyz="{xyz_m[0]} {xyz_m[1]} {xyz_m[2]}" rpy="{rpy_extra} {yaw_rad}"/>'
    geometry = f'<geometry><box size="{size_m[0]} {size_m[1]} {size_m[2]}"/></geometry>'
    return f'<link name="{name}"><visual>{origin}{geometry}</visual></link>'


def write_urdf(tmp_path: Path, links: list[str], name: str = "map") -> Path:
    """A fixed-base URDF whose links hang off an empty root link by fixed joints."""
    names = [re.search(r'<link name="([^"]+)"', link).group(1) for link in links]
    joints = "".join(
        f'<joint name="j_{n}" type="fixed"><parent link="root"/><child link="{n}"/></joint>' for n in names
    )
    path = tmp_path / f"{name}.urdf"
    path.write_text(f'<?xml version="1.0"?><robot name="{name}"><link name="root"/>{"".join(links)}{joints}</robot>')
    return path


def compare(urdf: Path, views: list[tuple[float, float, float]], tmp_path: Path) -> tuple[float, float]:
    """(fraction of pixels off by > 1 cm, largest difference elsewhere in metres) over views."""
    kwargs = dict(map_urdfs=[urdf], cache_root=tmp_path / "cache")
    with World(CAM, HumansConfig(), **kwargs) as fast, World(CAM, HumansConfig(), options=RASTER, **kwargs) as ref:
        assert fast._static.prisms, "no prism was recognised"
        diffs = [np.abs(fast.render_depth_m_at(*v) - ref.render_depth_m_at(*v)) for v in views]
    diff = np.stack(diffs)
    big = diff > 0.01
    return float(big.mean()), float(diff[~big].max())


def test_prism_kinds_match_the_rasteriser(tmp_path: Path) -> None:
    links = [
        box_link("wall", (0.2, 6.0, 3.0), (4.0, 0.0, 1.5)),  # spans the eye level
        box_link("pillar", (0.4, 0.4, 2.5), (2.0, 1.5, 1.25), yaw_rad=0.6),
        box_link("bench", (0.6, 1.8, 0.5), (2.5, -1.5, 0.25), yaw_rad=-0.3),  # below the eye: top cap seen
        box_link("canopy", (2.0, 3.0, 0.15), (1.5, 0.0, 2.6)),  # above the eye: bottom seen from below
        box_link("overlap_a", (1.0, 0.3, 2.0), (-2.0, 2.0, 1.0)),  # two boxes overlapping at a corner
        box_link("overlap_b", (0.3, 1.0, 2.0), (-2.35, 2.35, 1.0)),
    ]
    urdf = write_urdf(tmp_path, links)
    views = [(0.0, 0.0, h) for h in np.linspace(-math.pi, math.pi, 8, endpoint=False)]
    views += [(1.5, 0.0, 0.3), (0.5, -0.5, 2.5), (-1.0, 1.0, 2.36)]  # under the canopy, near the overlap
    big_fraction, small_max_m = compare(urdf, views, tmp_path)
    assert big_fraction <= EDGE_FRACTION
    assert small_max_m < 0.001


def test_known_depths_of_each_kind() -> None:
    wall = Prism(Polygon([(3, -10), (3.2, -10), (3.2, 10), (3, 10)]), 0.0, 3.0)
    canopy = Prism(Polygon([(0.5, -2), (2.5, -2), (2.5, 2), (0.5, 2)]), 2.6, 2.75)
    depth = StaticDepth(CAM, [wall, canopy]).depth_m(0.0, 0.0, 0.0)
    level_row = CAM.height_px // 2 - 1  # the sample ray of this row is exactly level
    assert np.allclose(depth[level_row], 3.0, atol=1e-5)  # a facing wall reads its planar distance
    top_row_slope = CAM.row_up_slopes()[0]
    assert depth[0, CAM.width_px // 2] == pytest.approx(1.0 / top_row_slope, abs=1e-5)  # canopy bottom, 1 m up
    inside = StaticDepth(CAM, [Prism(Polygon([(-1, -1), (1, -1), (1, 1), (-1, 1)]), 0.0, 3.0)], ground=False)
    assert np.all(inside.depth_m(0.0, 0.0, 0.3) == np.float32(CAM.max_range_m))  # back faces are culled


def test_polygon_with_a_hole_and_a_camera_inside_it(tmp_path: Path) -> None:
    ring = Polygon([(-3, -3), (3, -3), (3, 3), (-3, 3)], [[(-2, -2), (-2, 2), (2, 2), (2, -2)]])
    prisms = [Prism(ring, 0.0, 2.0)]
    depth = StaticDepth(CAM, prisms, ground=False).depth_m(0.0, 0.0, 0.0)  # camera in the courtyard
    assert np.allclose(depth[CAM.height_px // 2 - 1, CAM.width_px // 2], 2.0, atol=1e-5)
    # The camera standing inside the solid part sees through it (as TinyRenderer does).
    from_inside = StaticDepth(CAM, prisms, ground=False).depth_m(2.5, 0.0, math.pi)
    assert from_inside[CAM.height_px // 2 - 1, CAM.width_px // 2] == pytest.approx(4.5 - 0.0, abs=1e-5)


@pytest.mark.parametrize("scene_name", ["hotel", "eth", "zara01"])
def test_real_scene_matches_the_rasterised_map(scene_name: str, scene_cfg, data_root: Path, tmp_path: Path) -> None:
    cfg = scene_cfg(scene_name)
    scene = load_scene(cfg, data_root, tmp_path / "cache")
    rng = np.random.default_rng(3)
    tracks = [scene.tracks.tracks[i] for i in rng.choice(len(scene.tracks.tracks), 12, replace=False)]
    views = []
    for track in tracks:  # where pedestrians really stand and look
        i = int(rng.integers(len(track.positions_m)))
        vx, vy = track.velocities_mps[i]
        views.append((float(track.positions_m[i, 0]), float(track.positions_m[i, 1]), math.atan2(vy, vx)))
    xmin, xmax, ymin, ymax = scene.obstacles.bounds_m
    views += [tuple(v) for v in rng.uniform((xmin, ymin, -math.pi), (xmax, ymax, math.pi), size=(8, 3))]
    big_fraction, small_max_m = compare(scene.map_urdf, views, tmp_path)
    assert big_fraction <= EDGE_FRACTION, f"{scene_name}: {big_fraction:.2e} of pixels off by > 1 cm"
    assert small_max_m < 0.001
    # The prisms read back from PyBullet are the scene's own polygons and boxes.
    expected = scene_prisms(scene.obstacles.shapes(), cfg.obstacle_height_m, scene.boxes)
    with World(CAM, HumansConfig(), map_urdfs=[scene.map_urdf], cache_root=tmp_path / "cache") as world:
        found = world._static.prisms
    assert len(found) == len(expected)
    for mine, theirs in zip(found, expected):
        assert mine.footprint.symmetric_difference(theirs.footprint).area < 1e-5
        assert (mine.base_z_m, mine.top_z_m) == pytest.approx((theirs.base_z_m, theirs.top_z_m), abs=1e-6)


def test_non_prism_links_stay_rasterised(tmp_path: Path) -> None:
    sphere = '<link name="ball"><visual><origin xyz="3 0 1.6"/><geometry><sphere radius="0.5"/></geometry></visual></link>'
    tilted = box_link("tilted", (0.3, 0.3, 2.0), (3.0, 2.0, 1.0), rpy_extra="0.4 0")
    upright = box_link("upright", (0.3, 0.3, 2.0), (3.0, -2.0, 1.0))
    urdf = write_urdf(tmp_path, [sphere, tilted, upright])
    with World(CAM, HumansConfig(), map_urdfs=[urdf], cache_root=tmp_path / "cache") as world:
        split = body_prisms(world.map_body_ids[0], world.client_id)
        assert split.analytic_links == (2,) and split.raster_links == (0, 1)
    big_fraction, small_max_m = compare(urdf, [(0.0, 0.0, 0.0), (0.0, 0.0, 0.4)], tmp_path)
    assert big_fraction <= EDGE_FRACTION and small_max_m < 0.001
