"""Camera maths against hand-computed values and real TinyRenderer images."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest

from common.errors import ConfigError
from factory.render.camera import CameraSpec, PixelWindow, depth_to_mm
from train.inputs import depth_mm_to_p  # the network input p, the one decoder of the stored millimetres

PAPER = CameraSpec()  # 320x240, 135 deg, 7 m, eye 1.6 m
SMALL = CameraSpec(width_px=160, height_px=120, hfov_deg=90.0, max_range_m=5.0, near_m=0.1, eye_height_m=1.2)


Vec3 = tuple[float, float, float]


def add_box(cid: int, half_extents_m: Vec3, centre_m: Vec3) -> int:
    shape = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half_extents_m, physicsClientId=cid)
    return pb.createMultiBody(0, -1, shape, centre_m, physicsClientId=cid)


def render(
    cid: int, cam: CameraSpec, x_m: float = 0.0, y_m: float = 0.0, heading_rad: float = 0.0
) -> np.ndarray:
    """Planar depth, metres, of a raw TinyRenderer image (no World, no analytic ground)."""
    _, _, _, zbuffer, _ = pb.getCameraImage(
        cam.width_px,
        cam.height_px,
        cam.view_matrix(x_m, y_m, heading_rad),
        cam.projection_matrix(),
        shadow=0,
        flags=pb.ER_NO_SEGMENTATION_MASK,
        renderer=pb.ER_TINY_RENDERER,
        physicsClientId=cid,
    )
    return cam.zbuffer_to_depth_m(zbuffer)


def test_vertical_fov_from_horizontal() -> None:
    # 2 atan(tan(67.5 deg) * 240 / 320) = 2 atan(1.81066) = 122.178 deg
    assert PAPER.vfov_deg == pytest.approx(122.1776, abs=1e-3)
    assert CameraSpec(width_px=100, height_px=100, hfov_deg=90.0).vfov_deg == pytest.approx(90.0)


def test_from_config_and_validation() -> None:
    assert CameraSpec.from_config({}) == PAPER  # the schema's defaults are the paper's camera
    assert CameraSpec.from_config({"width_px": 64, "height_px": 48}) == CameraSpec(width_px=64, height_px=48)
    with pytest.raises(ConfigError, match="camera.hfov_deg"):
        CameraSpec(hfov_deg=180.0)
    with pytest.raises(ConfigError, match="camera.near_m"):
        CameraSpec(near_m=0.0)
    with pytest.raises(ConfigError, match="camera.hfov_deg"):
        CameraSpec.from_config({"hfov_deg": 180.0})
    with pytest.raises(ConfigError, match="camera.width_pixels"):  # a misspelt key is refused, not ignored
        CameraSpec.from_config({"width_pixels": 64})


def test_in_view_tests_circles_against_the_horizontal_frustum() -> None:
    cam = CameraSpec(hfov_deg=90.0, max_range_m=5.0, near_m=0.1)  # side planes at 45 deg
    forward = np.array([1.0, 1.0, 1.0, 5.2, 5.4, -0.15, -0.25, 1.0])  # near - r = -0.2: -0.15 in, -0.25 out
    left = np.array([0.0, 1.2, 1.5, 0.0, 0.0, 0.0, 0.0, -1.2])
    # 1.2 m left at 1 m: 0.2 / sqrt(2) = 0.14 m outside the side plane (< r); 1.5 m: 0.35 m (> r).
    expected = [True, True, False, True, False, True, False, True]
    assert cam.in_view(forward, left, 0.3).tolist() == expected
    assert [bool(cam.in_view(f, s, 0.3)) for f, s in zip(forward, left)] == expected  # scalars: same test


@pytest.mark.parametrize("heading_rad", [0.0, 0.7, -2.5, math.pi])
def test_matrices_match_pybullet(heading_rad: float) -> None:
    x, y, z = 1.3, -2.2, PAPER.eye_height_m
    target = (x + math.cos(heading_rad), y + math.sin(heading_rad), z)
    view = pb.computeViewMatrix((x, y, z), target, (0, 0, 1))
    np.testing.assert_allclose(PAPER.view_matrix(x, y, heading_rad), view, atol=1e-6)
    proj = pb.computeProjectionMatrixFOV(PAPER.vfov_deg, PAPER.aspect, PAPER.near_m, PAPER.max_range_m)
    np.testing.assert_allclose(PAPER.projection_matrix(), proj, atol=1e-6)


def test_zbuffer_linearisation_inverts_the_projection() -> None:
    n, f = PAPER.near_m, PAPER.max_range_m
    depths = np.array([0.05, 0.5, 1.0, 3.0, 6.9, 7.0])
    z = (1 / n - 1 / depths) / (1 / n - 1 / f)  # OpenGL window depth of planar depth d
    image = np.resize(z, (PAPER.height_px, PAPER.width_px))
    out = PAPER.zbuffer_to_depth_m(image)
    assert out.dtype == np.float32 and out.shape == (240, 320)
    np.testing.assert_allclose(out[0, :6], depths, atol=1e-4)
    assert out[0, 5] == np.float32(7.0)  # the far plane reads exactly max_range_m
    assert np.all(PAPER.zbuffer_to_depth_m(np.ones((240, 320))) == np.float32(7.0))


def test_depth_encoding() -> None:
    depth = np.array([[0.0, 1.2344, 1.2346, 6.9996, 7.0, 9.0, -0.1]], dtype=np.float32)
    mm = depth_to_mm(depth, 7.0)
    assert mm.dtype == np.uint16
    assert mm.tolist() == [[0, 1234, 1235, 7000, 7000, 7000, 0]]
    p = depth_mm_to_p(mm, 7.0)
    assert p.dtype == np.float32
    assert p[0, 4] == 1.0 and p[0, 5] == 1.0
    assert depth_mm_to_p(np.array([3500], dtype=np.uint16), 7.0)[0] == 0.5
    assert PAPER.max_range_mm == 7000


def test_empty_view_reads_max_range(client: int) -> None:
    depth = render(client, PAPER)
    assert np.all(depth == np.float32(PAPER.max_range_m))
    assert np.all(depth_mm_to_p(depth_to_mm(depth, PAPER.max_range_m), PAPER.max_range_m) == 1.0)


@pytest.mark.parametrize("distance_m", [1.0, 2.5, 5.0])
@pytest.mark.parametrize("heading_rad", [0.0, 2.0])
def test_wall_reads_its_planar_distance(client: int, distance_m: float, heading_rad: float) -> None:
    # A wall perpendicular to the optical axis, its face at distance_m: planar depth is constant.
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    centre = distance_m + 0.05
    wall = add_box(client, (0.05, 20.0, 20.0), (centre * c, centre * s, 0.0))
    facing = pb.getQuaternionFromEuler((0, 0, heading_rad))
    pb.resetBasePositionAndOrientation(wall, (centre * c, centre * s, 0.0), facing, physicsClientId=client)
    depth = render(client, PAPER, heading_rad=heading_rad)
    assert np.abs(depth - distance_m).max() < 0.01


@pytest.mark.parametrize("bearing_deg", [60.0, -60.0, 20.0])
def test_off_axis_object_lands_in_predicted_column(client: int, bearing_deg: float) -> None:
    bearing = math.radians(bearing_deg)
    add_box(client, (0.01, 0.01, 3.0), (3.0 * math.cos(bearing), 3.0 * math.sin(bearing), 0.0))
    depth = render(client, PAPER)
    columns = np.flatnonzero(depth[PAPER.height_px // 2] < PAPER.max_range_m)
    assert columns.size > 0
    assert abs(columns.mean() - PAPER.column_of_bearing(bearing)) <= 1.5


@pytest.mark.parametrize("cam", [PAPER, SMALL], ids=["paper", "small"])
def test_analytic_ground_matches_rasterised_ground(client: int, cam: CameraSpec) -> None:
    # A 60 m square slab whose top face is the plane z = 0, seen by a level camera.
    add_box(client, (30.0, 30.0, 0.05), (0.0, 0.0, -0.05))
    rasterised = render(client, cam, x_m=0.3, y_m=-0.4, heading_rad=0.9)
    analytic = cam.ground_depth_m()
    assert analytic.shape == (cam.height_px, cam.width_px) and analytic.dtype == np.float32
    assert (rasterised < cam.max_range_m).mean() > 0.3  # the ground really fills the lower part
    # Documented bound: within 1 cm everywhere (measured: < 0.1 mm, float32 z-buffer precision).
    assert np.abs(rasterised - analytic).max() < 0.01


def test_ray_slopes_agree_with_bearing_and_ground() -> None:
    # Column slopes are tan(bearing) at TinyRenderer's sample points: column_of_bearing inverts them.
    for col in (0, 37, 160, 319):
        bearing = math.atan(PAPER.column_left_slopes()[col])
        assert PAPER.column_of_bearing(bearing) == pytest.approx(col, abs=1e-9)
    up = PAPER.row_up_slopes()
    assert np.all(np.diff(up) < 0) and up[PAPER.height_px // 2 - 1] == 0.0  # the level row is exact
    below = up < 0
    np.testing.assert_allclose(PAPER.ground_depth_m()[below, 0], np.minimum(1.6 / -up[below], 7.0), rtol=1e-6)


@pytest.mark.parametrize("window", [PixelWindow(100, 50, 120, 150), PixelWindow(37, 91, 201, 77), PixelWindow(0, 0, 1, 240)])
def test_window_projection_renders_the_same_pixels(client: int, window: PixelWindow) -> None:
    add_box(client, (0.3, 0.2, 0.9), (2.5, 0.3, 0.9))
    add_box(client, (0.05, 3.0, 3.0), (5.0, 0.0, 0.0))
    full = render(client, PAPER)
    _, _, _, zbuffer, _ = pb.getCameraImage(
        window.width_px, window.height_px, PAPER.view_matrix(0.0, 0.0, 0.0), PAPER.window_projection_matrix(window),
        shadow=0, flags=pb.ER_NO_SEGMENTATION_MASK, renderer=pb.ER_TINY_RENDERER, physicsClientId=client,
    )  # fmt: skip
    part = PAPER.zbuffer_to_depth_m(zbuffer, window)
    rows, cols = window.slices
    expected = full[rows, cols]
    assert part.shape == expected.shape
    np.testing.assert_array_equal(part < PAPER.max_range_m, expected < PAPER.max_range_m)  # same coverage
    # The z-buffer differs by <= 2 float32 ulp (< 0.2 mm here), except that an occlusion edge pixel
    # may flip (measured: 2e-5 of all pixels over 300 random windows of this scene).
    flipped = np.argwhere(np.abs(part - expected) >= 2e-4)
    assert len(flipped) <= 5
    edges = np.zeros(full.shape, dtype=bool)
    edges[:, 1:] |= np.abs(np.diff(full, axis=1)) > 0.1
    edges[:, :-1] |= np.abs(np.diff(full, axis=1)) > 0.1
    edges[1:, :] |= np.abs(np.diff(full, axis=0)) > 0.1
    edges[:-1, :] |= np.abs(np.diff(full, axis=0)) > 0.1
    assert all(edges[r + window.row0, c + window.col0] for r, c in flipped)


def test_window_of_boxes_holds_every_covered_pixel(client: int) -> None:
    centre, half = (2.0, -0.8, 0.9), (0.25, 0.15, 0.9)
    add_box(client, half, centre)
    covered = np.argwhere(render(client, PAPER) < PAPER.max_range_m)
    f = (np.array([centre[0] - half[0]]), np.array([centre[0] + half[0]]))
    l = (np.array([centre[1] - half[1]]), np.array([centre[1] + half[1]]))
    window = PAPER.window_of_boxes(f, l, (centre[2] - half[2], centre[2] + half[2]))
    assert window is not None
    rows, cols = window.slices
    assert covered[:, 0].min() >= rows.start and covered[:, 0].max() < rows.stop
    assert covered[:, 1].min() >= cols.start and covered[:, 1].max() < cols.stop
    assert window.area_px <= 1.3 * (np.ptp(covered[:, 0]) + 3) * (np.ptp(covered[:, 1]) + 3)  # and is tight
    behind = PAPER.window_of_boxes((np.array([-2.0]), np.array([-1.0])), l, (0.0, 1.8))
    assert behind is None
