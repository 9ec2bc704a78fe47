"""The scene build's checks: mirrored worlds, world tracks, .vsp obstacles, walkways and bounds.

Every configured scene (``conf/scene/*.yaml``) is built and checked on the real data under the data
root (``$SOCNAV_DATA_ROOT`` or ../shared/data); the bad cases are fixtures written here (or a real
annotation next to a homography written here).
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from common.errors import ConfigError, InputFileError
from common.paths import group_options, resolve_data_root
from factory.scene.checks import CHECK_RATE_HZ
from factory.scene.load import load_scene
from factory.sources.registry import load_scene_tracks
from tests.factory.conftest import compose_factory
from tests.factory.ucy_fixtures import H_IMAGE, centred_homography, write_ucy_scene, write_world_tracks

DATA_ROOT = resolve_data_root(None)


def _scene_cfg(name: str):
    return compose_factory([f"+scene={name}"]).scene


@pytest.fixture(scope="module")
def built() -> dict:
    return {}


def _build(built: dict, name: str, tmp_path_factory: pytest.TempPathFactory):
    if name not in built:
        built[name] = load_scene(_scene_cfg(name), DATA_ROOT, tmp_path_factory.mktemp("cache"))
    return built[name]


# ---- every configured scene ------------------------------------------------------------------------


@pytest.mark.parametrize("name", group_options("scene"))
def test_every_configured_scene_passes_its_checks(name: str, built: dict, tmp_path_factory) -> None:
    cfg = _scene_cfg(name)
    scene = _build(built, name, tmp_path_factory)  # refuses a mirror, blocked walkways, tracks off bounds
    report = scene.walkway
    assert report.points > 0
    assert all(share <= cfg.walkway.max_in_box_fraction for share in report.in_box.values()), report.summary()
    assert report.outside_bounds <= cfg.walkway.max_outside_bounds_fraction, report.summary()
    assert not any(scene.tracks.skipped[rule] for rule in ("implausible_speed", "implausible_step",
                                                           "far_outside_bounds"))


def test_the_real_scenes_are_measured(built: dict, tmp_path_factory) -> None:
    hotel, eth, zara = (_build(built, n, tmp_path_factory) for n in ("hotel", "eth", "zara01"))
    assert hotel.walkway.in_obstacles == pytest.approx(0.0014, abs=0.001)  # the bench: 99.86 % free
    assert eth.walkway.in_obstacles == 0.0 and zara.walkway.in_obstacles == 0.0
    assert max(hotel.walkway.in_box.values()) == 0.0 and len(zara.walkway.in_box) == 5


# ---- mirrored worlds ---------------------------------------------------------------------------------


@pytest.fixture
def zara_with(tmp_path: Path):
    """zara01's real annotation next to a homography written here: (scene config, data root)."""

    def make(matrix: np.ndarray, homography_input: str, **scene):
        root = tmp_path / "data"
        (root / "ucy/zara01").mkdir(parents=True, exist_ok=True)
        shutil.copyfile(DATA_ROOT / "ucy/zara01/annotation.vsp", root / "ucy/zara01/annotation.vsp")
        np.savetxt(root / "ucy/zara01/H.txt", matrix)
        cfg = _scene_cfg("zara01")
        OmegaConf.update(cfg, "homography_input", homography_input)
        for key, value in scene.items():
            OmegaConf.update(cfg, key, value)
        return cfg, root

    return make


def test_a_centred_homography_read_as_image_pixels_is_refused_as_a_mirror(zara_with, tmp_path: Path) -> None:
    zara_h = np.loadtxt(DATA_ROOT / "ucy/zara01/H.txt")
    cfg, root = zara_with(centred_homography(zara_h), "image")  # the trap the issue fell into
    with pytest.raises(ConfigError) as caught:
        load_scene(cfg, root, tmp_path / "cache")
    message = str(caught.value)
    assert message.startswith("config 'scene.homography_input': ") and "\n" not in message
    assert "mirror image" in message and "set scene.homography_input=centred_y_up" in message
    assert "scene.accept_mirrored=true" in message


def test_a_centred_homography_declared_as_such_gives_the_real_zara01(zara_with, tmp_path: Path) -> None:
    zara_h = np.loadtxt(DATA_ROOT / "ucy/zara01/H.txt")
    cfg, root = zara_with(centred_homography(zara_h), "centred_y_up")
    scene = load_scene(cfg, root, tmp_path / "cache")
    real = load_scene_tracks(_scene_cfg("zara01"), DATA_ROOT)
    for a, b in zip(scene.tracks.tracks, real.tracks, strict=True):
        np.testing.assert_allclose(a.positions_m, b.positions_m, atol=1e-9)


