"""Bad input never half-writes a dataset: one clear line naming the culprit, a non-zero exit, no out_dir.

Bad data is built in ``tmp_path`` copies of the real scene files (never in /work/shared): the real
Hotel and Zara 1 files are copied, one thing in the copy is damaged, and ``data_root`` points there.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from common.errors import FactoryError
from common.paths import DATA_ROOT_ENV, REPO_ROOT, group_options, resolve_data_root
from factory.dataset.manifest import read_manifest
from factory.run.pipeline import build_population, count_outside_map, run_factory
from factory.scene.load import load_scene
from tests.factory.conftest import compose_factory

HOTEL = "ewap_dataset/seq_hotel"
ZARA = "ucy/zara01"
SCENE_FILES = {"hotel": [f"{HOTEL}/{n}" for n in ("obsmat.txt", "H.txt", "map.png", "groups.txt")],
               "zara01": [f"{ZARA}/{n}" for n in ("annotation.vsp", "H.txt")]}
TINY = ["camera.width_px=32", "camera.height_px=24", "select.max_pedestrians=1", "progress=false"]
OBSMAT_ROW = "{frame:.7e} {ped:.7e} {x:.7e} 0 {y:.7e} 0 0 0"  # frame id x z y vx vz vy (BIWI)
REAL_DATA = resolve_data_root(None)  # the real files ($SOCNAV_DATA_ROOT or ../shared/data), read only


@pytest.fixture(autouse=True)
def _no_data_root_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(DATA_ROOT_ENV, raising=False)  # it would override data_root=<the damaged copy>


@pytest.fixture
def data(tmp_path: Path) -> Path:
    """A writable copy of the real Hotel and Zara 1 input files, laid out like /work/shared/data."""
    root = tmp_path / "data"
    for rel in (rel for files in SCENE_FILES.values() for rel in files):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(REAL_DATA / rel, root / rel)
    return root


def set_line(path: Path, line_no: int, text: str) -> None:
    lines = path.read_text().splitlines()
    lines[line_no - 1] = text
    path.write_text("\n".join(lines) + "\n")


def truncate(path: Path, size_bytes: int) -> None:
    path.write_bytes(path.read_bytes()[:size_bytes])


def config(scene: str, data_root: Path, out_dir: Path, *overrides: str):
    return compose_factory([f"+scene={scene}", f"data_root={data_root}", f"out_dir={out_dir}", *TINY, *overrides])


def fails_cleanly(cfg, out_dir: Path) -> str:
    """Run, expect a FactoryError; returns its message after checking it is one line and nothing was written."""
    with pytest.raises(FactoryError) as caught:
        run_factory(cfg)
    message = str(caught.value)
    assert "\n" not in message and message.strip() == message
    assert not out_dir.exists(), f"{out_dir} was created for a run that failed on bad input"
    return message


# ---- damaged input files ----------------------------------------------------------------------------

Damage = Callable[[Path], None]
DAMAGE: dict[str, tuple[str, Damage, str]] = {
    # name: (scene, damage to the copy, expected message after "<data_root>/")
    "obsmat-short-line": ("hotel", lambda d: set_line(d / HOTEL / "obsmat.txt", 7, "1 2 3"),
                          f"{HOTEL}/obsmat.txt:7: expected 8 numbers, found 3 fields"),
    "obsmat-not-a-number": ("hotel", lambda d: set_line(d / HOTEL / "obsmat.txt", 12, "10 3 1.5 0 x2 0 0 0"),
                            f"{HOTEL}/obsmat.txt:12: not a number: 'x2'"),
    "obsmat-nan-x": ("hotel", lambda d: set_line(d / HOTEL / "obsmat.txt", 40, "10 3 nan 0 1 0 0 0"),
                     f"{HOTEL}/obsmat.txt:40: non-finite value in '10 3 nan 0 1 0 0 0'"),
    "obsmat-inf-y": ("hotel", lambda d: set_line(d / HOTEL / "obsmat.txt", 6544, "10 3 1 0 -inf 0 0 0"),
                     f"{HOTEL}/obsmat.txt:6544: non-finite value in '10 3 1 0 -inf 0 0 0'"),
    "obsmat-fractional-id": ("hotel", lambda d: set_line(d / HOTEL / "obsmat.txt", 7, "10 2.5 1 0 1 0 0 0"),
                             f"{HOTEL}/obsmat.txt:7: pedestrian id must be an integer, got 2.5"),
    "obsmat-empty": ("hotel", lambda d: (d / HOTEL / "obsmat.txt").write_text("\n\n"),
                     f"{HOTEL}/obsmat.txt: no observations (empty file)"),
    "vsp-bad-point": ("zara01", lambda d: set_line(d / ZARA / "annotation.vsp", 5, "148.0 oops 55 84.3 - (2D point)"),
                      f"{ZARA}/annotation.vsp:5: not a number: 'oops'"),
    "vsp-short-point": ("zara01", lambda d: set_line(d / ZARA / "annotation.vsp", 6, "82.0 -135.0 - (2D point, m_id)"),
                        f"{ZARA}/annotation.vsp:6: expected 4 numbers, found 2 fields"),
    "vsp-bad-count": ("zara01", lambda d: set_line(d / ZARA / "annotation.vsp", 2, "nine - Num of control points"),
                      f"{ZARA}/annotation.vsp:2: expected the number of control points (one integer), got 'nine'"),
    "vsp-nan": ("zara01", lambda d: set_line(d / ZARA / "annotation.vsp", 4, "nan -123.0 25 90.0 - (2D point, m_id)"),
                f"{ZARA}/annotation.vsp:4: non-finite value in 'nan -123.0 25 90.0'"),
    "hotel-missing-homography": ("hotel", lambda d: (d / HOTEL / "H.txt").unlink(),
                                 f"{HOTEL}/H.txt: homography file not found"),
    "zara-missing-homography": ("zara01", lambda d: (d / ZARA / "H.txt").unlink(),
                                f"{ZARA}/H.txt: homography file not found"),
    "hotel-singular-homography": ("hotel", lambda d: (d / HOTEL / "H.txt").write_text("1 2 3\n2 4 6\n0 0 1\n"),
                                  f"{HOTEL}/H.txt: homography is singular (cannot map pixels to metres)"),
    "zara-zero-homography": ("zara01", lambda d: (d / ZARA / "H.txt").write_text("0 0 0\n0 0 0\n0 0 0\n"),
                             f"{ZARA}/H.txt: homography is singular (cannot map pixels to metres)"),
    "homography-not-numbers": ("hotel", lambda d: (d / HOTEL / "H.txt").write_text("1 0 0\n0 one 0\n0 0 1\n"),
                               f"{HOTEL}/H.txt: not a 3x3 matrix of numbers"),
    "map-not-an-image": ("hotel", lambda d: (d / HOTEL / "map.png").write_bytes(b"this is not a PNG"),
                         f"{HOTEL}/map.png: not a readable image (expected a PNG mask, non-zero = obstacle)"),
    "map-truncated": ("hotel", lambda d: truncate(d / HOTEL / "map.png", 200),
                      f"{HOTEL}/map.png: not a readable image (expected a PNG mask, non-zero = obstacle)"),
    "map-missing": ("hotel", lambda d: (d / HOTEL / "map.png").unlink(),
                    f"{HOTEL}/map.png: obstacle map image not found"),
}


@pytest.mark.parametrize("case", list(DAMAGE))
def test_damaged_input_file(case: str, data: Path, tmp_path: Path) -> None:
    scene, damage, expected = DAMAGE[case]
    damage(data)
    out = tmp_path / "out"
    message = fails_cleanly(config(scene, data, out), out)
    assert message.startswith(f"{data}/{expected}"), message


# ---- bad settings ------------------------------------------------------------------------------------

BAD_SETTINGS = {
    "negative-fov": (["camera.hfov_deg=-5"], "config 'camera.hfov_deg': must be in (0, 180), got -5.0"),
    "fov-180": (["camera.hfov_deg=180"], "config 'camera.hfov_deg': must be in (0, 180), got 180.0"),
    "zero-width": (["camera.width_px=0"], "config 'camera.width_px': must be > 0, got 0"),
    "zero-height": (["camera.height_px=0"], "config 'camera.height_px': must be > 0, got 0"),
    "range-at-near-plane": (["camera.max_range_m=0.05"],
                            "config 'camera.max_range_m': must be greater than camera.near_m (0.05), got 0.05"),
    "range-below-near-plane": (["camera.near_m=0.5", "camera.max_range_m=0.3"],
                               "config 'camera.max_range_m': must be greater than camera.near_m (0.5), got 0.3"),
    "zero-workers": (["workers=0"], "config 'workers': must be >= 1, got 0"),
    "negative-workers": (["workers=-2"], "config 'workers': must be >= 1, got -2"),
    "no-data-root": (["data_root=/nonexistent/socnav-data"],
                     "config 'data_root': dataset root /nonexistent/socnav-data does not exist"),
    "max-pedestrians-zero": (["select.max_pedestrians=0"],
                             "config 'select.max_pedestrians': must be >= 1 (or null for all), got 0"),
    "max-pedestrians-negative": (["select.max_pedestrians=-3"],
                                 "config 'select.max_pedestrians': must be >= 1 (or null for all), got -3"),
    "bad-pixel-order": (["scene.pixel_order=rowcol"],
                        "config 'scene.pixel_order': must be col_row or row_col, got 'rowcol'"),
    "bad-homography-input": (["scene.homography_input=pixels"],
                             "config 'scene.homography_input': must be image or centred_y_up, got 'pixels'"),
    "zero-max-speed": (["scene.plausibility.max_speed_mps=0"],
                       "config 'scene.plausibility.max_speed_mps': must be > 0, got 0"),
    "unknown-ped-ids": (["select.ped_ids=[99998,99999]"], "config 'select.ped_ids': no usable real trajectory of "
                        "scene hotel has one of the ids [99998, 99999]"),
}


@pytest.mark.parametrize("case", list(BAD_SETTINGS))
def test_bad_setting(case: str, tmp_path: Path) -> None:
    overrides, expected = BAD_SETTINGS[case]
    out = tmp_path / "out"
    assert fails_cleanly(config("hotel", REAL_DATA, out, *overrides), out) == expected


def test_missing_scene(tmp_path: Path) -> None:
    out = tmp_path / "out"
    message = fails_cleanly(compose_factory([f"data_root={REAL_DATA}", f"out_dir={out}", *TINY]), out)
    assert message == ("config 'scene': no scene selected: add +scene=NAME "
                       f"(e.g. +scene=hotel; options: {', '.join(group_options('scene'))})")


@pytest.mark.parametrize("where", ["a-file", "under-a-file"])
def test_unwritable_out_dir(where: str, tmp_path: Path) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("a file where the dataset should go")
    out = blocker if where == "a-file" else blocker / "ds"
    with pytest.raises(FactoryError) as caught:
        run_factory(config("hotel", REAL_DATA, out))
    expected = (f"config 'out_dir': {out} is a file, not a directory" if where == "a-file"
                else f"config 'out_dir': cannot write to {out}: Not a directory")
    assert str(caught.value) == expected
    assert blocker.read_text() == "a file where the dataset should go"


# ---- counted, not errors -------------------------------------------------------------------------------


def test_one_observation_is_skipped_and_leaving_the_map_is_counted(data: Path, tmp_path: Path,
                                                                   caplog: pytest.LogCaptureFixture) -> None:
    baseline_cfg = config("hotel", REAL_DATA, tmp_path / "unused")
    scene = load_scene(baseline_cfg.scene, REAL_DATA)
    world, _, skipped = build_population(baseline_cfg, scene)
    outside = count_outside_map(scene, world)
    obsmat = data / HOTEL / "obsmat.txt"
    extra = [OBSMAT_ROW.format(frame=10, ped=9001, x=0.5, y=-2.0)]  # seen once
    extra += [OBSMAT_ROW.format(frame=f, ped=9002, x=5.8 + f / 100, y=-2.0) for f in (10, 20, 30)]  # off the map
    extra += [OBSMAT_ROW.format(frame=f, ped=9003, x=40.0 + f / 100, y=-2.0) for f in (10, 20, 30)]  # 34 m off it
    obsmat.write_text(obsmat.read_text().rstrip("\n") + "\n" + "\n".join(extra) + "\n")
    out = tmp_path / "out"
    report = run_factory(config("hotel", data, out))
    manifest = read_manifest(out)
    assert report.skipped["one_observation"] == skipped["one_observation"] + 1
    assert manifest["skipped"]["one_observation"] == skipped["one_observation"] + 1
    assert report.skipped["far_outside_bounds"] == manifest["skipped"]["far_outside_bounds"] == 1  # dropped
    assert "1 far_outside_bounds" in report.summary()
    assert report.outside_map == outside + 1  # kept
    assert f"{outside + 1} of {len(world) + 1} trajectories leave the map" in caplog.text
    assert report.pedestrians == 1


def test_a_track_that_cannot_be_real_is_dropped_counted_and_never_written(data: Path, tmp_path: Path) -> None:
    obsmat = data / HOTEL / "obsmat.txt"
    rows = [line.split() for line in obsmat.read_text().splitlines()]
    ids = [float(r[1]) for r in rows]
    ped = next(p for p in ids if ids.count(p) >= 3)
    second = [i for i, p in enumerate(ids) if p == ped][1]
    rows[second][2] = "1e9"  # one mistyped x: 2.5e9 m/s to get there and back
    obsmat.write_text("\n".join(" ".join(r) for r in rows) + "\n")
    out = tmp_path / "out"
    report = run_factory(config("hotel", data, out))
    assert report.skipped["implausible_speed"] == read_manifest(out)["skipped"]["implausible_speed"] == 1
    assert "1 implausible_speed" in report.summary()
    with pytest.raises(FactoryError, match=rf"select.ped_ids.*no usable real trajectory.*\[{int(ped)}\]"):
        run_factory(config("hotel", data, tmp_path / "out2", f"select.ped_ids=[{int(ped)}]"))
    result = run_cli(tmp_path, "+scene=hotel", f"data_root={data}", f"out_dir={tmp_path / 'out3'}")
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"pedestrian {int(ped)} dropped (implausible_speed): step of 2.5e+09 m/s" in result.stdout + result.stderr
    assert "1 implausible_speed" in result.stdout + result.stderr


# ---- the command line ----------------------------------------------------------------------------------


def run_cli(tmp_path: Path, *overrides: str, module: str = "factory.run") -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != DATA_ROOT_ENV}
    command = [sys.executable, "-m", module, f"data_root={REAL_DATA}", *TINY,
               f"hydra.run.dir={tmp_path / 'hydra'}", *overrides]
    return subprocess.run(command, cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=120)


def error_lines(result: subprocess.CompletedProcess) -> list[str]:
    output = result.stdout + result.stderr
    assert "Traceback" not in output, output
    return [line for line in output.splitlines() if "[ERROR]" in line]


@pytest.mark.parametrize("case", ["obsmat-nan", "no-scene", "zero-workers", "out-dir-is-a-file"])
def test_cli_exits_2_with_one_error_line(case: str, data: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    if case == "obsmat-nan":
        set_line(data / HOTEL / "obsmat.txt", 40, "10 3 nan 0 1 0 0 0")
        overrides, expected = ["+scene=hotel", f"data_root={data}"], f"{data}/{HOTEL}/obsmat.txt:40: non-finite value"
    elif case == "no-scene":
        overrides, expected = [], "config 'scene': no scene selected: add +scene=NAME"
    elif case == "zero-workers":
        overrides, expected = ["+scene=hotel", "workers=0"], "config 'workers': must be >= 1, got 0"
    else:
        out.write_text("")
        overrides, expected = ["+scene=hotel"], f"config 'out_dir': {out} is a file, not a directory"
    result = run_cli(tmp_path, *overrides, f"out_dir={out}")
    assert result.returncode == 2, result.stdout + result.stderr
    (line,) = error_lines(result)
    assert re.search(r"\[factory\.run\]\[ERROR\] - ", line) and expected in line, line
    assert out.is_file() if case == "out-dir-is-a-file" else not out.exists()


def test_cli_unknown_scene_names_the_options(tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = run_cli(tmp_path, "+scene=nope", f"out_dir={out}")
    assert result.returncode != 0
    assert "Could not find 'scene/nope'" in result.stderr
    assert all(name in result.stderr for name in ("eth", "hotel", "zara01"))
    assert not out.exists()


@pytest.mark.parametrize("case", ["no-source-type", "schema-as-a-scene"])
def test_cli_scene_that_names_no_files_exits_2(case: str, tmp_path: Path) -> None:
    out = tmp_path / "out"
    if case == "no-source-type":
        scenes = tmp_path / "conf" / "scene"
        scenes.mkdir(parents=True)
        (scenes / "broken.yaml").write_text("# @package scene\ndefaults:\n  - schema\nname: broken\n"
                                            "source:\n  path: plaza/tracks.txt\n")
        overrides = [f"hydra.searchpath=[file://{tmp_path / 'conf'}]", "+scene=broken"]
        expected = "config 'scene.source.type': not set: say which reader reads scene broken's tracks (one of "
    else:
        overrides = ["+scene=schema"]  # Hydra lists the group's schema as one of its options
        expected = "config 'scene.name': not set: a scene option must name its scene (+scene=schema is the scene "
    result = run_cli(tmp_path, *overrides, f"out_dir={out}")
    assert result.returncode == 2, result.stdout + result.stderr
    (line,) = error_lines(result)
    assert expected in line, line
    assert not out.exists()


def test_preview_without_its_reference_image_exits_2_and_writes_nothing(data: Path, tmp_path: Path) -> None:
    out = tmp_path / "preview"
    result = run_cli(tmp_path, "+scene=hotel", f"data_root={data}", f"out_dir={out}", "preview.count=1",
                     module="factory.preview")
    assert result.returncode == 2, result.stdout + result.stderr
    (line,) = error_lines(result)
    assert f"[factory.preview][ERROR] - {data}/{HOTEL}/reference.png: reference image not found" in line, line
    assert not out.exists()
