"""Track sources: real BIWI / UCY data, and tiny files for every bad-input case."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from omegaconf import DictConfig, OmegaConf

from common.errors import ConfigError, InputFileError
from factory.config import SceneConfig, SourceConfig
from factory.sources.formats.biwi import biwi_video_fps
from factory.sources.formats.ucy import image_px_to_vsp, parse_vsp, vsp_to_image_px
from factory.sources.homography import load_homography
from factory.sources.parsing import merge_groups
from factory.sources.registry import load_scene_tracks, registered_sources
from factory.sources.tracks import NO_GROUP, TrackSet, finite_difference_velocities, resample_tracks

SceneFactory = Callable[[str], DictConfig]


@pytest.fixture(scope="module")
def real_tracks(data_root: Path, scene_cfg: SceneFactory) -> Callable[[str], TrackSet]:
    cache: dict[str, TrackSet] = {}

    def get(name: str) -> TrackSet:
        if name not in cache:
            cache[name] = load_scene_tracks(scene_cfg(name), data_root)
        return cache[name]

    return get


def speeds(track_set: TrackSet) -> np.ndarray:
    return np.concatenate([np.hypot(*t.velocities_mps.T) for t in track_set.tracks])


# ------------------------------------------------------------------------------ BIWI (real)


@pytest.mark.parametrize(("name", "kept", "one_obs"), [("eth", 360, 0), ("hotel", 389, 1)])
def test_biwi_counts(real_tracks, name: str, kept: int, one_obs: int) -> None:
    track_set = real_tracks(name)
    assert len(track_set.tracks) == kept
    assert track_set.skipped == {"one_observation": one_obs}
    assert len(track_set.tracks) + track_set.skipped["one_observation"] == {"eth": 360, "hotel": 390}[name]
    ids = [t.ped_id for t in track_set.tracks]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    for track in track_set.tracks:
        assert np.all(np.diff(track.times_s) > 0)
        np.testing.assert_array_equal(track.goal_m, track.positions_m[-1])


@pytest.mark.parametrize(("name", "frame_step", "video_fps"), [("eth", 6, 15.0), ("hotel", 10, 25.0)])
def test_biwi_time_step_from_the_data(data_root, scene_cfg, real_tracks, name, frame_step, video_fps) -> None:
    cfg = scene_cfg(name)
    frames = np.loadtxt(data_root / cfg.source.path, usecols=0)
    assert np.median(np.diff(np.unique(frames))) == frame_step
    assert biwi_video_fps(Path("obsmat.txt"), frames, 2.5, None) == video_fps
    steps = np.concatenate([np.diff(t.times_s) for t in real_tracks(name).tracks])
    assert np.median(steps) == pytest.approx(0.4)
    np.testing.assert_allclose(steps / 0.4, np.round(steps / 0.4), atol=1e-9)  # whole annotation steps


@pytest.mark.parametrize("name", ["eth", "hotel"])
def test_biwi_velocity_columns_are_central_differences_of_the_time_base(real_tracks, name) -> None:
    # Only the right frame rate makes the file's own velocities match its positions.
    errors = [
        np.abs(finite_difference_velocities(t.times_s, t.positions_m) - t.velocities_mps).max()
        for t in real_tracks(name).tracks
    ]
    assert np.median(errors) < 1e-3


@pytest.mark.parametrize("name", ["eth", "hotel"])
def test_resampled_speeds_agree_with_biwi_velocity_columns(real_tracks, name) -> None:
    raw = real_tracks(name)
    resampled = {t.ped_id: t for t in resample_tracks(raw, 10.0).tracks}
    errors = []
    for track in raw.tracks:
        grid = resampled[track.ped_id]
        inside = (track.times_s >= grid.times_s[0]) & (track.times_s <= grid.times_s[-1])
        grid_speed = np.interp(track.times_s[inside], grid.times_s, np.hypot(*grid.velocities_mps.T))
        errors.append(grid_speed - np.hypot(*track.velocities_mps[inside].T))
    errors = np.abs(np.concatenate(errors))
    assert len(errors) > 0.8 * sum(len(t) for t in raw.tracks)  # all but the ends off the grid
    assert np.median(errors) < 0.1


def test_biwi_groups_are_merged_and_named_by_smallest_id(real_tracks) -> None:
    track_set = real_tracks("eth")
    by_id = {t.ped_id: t for t in track_set.tracks}
    members = [p for g in track_set.groups for p in g]
    assert len(members) == len(set(members)) == 159  # 167 listed, 8 repeats across lines
    # groups.txt lists 238 in "240 239 238 237" and "241 242 238 238": one group of six.
    assert (237, 238, 239, 240, 241, 242) in track_set.groups
    assert {by_id[p].group_id for p in (237, 238, 239, 240, 241, 242)} == {237}
    assert by_id[1].group_id == NO_GROUP
    assert by_id[5].group_id == by_id[4].group_id == 4


def test_video_fps_setting_overrides_the_derived_rate(data_root, scene_cfg) -> None:
    cfg = scene_cfg("eth")
    cfg.source.video_fps = 25.0
    track = load_scene_tracks(cfg, data_root).tracks[0]
    assert track.times_s[0] == pytest.approx(780 / 25.0)


# ------------------------------------------------------------------------------ UCY (real)


def test_zara01_tracks_are_metres_with_walking_speeds(real_tracks) -> None:
    track_set = real_tracks("zara01")
    assert len(track_set.tracks) == 148 and track_set.skipped == {"one_observation": 0}
    assert [t.ped_id for t in track_set.tracks] == list(range(1, 149))
    assert 0.5 < np.median(speeds(track_set)) < 2.0
    assert 0.5 < np.median(speeds(resample_tracks(track_set, 10.0))) < 2.0
    positions = np.concatenate([t.positions_m for t in track_set.tracks])
    extent_m = positions.max(axis=0) - positions.min(axis=0)
    assert np.all((extent_m > 8.0) & (extent_m < 25.0))  # a street, not hundreds of pixels


def test_zara01_tracks_cover_the_pavement_not_the_shop_front(data_root, scene_cfg, real_tracks) -> None:
    cfg = scene_cfg("zara01")
    homography = load_homography(data_root / cfg.homography, cfg.pixel_order)
    positions = np.concatenate([t.positions_m for t in real_tracks("zara01").tracks])
    cols, rows = homography.world_to_pixels(positions).T  # reference.png pixels
    width, height = cfg.source.image_size_px
    assert np.mean((cols >= -5) & (cols <= width + 5) & (rows >= -5) & (rows <= height + 15)) > 0.99
    on_shop_front = (cols < 450) & (rows < 240)  # the Zara building, top-left of reference.png
    assert np.mean(on_shop_front) < 0.05
    flipped_rows = height - rows  # what a y-down reading of the vsp would give
    assert np.mean((cols < 450) & (flipped_rows < 240)) > 0.3


def test_ucy_world_is_not_mirrored(tmp_path, data_root, scene_cfg) -> None:
    # One pedestrian walks right on screen, one walks up; seen from above, turning the first
    # direction onto the second is counter-clockwise in any unmirrored world frame.
    cfg = scene_cfg("zara01")
    (tmp_path / "a.vsp").write_text(
        "2 - the number of splines\n2\n0 0 0 0\n50 0 25 0\n2\n0 0 0 0\n0 50 25 0\n"
    )
    cfg.source.path = "a.vsp"
    cfg.homography = str(data_root / cfg.homography)
    right, up = (t.velocities_mps[0] for t in load_scene_tracks(cfg, tmp_path).tracks)
    assert right[0] * up[1] - right[1] * up[0] > 0


def test_vsp_image_conversion_round_trips() -> None:
    xy = np.array([[0.0, 0.0], [-360.0, 288.0], [100.0, -50.0]])
    np.testing.assert_array_equal(vsp_to_image_px(xy, [720, 576]), [[360, 288], [0, 0], [460, 338]])
    np.testing.assert_array_equal(image_px_to_vsp(vsp_to_image_px(xy, [720, 576]), [720, 576]), xy)


# ------------------------------------------------------------------------------ registry


def scene(path: str, kind: str, **kwargs) -> DictConfig:
    """A scene config node (OmegaConf over the real schema) for a tiny test file."""
    homography = kwargs.pop("homography", None)
    pixel_order = kwargs.pop("pixel_order", "col_row")
    source = SourceConfig(type=kind, path=path, **kwargs)
    return OmegaConf.structured(SceneConfig(name="tiny", source=source, homography=homography, pixel_order=pixel_order))


def test_registry_names_and_unknown_type(tmp_path) -> None:
    assert {"biwi_obsmat", "ucy_vsp", "plain_txt"} <= set(registered_sources())
    with pytest.raises(ConfigError, match=r"scene\.source\.type.*'nope'.*biwi_obsmat, plain_txt, ucy_vsp"):
        load_scene_tracks(scene("x.txt", "nope"), tmp_path)


def test_dataclass_config_works_like_omegaconf(tmp_path) -> None:
    (tmp_path / "t.txt").write_text("0 1 0 0\n5 1 1 0\n")
    cfg = SceneConfig(name="tiny", source=SourceConfig(type="plain_txt", path="t.txt", video_fps=10.0))
    track = load_scene_tracks(cfg, tmp_path).tracks[0]
    np.testing.assert_allclose(track.times_s, [0.0, 0.5])
    np.testing.assert_allclose(track.velocities_mps, [[2.0, 0.0], [2.0, 0.0]])


# ------------------------------------------------------------------------------ bad input

OBSMAT_ROW = "{frame} {ped} {x} 0 {y} 1.0 0 0.5"
GOOD_ROWS = {
    "biwi_obsmat": [OBSMAT_ROW.format(frame=f, ped=p, x=p, y=f / 10) for f in (10, 20, 30) for p in (1, 2)],
    "plain_txt": [f"{f} {p} {p} {f / 10}" for f in (10, 20, 30) for p in (1, 2)],
}
EXTRA = {"biwi_obsmat": {}, "plain_txt": {"video_fps": 25.0}}


def write_table(tmp_path: Path, kind: str, lines: list[str]) -> DictConfig:
    (tmp_path / "obs.txt").write_text("\n".join(lines) + "\n")
    return scene("obs.txt", kind, **EXTRA[kind])


def with_field(row: str, index: int, value: str) -> str:
    fields = row.split()
    fields[index] = value
    return " ".join(fields)


@pytest.mark.parametrize("kind", ["biwi_obsmat", "plain_txt"])
@pytest.mark.parametrize(
    ("bad_row", "message"),
    [
        (lambda row: row + " 7", r"expected \d numbers, found \d fields"),
        (lambda row: row.rsplit(maxsplit=1)[0], r"expected \d numbers, found \d fields"),
        (lambda row: with_field(row, 2, "abc"), r"not a number: 'abc'"),
        (lambda row: with_field(row, 2, "nan"), r"non-finite"),
        (lambda row: with_field(row, 3, "-inf"), r"non-finite"),
        (lambda row: with_field(row, 1, "1.5"), r"pedestrian id must be an integer"),
    ],
)
def test_malformed_row_names_its_line(tmp_path, kind, bad_row, message) -> None:
    lines = list(GOOD_ROWS[kind])
    lines.insert(3, "")  # blank lines are ignored but still counted
    lines[4] = bad_row(lines[4])
    with pytest.raises(InputFileError, match=message) as error:
        load_scene_tracks(write_table(tmp_path, kind, lines), tmp_path)
    assert error.value.line == 5 and "obs.txt:5:" in str(error.value)


@pytest.mark.parametrize("kind", ["biwi_obsmat", "plain_txt"])
def test_duplicate_timestamp_names_the_second_line(tmp_path, kind) -> None:
    lines = GOOD_ROWS[kind] + [with_field(GOOD_ROWS[kind][2], 2, "5.5")]  # ped 1 at frame 20 again
    with pytest.raises(InputFileError, match=r"pedestrian 1 has time 0\.8 s twice \(also on line 3\)") as error:
        load_scene_tracks(write_table(tmp_path, kind, lines), tmp_path)
    assert error.value.line == 7


@pytest.mark.parametrize("kind", ["biwi_obsmat", "plain_txt"])
def test_single_observation_is_skipped_and_counted(tmp_path, kind) -> None:
    lone = with_field(GOOD_ROWS[kind][0], 1, "9")
    track_set = load_scene_tracks(write_table(tmp_path, kind, GOOD_ROWS[kind] + [lone]), tmp_path)
    assert [t.ped_id for t in track_set.tracks] == [1, 2]
    assert track_set.skipped["one_observation"] == 1


@pytest.mark.parametrize("kind", ["biwi_obsmat", "plain_txt", "ucy_vsp"])
@pytest.mark.parametrize(("content", "message"), [(None, "file not found"), ("", "empty"), ("\n \n", "empty")])
def test_missing_or_empty_file(tmp_path, kind, content, message) -> None:
    if content is not None:
        (tmp_path / "obs.txt").write_text(content)
    cfg = scene("obs.txt", kind, **EXTRA.get(kind, {}))
    if kind == "ucy_vsp":
        (tmp_path / "H.txt").write_text("1 0 0\n0 1 0\n0 0 1\n")
        cfg.homography = "H.txt"
        cfg.source.image_size_px = [720, 576]
    with pytest.raises(InputFileError, match=message):
        load_scene_tracks(cfg, tmp_path)


def test_biwi_groups_file(tmp_path) -> None:
    lines = GOOD_ROWS["biwi_obsmat"] + [OBSMAT_ROW.format(frame=f, ped=3, x=3, y=0) for f in (10, 20)]
    cfg = write_table(tmp_path, "biwi_obsmat", lines)
    cfg.source.groups = "groups.txt"
    (tmp_path / "groups.txt").write_text(" 2 1\n\n 3 9\n")  # 9 is not in the file
    track_set = load_scene_tracks(cfg, tmp_path)
    assert track_set.groups == ((1, 2),)
    assert [t.group_id for t in track_set.tracks] == [1, 1, NO_GROUP]
    (tmp_path / "groups.txt").write_text("1 2\n1 x\n")
    with pytest.raises(InputFileError, match=r"groups\.txt:2: group members must be integer ids"):
        load_scene_tracks(cfg, tmp_path)


def test_merge_groups() -> None:
    assert merge_groups([[5, 4], [6, 3, 2], [2, 7], [8, 8], [9]]) == ((2, 3, 6, 7), (4, 5))


def test_plain_txt_needs_a_frame_rate(tmp_path) -> None:
    (tmp_path / "obs.txt").write_text("\n".join(GOOD_ROWS["plain_txt"]))
    with pytest.raises(ConfigError, match=r"scene\.source\.video_fps"):
        load_scene_tracks(scene("obs.txt", "plain_txt"), tmp_path)


def test_plain_txt_pixels_through_the_homography(tmp_path) -> None:
    (tmp_path / "obs.txt").write_text("0\t1\t100\t200\n10\t1\t110\t200\n")
    (tmp_path / "H.txt").write_text("0.5 0 1\n0 0.25 2\n0 0 1\n")
    for order, first in (("col_row", [51.0, 52.0]), ("row_col", [101.0, 27.0])):
        cfg = scene("obs.txt", "plain_txt", video_fps=25.0, homography="H.txt", pixel_order=order)
        track = load_scene_tracks(cfg, tmp_path).tracks[0]
        np.testing.assert_allclose(track.positions_m[0], first)
    assert track.times_s[1] == pytest.approx(0.4)


# ------------------------------------------------------------------------------ UCY (bad input)

VSP_GOOD = [
    "2 - the number of splines",
    "3 - Num of control points",
    "10.0 -20.0 0 90.0 - (2D point, m_id)",
    "20.0 -20.0 25 90.0 - (2D point, m_id)",
    "30.0 -20.0 50 -90.5 - (2D point, m_id)",
    "2 - Num of control points",
    "0.0 0.0 5 0.0 - (2D point, m_id)",
    "0.0 25.0 30 0.0 - (2D point, m_id)",
]


def vsp_scene(tmp_path: Path, lines: list[str]) -> DictConfig:
    (tmp_path / "a.vsp").write_text("\n".join(lines) + "\n")
    (tmp_path / "H.txt").write_text("0.04 0 0\n0 0.04 0\n0 0 1\n")  # 4 cm per pixel
    return scene("a.vsp", "ucy_vsp", homography="H.txt", image_size_px=[100, 80])


def test_vsp_reads_splines(tmp_path) -> None:
    track_set = load_scene_tracks(vsp_scene(tmp_path, VSP_GOOD), tmp_path)
    first, second = track_set.tracks
    assert (first.ped_id, second.ped_id) == (1, 2)
    np.testing.assert_allclose(first.times_s, [0.0, 1.0, 2.0])
    # (col, row) = (x + 50, 40 - y) image pixels, then 4 cm per pixel.
    np.testing.assert_allclose(first.positions_m, [[2.4, 2.4], [2.8, 2.4], [3.2, 2.4]])
    np.testing.assert_allclose(first.velocities_mps, [[0.4, 0.0]] * 3)
    np.testing.assert_allclose(second.velocities_mps, [[0.0, -1.0]] * 2)  # vsp y up = row down


def test_vsp_exact_repeat_is_dropped(tmp_path) -> None:
    lines = VSP_GOOD[:4] + [VSP_GOOD[3]] + VSP_GOOD[4:]
    lines[1] = "4 - Num of control points"
    track = load_scene_tracks(vsp_scene(tmp_path, lines), tmp_path).tracks[0]
    np.testing.assert_allclose(track.times_s, [0.0, 1.0, 2.0])


def test_vsp_single_point_spline_is_skipped(tmp_path) -> None:
    lines = VSP_GOOD[:5] + ["1 - Num of control points", VSP_GOOD[6]]
    track_set = load_scene_tracks(vsp_scene(tmp_path, lines), tmp_path)
    assert [t.ped_id for t in track_set.tracks] == [1]
    assert track_set.skipped == {"one_observation": 1}


@pytest.mark.parametrize(
    ("index", "text", "line", "message"),
    [
        (0, "two - the number of splines", 1, "number of splines"),
        (5, "2.5 - Num of control points", 6, "number of control points"),
        (5, "0 - Num of control points", 6, "spline 2 has no control points"),
        (3, "20.0 -20.0 25 - (2D point, m_id)", 4, "expected 4 numbers, found 3"),
        (3, "20.0 x 25 90 - (2D point, m_id)", 4, "not a number: 'x'"),
        (3, "nan -20.0 25 90 - (2D point, m_id)", 4, "non-finite"),
        (3, "25.0 -20.0 0 90 - (2D point, m_id)", 4, r"frame 0 has two positions \(also line 3\)"),
        (4, "30.0 -20.0 10 90 - (2D point, m_id)", 5, r"frame 10 goes back in time \(line 4 has frame 25\)"),
        (0, "3 - the number of splines", 8, "file ends after 2 of 3 splines"),  # at the last line read
        (5, "3 - Num of control points", 8, "spline 2 ends after 2 of 3 points"),
        (8, "1 - Num of control points", 9, "file ends after 0 of 1 obstacles"),  # read as the obstacle count
        (8, "0.0 25.0 30 0.0 - (2D point, m_id)", 9, r"the number of obstacles \(after the last of 2 splines\)"),
    ],
)
def test_vsp_malformed_names_its_line(tmp_path, index, text, line, message) -> None:
    lines = list(VSP_GOOD) + [""]  # index 8: a trailing line, blank unless replaced
    lines[index] = text
    with pytest.raises(InputFileError, match=message) as error:
        load_scene_tracks(vsp_scene(tmp_path, lines), tmp_path)
    assert error.value.line == line and f"a.vsp:{line}:" in str(error.value)


def test_vsp_needs_a_homography_and_the_image_size(tmp_path) -> None:
    cfg = vsp_scene(tmp_path, VSP_GOOD)
    cfg.homography = None
    with pytest.raises(ConfigError, match=r"scene\.homography"):
        load_scene_tracks(cfg, tmp_path)
    cfg = vsp_scene(tmp_path, VSP_GOOD)
    cfg.source.image_size_px = None
    with pytest.raises(ConfigError, match=r"scene\.source\.image_size_px"):
        load_scene_tracks(cfg, tmp_path)


def test_parse_vsp_keeps_line_numbers(data_root, scene_cfg) -> None:
    vsp = parse_vsp(data_root / scene_cfg("zara01").source.path)
    splines = vsp.splines
    assert vsp.obstacles == []
    assert len(splines) == 148 and sum(len(s) for s in splines) == 1520
    np.testing.assert_array_equal(splines[0][0], [279.0, -123.0, 0.0, 3.0])  # line 3 of the file
