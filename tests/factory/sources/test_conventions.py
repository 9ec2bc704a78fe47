"""Which coordinates H.txt takes, handedness, and the obstacle section of .vsp files (fixtures written here)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from common.errors import ConfigError, InputFileError
from factory.sources.formats.ucy import parse_vsp, vsp_to_image_px
from factory.sources.homography import Homography, handedness, image_box_px
from factory.sources.registry import load_scene_tracks
from tests.factory.ucy_fixtures import H_IMAGE, IMAGE_SIZE, WALKERS, centred_homography, vsp_text, write_ucy_scene

BOX = image_box_px(*IMAGE_SIZE)


def test_a_centred_homography_gives_the_world_of_the_image_one(tmp_path: Path) -> None:
    image = load_scene_tracks(write_ucy_scene(tmp_path), tmp_path)
    centred_cfg = write_ucy_scene(tmp_path, homography=centred_homography(H_IMAGE), homography_input="centred_y_up")
    centred = load_scene_tracks(centred_cfg, tmp_path)
    for a, b in zip(image.tracks, centred.tracks):
        np.testing.assert_allclose(a.positions_m, b.positions_m, atol=1e-9)
    # The first walker goes right on screen: world -x at 0.025 m/px (H_IMAGE), 1 px per frame at 25 fps.
    np.testing.assert_allclose(image.tracks[0].velocities_mps, [[-0.625, 0.0]] * 3)


def test_homography_round_trips_for_every_convention() -> None:
    pixels = np.array([[0.0, 0.0], [719.0, 10.0], [300.5, 575.0]])
    for kind, matrix in (("image", H_IMAGE), ("centred_y_up", centred_homography(H_IMAGE))):
        for order in ("col_row", "row_col"):
            h = Homography(matrix, order, input=kind, image_size_px=IMAGE_SIZE)
            np.testing.assert_allclose(h.world_to_pixels(h.pixels_to_world(pixels)), pixels, atol=1e-9)
            world = h.pixels_to_world(pixels)
            expected = np.c_[world, np.ones(3)].T
            folded = h.col_row_matrix() @ np.c_[pixels, np.ones(3)].T
            np.testing.assert_allclose(expected, folded / folded[2], atol=1e-9)


def test_a_camera_looking_down_has_a_negative_jacobian_and_a_mirror_a_positive_one() -> None:
    right = handedness(Homography(H_IMAGE, "col_row"), BOX)
    assert right.det_range == pytest.approx((-5e-4, -5e-4)) and not right.mirrored
    # The trap: a homography for .vsp coordinates read as if it took image pixels.
    trap = handedness(Homography(centred_homography(H_IMAGE), "col_row"), BOX)
    assert trap.det_range == pytest.approx((5e-4, 5e-4)) and trap.mirrored
    assert handedness(Homography(H_IMAGE, "row_col"), BOX).mirrored  # the other axis order mirrors too
    projective = H_IMAGE + np.array([[0, 0, 0], [0, 0, 0], [0.0, 0.004, -1.0]])  # horizon w = 0 at row 250
    tilted = handedness(Homography(projective, "col_row"), BOX)
    assert tilted.horizon_inside and not tilted.mirrored


def test_handedness_sign_is_the_turning_direction_of_the_tracks(tmp_path: Path) -> None:
    # One walker goes right on screen, the other up: seen from above, turning right onto up is
    # counter-clockwise in an unmirrored world, clockwise in a mirrored one.
    for kind, matrix, sign in (("image", H_IMAGE, 1), ("image", centred_homography(H_IMAGE), -1)):
        tracks = load_scene_tracks(write_ucy_scene(tmp_path, homography=matrix, homography_input=kind), tmp_path)
        right, up = (t.velocities_mps[1] for t in tracks.tracks)
        assert np.sign(right[0] * up[1] - right[1] * up[0]) == sign


def test_bad_convention_settings_name_the_setting(tmp_path: Path) -> None:
    cfg = write_ucy_scene(tmp_path, homography_input="pixels")
    with pytest.raises(ConfigError, match=r"^config 'scene.homography_input': must be image or centred_y_up, got 'pixels'$"):
        load_scene_tracks(cfg, tmp_path)
    cfg = write_ucy_scene(tmp_path, pixel_order="rowcol")
    with pytest.raises(ConfigError, match=r"^config 'scene.pixel_order': must be col_row or row_col, got 'rowcol'$"):
        load_scene_tracks(cfg, tmp_path)
    cfg = write_ucy_scene(tmp_path, homography_input="centred_y_up", **{"source.image_size_px": [720, 0]})
    with pytest.raises(ConfigError, match=r"scene.source.image_size_px.*got 720, 0$"):
        load_scene_tracks(cfg, tmp_path)


# ---- the obstacle section of a .vsp ----------------------------------------------------------------

OBSTACLES = [
    [(-200.0, 150.0), (200.0, 150.0)],  # a wall along the top of the image
    [(-50.0, -200.0), (0.0, -200.0), (0.0, -150.0), (-50.0, -200.0)],  # a closed triangle
]


def test_vsp_obstacle_section_is_read_after_the_splines(tmp_path: Path) -> None:
    (tmp_path / "a.vsp").write_text(vsp_text(WALKERS, OBSTACLES))
    vsp = parse_vsp(tmp_path / "a.vsp")
    assert len(vsp.splines) == 2 and [len(o) for o in vsp.obstacles] == [2, 4]
    np.testing.assert_array_equal(vsp.obstacles[0], [[-200.0, 150.0, 12.0], [200.0, 150.0, 13.0]])  # x, y, line
    tracks = load_scene_tracks(write_ucy_scene(tmp_path, obstacles=OBSTACLES), tmp_path)
    assert len(tracks.tracks) == 2 and tracks.frame_rate_hz == 25.0
    expected = Homography(H_IMAGE, "col_row").pixels_to_world(vsp_to_image_px(np.array(OBSTACLES[0]), IMAGE_SIZE))
    np.testing.assert_allclose(tracks.obstacle_lines_m[0], expected)
    np.testing.assert_allclose(tracks.obstacle_lines_m[0], [[4.0, 7.76], [-6.0, 7.76]])


@pytest.mark.parametrize(
    ("tail", "line", "message"),
    [
        (["2 - the number of obstacles", "2 - Num of points", "0 0", "1 1"], 13, "file ends after 1 of 2 obstacles"),
        (["1 - the number of obstacles", "1 - Num of points", "0 0"], 11, r"obstacle 1 has 1 point\(s\) \(a polyline needs 2\)"),
        (["1 - the number of obstacles", "2 - Num of points", "0 0"], 12, "obstacle 1 ends after 1 of 2 points"),
        (["1 - the number of obstacles", "2 - Num of points", "0 0", "5 - (2D point)"], 13, r"at least 2 numbers \(x y\)"),
        (["1 - the number of obstacles", "2 - Num of points", "0 0", "5 y"], 13, "not a number: 'y'"),
        (["1 - the number of obstacles", "2 - Num of points", "0 0", "5 inf"], 13, "non-finite"),
        (["1 - the number of obstacles", "2 - Num of points", "0 0", "1 1", "3 3"], 14,
         "unexpected data after the last of 1 obstacles"),
        (["many - the number of obstacles"], 10, r"expected the number of obstacles \(after the last of 2 splines\)"),
    ],
)
def test_bad_obstacle_section_names_its_line(tmp_path: Path, tail: list[str], line: int, message: str) -> None:
    (tmp_path / "a.vsp").write_text(vsp_text(WALKERS) + "\n".join(tail) + "\n")
    with pytest.raises(InputFileError, match=message) as error:
        parse_vsp(tmp_path / "a.vsp")
    assert error.value.line == line and f"a.vsp:{line}:" in str(error.value)