def test_a_mirror_is_kept_only_when_the_scene_says_so(zara_with, tmp_path: Path, caplog) -> None:
    zara_h = np.loadtxt(DATA_ROOT / "ucy/zara01/H.txt")
    flip = np.array([[-1.0, 0.0, 720.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # columns about the image middle
    cfg, root = zara_with(zara_h @ flip, "image", geometry=None)
    with pytest.raises(ConfigError, match="^config 'scene.homography_input': .*mirror image"):
        load_scene(cfg, root, tmp_path / "cache")
    cfg.accept_mirrored = True
    with caplog.at_level(logging.WARNING):
        load_scene(cfg, root, tmp_path / "cache")
    assert "MIRROR IMAGE of the place (kept: scene.accept_mirrored=true)" in caplog.text


def test_biwi_with_the_wrong_pixel_order_is_refused(tmp_path: Path) -> None:
    cfg = _scene_cfg("hotel")
    cfg.pixel_order = "col_row"
    with pytest.raises(ConfigError, match=r"^config 'scene.pixel_order': .*mirror image.*set scene.pixel_order=row_col"):
        load_scene(cfg, DATA_ROOT, tmp_path)


def test_a_horizon_across_the_image_is_refused(tmp_path: Path) -> None:
    tilted = H_IMAGE + np.array([[0, 0, 0], [0, 0, 0], [0.0, 0.004, -1.0]])  # w = 0 at row 250
    cfg = write_ucy_scene(tmp_path, homography=tilted, bounds_m=[-100.0, 100.0, -100.0, 100.0])
    with pytest.raises(ConfigError, match=r"^config 'scene.homography': .*horizon inside the 720x576 video"):
        load_scene(cfg, tmp_path, tmp_path / "cache")


# ---- world tracks shipped beside the pixel annotation ------------------------------------------------


def _world_rows(tracks, transform=lambda xy: xy, step_frames: int = 10):
    """Rows ``frame id x y`` sampled every ``step_frames`` from the converted tracks (linear in time)."""
    rows = []
    for track in tracks.tracks:
        frames = np.arange(np.ceil(track.times_s[0] * 25), track.times_s[-1] * 25 + 1e-9, step_frames)
        xy = np.column_stack([np.interp(frames / 25, track.times_s, track.positions_m[:, k]) for k in (0, 1)])
        rows += [(f, track.ped_id, x, y) for f, (x, y) in zip(frames, transform(xy))]
    return rows


@pytest.fixture
def zara_world(tmp_path: Path):
    """zara01 with a world-track file written by ``transform`` of its converted tracks: (cfg, root)."""
    real = load_scene_tracks(_scene_cfg("zara01"), DATA_ROOT)

    def make(transform, frame: str = "same"):
        root = tmp_path / "data"
        for name in ("annotation.vsp", "H.txt"):
            (root / "ucy/zara01").mkdir(parents=True, exist_ok=True)
            shutil.copyfile(DATA_ROOT / "ucy/zara01" / name, root / "ucy/zara01" / name)
        write_world_tracks(root / "ucy/zara01/world.txt", _world_rows(real, transform))
        cfg = _scene_cfg("zara01")
        OmegaConf.update(cfg, "source.world_tracks", "ucy/zara01/world.txt")
        OmegaConf.update(cfg, "source.world_tracks_frame", frame)
        return cfg, root

    return make


def test_world_tracks_that_agree_are_reported(zara_world, tmp_path: Path) -> None:
    cfg, root = zara_world(lambda xy: xy)
    scene = load_scene(cfg, root, tmp_path / "cache")
    agreement = scene.world_tracks
    assert agreement.matched > 4000 and agreement.unmatched == 0
    assert agreement.worst_m < 1e-6 and agreement.fit_det == pytest.approx(1.0)
    assert scene.inputs["data/ucy/zara01/world.txt"] != "missing"


def test_world_tracks_that_are_a_mirror_image_are_refused(zara_world, tmp_path: Path) -> None:
    for frame in ("same", "other"):
        cfg, root = zara_world(lambda xy: xy * [-1.0, 1.0], frame)
        with pytest.raises(InputFileError, match=r"world.txt: is a mirror image of the tracks converted") as caught:
            load_scene(cfg, root, tmp_path / "cache")
        assert "determinant -1" in str(caught.value)


def test_world_tracks_in_another_frame(zara_world, tmp_path: Path) -> None:
    # The common copies of zara01 are an affine map of our frame (scale 0.81 x 1.10, turned 180 degrees).
    other = np.array([[-0.8108, 0.0], [0.0465, -1.1016]])
    cfg, root = zara_world(lambda xy: xy @ other.T + [5.8, 20.0])
    with pytest.raises(InputFileError, match=r"differs from the converted tracks by up to .* another world frame "
                                             r"\(set scene.source.world_tracks_frame=other\)"):
        load_scene(cfg, root, tmp_path / "cache")
    cfg.source.world_tracks_frame = "other"
    assert load_scene(cfg, root, tmp_path / "cache").world_tracks.fit_det == pytest.approx(np.linalg.det(other))


def test_world_tracks_that_do_not_correspond_are_refused(zara_world, tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    cfg, root = zara_world(lambda xy: xy + rng.normal(0.0, 1.0, xy.shape))
    with pytest.raises(InputFileError, match="the tracks do not correspond"):
        load_scene(cfg, root, tmp_path / "cache")


# ---- the obstacle section of a .vsp becomes walls ----------------------------------------------------


def test_vsp_obstacles_become_walls_of_a_scene_without_a_map(tmp_path: Path) -> None:
    wall = [(-200.0, 150.0), (-40.0, 150.0)]  # image pixels (160, 138) .. (320, 138): world y = 7.76, x 4 .. 0
    cfg = write_ucy_scene(tmp_path, obstacles=[wall], obstacle_line_width_m=0.3)
    scene = load_scene(cfg, tmp_path, tmp_path / "cache")
    assert len(scene.obstacles.polygons) == 1
    probe = np.array([[2.0, 7.76], [2.0, 7.76 + 0.14], [2.0, 7.76 + 0.16], [4.1, 7.76], [4.2, 7.76]])
    assert scene.obstacles.contains(probe).tolist() == [True, True, False, True, False]  # square caps: +0.15 m
    ymax = scene.obstacles.bounds_m[3]
    assert ymax >= 7.76 + 0.15 + 1.0 - 1e-9  # the bounds take the walls in
    assert "obstacle_0" in scene.map_urdf.read_text()


# ---- authored geometry on the walkway, and bounds that leave the people out -----------------------------


def test_a_box_on_the_walkway_is_refused_naming_it(tmp_path: Path) -> None:
    geometry = tmp_path / "geometry.yaml"
    geometry.write_text("boxes:\n"
                        "  - {name: kiosk, centre_m: [0.5, 12.76], size_m: [3.0, 1.0, 2.5]}\n"  # across walker 1
                        "  - {name: canopy, centre_m: [0.5, 12.76], size_m: [3.0, 1.0, 0.2], base_z_m: 2.5}\n"
                        "  - {name: bench, centre_m: [20.0, 20.0], size_m: [1.0, 1.0, 0.5]}\n")
    cfg = write_ucy_scene(tmp_path, geometry=str(geometry))
    with pytest.raises(InputFileError) as caught:
        load_scene(cfg, tmp_path, tmp_path / "cache")
    message = str(caught.value)
    assert message.startswith(f"{geometry}: box(es) standing where people walk: kiosk (")
    assert "canopy" not in message and "bench" not in message  # overhead, and off the walkway
    assert f"at {CHECK_RATE_HZ:g} Hz" in message and "scene.walkway.max_in_box_fraction = 0.005" in message


def test_bounds_that_leave_the_tracks_out_are_refused(tmp_path: Path) -> None:
    # Walker 1 walks along y = 12.76 m from x = 6.5 to -8.5, walker 2 along x = -2.25 from y = 15.76 to 5.76.
    cfg = write_ucy_scene(tmp_path, bounds_m=[-10.0, 3.0, 0.0, 20.0])  # cuts off x > 3: by less than max_outside_m
    with pytest.raises(ConfigError, match=r"^config 'scene.bounds_m': .* track points lie outside the scene bounds "
                                          r"x \[-10.00, 3.00\]"):
        load_scene(cfg, tmp_path, tmp_path / "cache")
    far = write_ucy_scene(tmp_path, bounds_m=[100.0, 120.0, 100.0, 120.0])  # excludes every track
    with pytest.raises(InputFileError, match=r"a.vsp: 2 of 2 tracks \(100.0%\) cannot be real \(far_outside_bounds 2"):
        load_scene(far, tmp_path, tmp_path / "cache")


def test_one_absurd_row_does_not_stretch_the_handedness_region() -> None:
    """Without an image size the region is the tracks' 1st-99th percentile of pixels: a row at 1e9 m (dropped as
    implausible after this check) cannot pull the region over a projective homography's horizon."""
    from types import SimpleNamespace

    from factory.scene.checks import _image_region
    from factory.sources.homography import Homography
    from factory.sources.tracks import Track, TrackSet

    def track(ped: int, xy: np.ndarray) -> Track:
        n = len(xy)
        return Track(ped, np.arange(n) * 0.4, xy, np.zeros((n, 2)), xy[-1])

    line = np.stack([np.linspace(0.0, 10.0, 200), np.linspace(0.0, 5.0, 200)], axis=1)
    absurd = np.array([[0.0, 0.0], [1e9, 1e9]])
    tracks = TrackSet((track(0, line), track(1, absurd)), {})
    cfg = SimpleNamespace(source=SimpleNamespace(image_size_px=None), obstacle_map=None, reference_image=None)
    homography = Homography(np.diag([0.05, -0.05, 1.0]), "col_row")  # 20 px per metre, row down
    (c0, r0, c1, r1), text = _image_region(cfg, Path("/nonexistent"), homography, tracks)
    assert "percentile" in text
    assert -1.0 <= c0 and c1 <= 201.0 and -101.0 <= r0 and r1 <= 1.0  # the walked line, not the 1e9 row
