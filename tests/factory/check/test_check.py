"""``factory.check``: a clean dataset passes; each kind of damage is found with its own message.

Datasets are written with the factory's own code (``encode_sample`` + ``ShardFile`` +
``build_manifest``, see ``dataset_fixtures``), then damaged: re-tarred with the manifest hash
refreshed when the *content* check must find the problem, edited in place when the hash must.
"""

from __future__ import annotations

import io
import json
import pickle
import shutil
import subprocess
import sys
import tarfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from common.errors import InputFileError
from common.paths import REPO_ROOT
from factory.check import sample as sample_rules
from factory.check.dataset import EXIT_OK, EXIT_PROBLEMS, EXIT_USAGE, check_dataset, check_shard
from factory.check.report import CheckReport
from factory.dataset.manifest import MANIFEST_NAME, read_manifest
from factory.dataset.samples import SCALAR_FIELDS, depth_text, encode_depth_png
from tests.factory.dataset_fixtures import (
    TINY_CAMERA,
    build_dataset,
    edit_manifest,
    member_offset,
    read_members,
    replace_member,
    rewrite_shard,
)

SHARD = "hotel-real-train-000000.tar"  # 3 samples: hotel_real_000000 .. 000002
KEY = "hotel_real_000001"
DEPTH = f"{KEY}.depth.png16"
META = f"{KEY}.meta.json"


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A clean 4-shard, 9-trajectory dataset (32x24 px), built once per module."""
    return build_dataset(tmp_path_factory.mktemp("pristine") / "dataset")


@pytest.fixture
def dataset(pristine: Path, tmp_path: Path) -> Path:
    """A private copy of the clean dataset, free to damage."""
    return Path(shutil.copytree(pristine, tmp_path / "dataset"))


def problems(report: CheckReport) -> list[tuple[str | None, str | None, str]]:
    return [(p.shard, p.key, p.message) for p in report.problems]


def assert_found(report: CheckReport, shard: str | None, key: str | None, fragment: str) -> None:
    hits = [p for p in report.problems if p.shard == shard and p.key == key and fragment in p.message]
    assert hits, f"no problem {fragment!r} at {shard} [{key}]; got:\n{report.text()}"


def edit_meta(dataset: Path, edit: Callable[[dict[str, Any]], None]) -> None:
    """Rewrite sample KEY's meta.json through ``edit(meta)`` (NaN allowed, as a buggy writer would)."""

    def apply(data: bytes) -> bytes:
        meta = json.loads(data)
        edit(meta)
        return json.dumps(meta, allow_nan=True).encode()

    replace_member(dataset, SHARD, META, apply)


# ---- clean ----------------------------------------------------------------------------------------


def test_every_scalar_of_sample_meta_has_a_rule() -> None:
    """The checker's rules cover SampleMeta's fields (goal_m, a pair, has its own check)."""
    assert set(sample_rules._SCALARS) == set(SCALAR_FIELDS) - {"goal_m"}


def test_clean_dataset_has_no_problems(dataset: Path) -> None:
    full = check_dataset(dataset)
    assert problems(full) == [] and full.ok
    totals = read_manifest(dataset)["totals"]
    assert (full.shards, full.samples) == (4, 9)
    assert full.frames == totals["frames"] >= 9 * 4  # every trajectory has 4-9 frames
    fast = check_dataset(dataset / MANIFEST_NAME, fast=True)
    assert problems(fast) == [] and fast.bytes == totals["bytes"]


def test_threaded_check_reports_the_same_problems_in_the_same_order(dataset: Path) -> None:
    edit_meta(dataset, lambda m: m["x_m"].__setitem__(1, float("nan")))
    rewrite_shard(dataset, SHARD, lambda ms: ms + [("../evil", b"x"), (f"{KEY}.pyd", b"x")])
    inline = check_dataset(dataset, workers=1)
    assert len(inline.problems) >= 3
    assert problems(check_dataset(dataset, workers=2)) == problems(inline)


# ---- file level (also --fast) ---------------------------------------------------------------------


@pytest.mark.parametrize("fast", [False, True])
def test_missing_shard(dataset: Path, fast: bool) -> None:
    (dataset / SHARD).unlink()
    report = check_dataset(dataset, fast=fast)
    assert problems(report) == [(SHARD, None, "missing: listed in the manifest but not in the dataset directory")]


@pytest.mark.parametrize("fast", [False, True])
def test_unlisted_shard_and_leftover_temporary(dataset: Path, fast: bool) -> None:
    shutil.copy(dataset / SHARD, dataset / "hotel-real-train-000009.tar")
    (dataset / "hotel-real-test-000001.tar.tmp").write_bytes(b"partial")
    report = check_dataset(dataset, fast=fast)
    assert_found(report, "hotel-real-train-000009.tar", None, "unlisted shard")
    assert_found(report, "hotel-real-test-000001.tar.tmp", None, "leftover temporary file")
    assert len(report.problems) == 2


@pytest.mark.parametrize("fast", [False, True])
def test_manifest_hash_edited(dataset: Path, fast: bool) -> None:
    edit_manifest(dataset, lambda m: m["shards"][0].update(sha256="0" * 64))
    [problem] = check_dataset(dataset, fast=fast).problems
    assert (problem.shard, problem.key) == (read_manifest(dataset)["shards"][0]["name"], None)
    assert problem.message.startswith("sha256 mismatch: the file's is ")
    assert problem.message.endswith(f"the manifest says '{'0' * 64}'")


def test_manifest_totals_and_names_checked(dataset: Path) -> None:
    def damage(manifest: dict[str, Any]) -> None:
        manifest["totals"]["by_split"]["train"]["frames"] += 1
        next(e for e in manifest["shards"] if e["name"] == "hotel-real-train-000001.tar")["split"] = "test"

    edit_manifest(dataset, damage)
    report = check_dataset(dataset, fast=True)
    assert_found(report, MANIFEST_NAME, None, "totals.by_split.train.frames is")
    assert_found(report, "hotel-real-train-000001.tar", None, "shard entry split 'test' disagrees with the shard name")


def test_manifest_listing_a_path_outside_the_dataset_is_not_opened(dataset: Path) -> None:
    outside = dataset.parent / "outside.tar"
    shutil.copy(dataset / SHARD, outside)
    edit_manifest(dataset, lambda m: m["shards"][0].update(name="../outside.tar"))
    report = check_dataset(dataset)
    assert_found(report, MANIFEST_NAME, "shards[0]", "shard name is not <scene>")
    assert report.shards == 3  # the entry was not followed


# ---- tar structure --------------------------------------------------------------------------------


@pytest.mark.parametrize("where", ["inside a member", "at a member boundary"])
def test_truncated_shard(dataset: Path, where: str) -> None:
    offset, size = member_offset(dataset / SHARD, DEPTH)
    cut = offset + size // 2 if where == "inside a member" else offset - 512  # drop DEPTH's header onwards
    with open(dataset / SHARD, "r+b") as handle:
        handle.truncate(cut)
    report = check_dataset(dataset)
    expected = f"truncated: member {DEPTH!r} needs" if where == "inside a member" else "without its end-of-archive"
    assert_found(report, SHARD, None, expected)
    assert_found(report, SHARD, None, f"size is {cut} bytes")
    assert_found(report, SHARD, None, "sha256 mismatch")
    assert_found(report, SHARD, None, "manifest says 3 samples, the shard holds 1")
    fast = check_dataset(dataset, fast=True)
    assert {p.message.split(" ")[0] for p in fast.problems} == {"size", "sha256"}


def test_flipped_png_byte_with_manifest_refreshed_is_found_by_content(dataset: Path) -> None:
    def flip(data: bytes) -> bytes:
        return data[: len(data) // 2] + bytes([data[len(data) // 2] ^ 0x10]) + data[len(data) // 2 + 1 :]

    replace_member(dataset, SHARD, DEPTH, flip)
    assert check_dataset(dataset, fast=True).ok  # hashes agree: only decoding can tell
    report = check_dataset(dataset)
    assert len(report.problems) == 1
    assert_found(report, SHARD, KEY, "depth.png16 chunk IDAT at byte")
    assert "fails its CRC check" in report.problems[0].message


def test_flipped_png_byte_in_place_is_a_hash_mismatch(dataset: Path) -> None:
    offset, size = member_offset(dataset / SHARD, DEPTH)
    with open(dataset / SHARD, "r+b") as handle:
        handle.seek(offset + size // 2)
        byte = handle.read(1)
        handle.seek(offset + size // 2)
        handle.write(bytes([byte[0] ^ 0x10]))
    assert [p.message[:15] for p in check_dataset(dataset, fast=True).problems] == ["sha256 mismatch"]
    report = check_dataset(dataset)
    assert_found(report, SHARD, None, "sha256 mismatch")
    assert_found(report, SHARD, KEY, "fails its CRC check")


def test_deleted_member(dataset: Path) -> None:
    rewrite_shard(dataset, SHARD, lambda ms: [m for m in ms if m[0] != META])
    report = check_dataset(dataset)
    assert_found(report, SHARD, KEY, f"missing member {META}")
    assert_found(report, SHARD, None, "frames, the shard holds")  # its frames can no longer be counted


def test_extra_member(dataset: Path) -> None:
    rewrite_shard(dataset, SHARD, lambda ms: ms[:4] + [(f"{KEY}.notes.txt", b"hello")] + ms[4:])
    report = check_dataset(dataset)
    assert problems(report) == [(SHARD, KEY, f"forbidden member '{KEY}.notes.txt': extension 'notes.txt' is not "
                                 "one of depth.png16, depth.png, meta.json (never read or decoded)")]


def test_duplicate_key_within_and_across_shards(dataset: Path) -> None:
    members = read_members(dataset / SHARD)
    rewrite_shard(dataset, SHARD, lambda ms: ms + ms[2:4])  # KEY again, at the end
    later = "hotel-synthetic-train-000000.tar"  # checked after SHARD (manifest order)
    rewrite_shard(dataset, later, lambda ms: ms + members[:2])  # hotel_real_000000 again
    report = check_dataset(dataset)
    assert_found(report, SHARD, KEY, "duplicate key: a second sample with this key in the shard")
    assert_found(report, later, "hotel_real_000000", f"duplicate key: also in shard {SHARD}")


def test_members_of_a_sample_not_consecutive(dataset: Path) -> None:
    rewrite_shard(dataset, SHARD, lambda ms: [ms[2], ms[0], ms[1], ms[3], *ms[4:]])
    report = check_dataset(dataset)
    assert_found(report, SHARD, KEY, "members of this sample are not consecutive")


def test_unsafe_member_name(dataset: Path) -> None:
    rewrite_shard(dataset, SHARD, lambda ms: ms + [("../evil", b"#!/bin/sh\n"), ("/etc/evil.meta.json", b"{}")])
    report = check_dataset(dataset)
    assert problems(report) == [
        (SHARD, "../evil", "unsafe member name (contains '..'); not read"),
        (SHARD, "/etc/evil.meta.json", "unsafe member name (absolute path); not read"),
    ]


def test_only_regular_files(dataset: Path) -> None:
    with tarfile.open(dataset / SHARD, "a") as tar:
        link = tarfile.TarInfo(f"{KEY}.link.png")
        link.type, link.linkname = tarfile.SYMTYPE, "/etc/passwd"
        tar.addfile(link, io.BytesIO(b""))
    report = check_dataset(dataset)
    assert_found(report, SHARD, f"{KEY}.link.png", "member is a symlink; only regular files are allowed")


def test_data_hidden_after_the_end_of_archive(dataset: Path) -> None:
    with open(dataset / SHARD, "ab") as handle:
        handle.write(b"payload after the end marker")
    report = check_dataset(dataset)
    assert_found(report, SHARD, None, "non-zero bytes after the end-of-archive marker")


class _CreatesFile:
    """Unpickling this creates ``path``: proof that a payload was (or was not) loaded."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self) -> tuple[Any, ...]:
        return (open, (self.path, "w"))


@pytest.mark.parametrize("ext", ["pyd", "pickle", "pth"])
def test_pickle_members_are_rejected_and_never_loaded(dataset: Path, tmp_path: Path, ext: str) -> None:
    marker = tmp_path / f"unpickled-{ext}"
    payload = pickle.dumps(_CreatesFile(marker))
    rewrite_shard(dataset, SHARD, lambda ms: ms[:4] + [(f"{KEY}.{ext}", payload)] + ms[4:])
    report = check_dataset(dataset, workers=2)
    assert problems(report) == [(SHARD, KEY, f"forbidden member '{KEY}.{ext}': extension '{ext}' is not one of "
                                 "depth.png16, depth.png, meta.json (never read or decoded)")]
    assert not marker.exists()
    pickle.loads(payload)  # the payload is live: loading it would have left the marker
    assert marker.exists()


# ---- sample content -------------------------------------------------------------------------------


def _repeat_frame(meta: dict[str, Any], i: int) -> None:
    meta["frame"][i], meta["t_s"][i] = meta["frame"][i - 1], meta["t_s"][i - 1]


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (lambda m: m["x_m"].__setitem__(2, float("nan")), "meta.json x_m[2] is nan (not a finite number; 1 such)"),
        (lambda m: m["vy_mps"].__setitem__(0, float("inf")), "meta.json vy_mps[0] is inf (not a finite number"),
        (lambda m: m.update(max_range_m=float("nan")), "meta.json max_range_m = nan: must be a finite number"),
        (lambda m: m["heading_rad"].pop(), "meta.json heading_rad must be a list of n_frames ="),
        (lambda m: _repeat_frame(m, 1), "meta.json frame[1] = "),
        (lambda m: m["t_s"].__setitem__(1, m["t_s"][1] + 0.01), "meta.json t_s[1] = "),
        (lambda m: m.update(split="test"), "meta.json split = 'test' but the shard is 'train'"),
        (lambda m: m.update(outcome="goal"), "meta.json outcome 'goal' is not valid for a real trajectory"),
        (lambda m: m.update(ped_id=True), "meta.json ped_id = True: must be an integer"),
        (lambda m: m.update(extra=1), "meta.json has undocumented field(s) extra"),
        (lambda m: m.pop("group_id"), "meta.json lacks field(s) group_id"),
        (lambda m: m["min_depth_m"].__setitem__(0, m["min_depth_m"][0] + 0.01), "min_depth_m disagrees with depth.png16"),
        (lambda m: m.update(ped_id=7), "key does not match its meta.json (expected 'hotel_real_000007')"),
        (lambda m: m.update(target_vx_mps=m["vx_mps"]), "meta.json has target_vx_mps without target_vy_mps"),
        (lambda m: m.update(target_vx_mps=m["vx_mps"][:-1], target_vy_mps=m["vy_mps"]),
         "meta.json target_vx_mps must be a list of n_frames ="),
        (lambda m: m.update(target_vx_mps=[20.0] * len(m["vx_mps"]), target_vy_mps=m["vy_mps"]),
         "meta.json labelled speed at frame index 0 is 20 m/s"),
    ],
    ids=["nan", "infinity", "nan-scalar", "short-list", "repeated-frame", "time", "split", "outcome", "bool",
         "extra-field", "missing-field", "min-depth", "key", "half-label", "short-label", "fast-label"],
)
def test_bad_meta_field(dataset: Path, edit: Callable[[dict[str, Any]], None], expected: str) -> None:
    edit_meta(dataset, edit)
    report = check_dataset(dataset)
    assert_found(report, SHARD, KEY, expected)
    assert len(report.problems) == 1, report.text()


def test_a_pair_of_labels_is_valid(dataset: Path) -> None:
    edit_meta(dataset, lambda m: m.update(target_vx_mps=m["vy_mps"], target_vy_mps=m["vx_mps"]))
    report = check_dataset(dataset)
    assert report.ok, report.text()


def _teleport(meta: dict[str, Any], i: int, dx_m: float) -> None:
    """Move the walker by ``dx_m`` from frame ``i`` on, velocities following the positions (the
    factory's np.gradient): consistent, but no pedestrian moves like that."""
    meta["x_m"] = [x + (dx_m if k >= i else 0.0) for k, x in enumerate(meta["x_m"])]
    meta["vx_mps"] = np.gradient(np.asarray(meta["x_m"]), 1.0 / meta["rate_hz"]).tolist()


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (lambda m: m["vx_mps"].__setitem__(2, -2.5e9), ["meta.json vx_mps[2] = -2.5e+09 m/s but the positions give",
                                                       "meta.json speed at frame index 2 is 2.5e+09 m/s"]),
        (lambda m: m["vy_mps"].__setitem__(0, m["vy_mps"][0] + 0.01), ["meta.json vy_mps[0] = "]),
        (lambda m: _teleport(m, 2, 1e9), ["meta.json speed at frame index 1 is 5e+09 m/s, faster than a pedestrian"]),
    ],
    ids=["velocity-1e9", "velocity-off", "teleport"],
)
def test_motion_must_follow_the_positions_at_a_pedestrian_speed(dataset: Path, edit, expected: list[str]) -> None:
    edit_meta(dataset, edit)
    report = check_dataset(dataset)
    for fragment in expected:
        assert_found(report, SHARD, KEY, fragment)
    assert len(report.problems) == len(expected), report.text()


def _encode(image: np.ndarray, n_frames: int = 1) -> bytes:
    """A depth member holding ``image``: 16-bit images as the writer encodes them (with their socnav-depth
    chunk), others as plain PNGs."""
    if image.dtype != np.uint16:
        return cv2.imencode(".png", image)[1].tobytes()
    return encode_depth_png(image.reshape(n_frames, -1, image.shape[1]), TINY_CAMERA.max_range_m, 3)


def test_wrong_image_shape(dataset: Path) -> None:
    shape = (TINY_CAMERA.height_px * 3, TINY_CAMERA.width_px)  # 3 frames, meta says more
    replace_member(dataset, SHARD, DEPTH, lambda _: _encode(np.full(shape, 3000, np.uint16)))
    report = check_dataset(dataset)
    n_frames = json.loads(dict(read_members(dataset / SHARD))[META])["n_frames"]
    assert_found(report, SHARD, KEY, f"depth.png16 has shape {shape}, expected {(24 * n_frames, 32)}")


def test_wrong_image_type_and_range(dataset: Path) -> None:
    def as_8bit(data: bytes) -> bytes:
        return _encode((cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) // 256).astype(np.uint8))

    def beyond_range(data: bytes) -> bytes:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        image[0, :2] = 7001
        return _encode(image, depth_text(data)["n_frames"])

    replace_member(dataset, SHARD, DEPTH, as_8bit)
    assert_found(check_dataset(dataset), SHARD, KEY, "depth.png16 is 8-bit colour type 0, expected 16-bit greyscale")
    replace_member(dataset, SHARD, "hotel_real_000002.depth.png16", beyond_range)
    report = check_dataset(dataset)
    assert_found(report, SHARD, "hotel_real_000002", "depth.png16 has 2 pixels beyond max_range_m = 7.0 m "
                 "(largest 7001 mm, p = 1.0001 > 1)")


def test_broken_json(dataset: Path) -> None:
    replace_member(dataset, SHARD, META, lambda data: data[:-10])
    report = check_dataset(dataset)
    assert_found(report, SHARD, KEY, "meta.json is not valid UTF-8 JSON")


# ---- entry point ----------------------------------------------------------------------------------


def test_usage_errors(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="no such file"):
        check_dataset(tmp_path / "nowhere")
    with pytest.raises(InputFileError, match="not a finished socnav-factory dataset"):
        check_dataset(tmp_path)
    (tmp_path / MANIFEST_NAME).write_text('{"format": "something-else"}')
    with pytest.raises(InputFileError, match="not a socnav-factory-dataset manifest"):
        check_dataset(tmp_path)


def test_cli_exit_codes(dataset: Path, tmp_path: Path) -> None:
    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "factory.check", *args], cwd=REPO_ROOT, capture_output=True,
                              text=True, timeout=120)

    clean = run(str(dataset))
    assert clean.returncode == EXIT_OK and clean.stdout.startswith("OK: "), clean.stderr
    (dataset / SHARD).unlink()
    shutil.copy(dataset / "hotel-real-test-000000.tar", dataset / "hotel-real-test-000007.tar")
    damaged = run(str(dataset / MANIFEST_NAME), "--fast")
    assert damaged.returncode == EXIT_PROBLEMS
    assert damaged.stdout.startswith("FAILED with 2 problem(s): ")
    assert sorted(damaged.stdout.splitlines()[1:]) == [
        "  hotel-real-test-000007.tar: unlisted shard: a .tar file that the manifest does not list",
        f"  {SHARD}: missing: listed in the manifest but not in the dataset directory",
    ]
    missing = run(str(tmp_path / "nowhere"))
    assert missing.returncode == EXIT_USAGE and "no such file or directory" in missing.stderr


# ---- one shard --------------------------------------------------------------------------------------


def test_one_listed_shard_is_checked_against_its_manifest_entry(dataset: Path) -> None:
    report = check_shard(dataset / SHARD)
    assert report.ok and (report.shards, report.samples) == (1, 3) and report.note == "", report.text()
    edit_meta(dataset, lambda m: m.__setitem__("split", "test"))  # the manifest entry is refreshed
    edit_manifest(dataset, lambda m: next(e for e in m["shards"] if e["name"] == SHARD).update(samples=4))
    damaged = check_shard(dataset / SHARD)
    assert_found(damaged, SHARD, KEY, "meta.json split = 'test' but the shard is 'train'")
    assert_found(damaged, SHARD, None, "manifest says 4 samples, the shard holds 3")
    assert check_shard(dataset / "hotel-real-test-000000.tar").ok, "one damaged shard is not another's problem"


def test_one_shard_without_a_manifest_is_checked_on_its_own(dataset: Path, tmp_path: Path) -> None:
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(dataset / SHARD, alone / "hotel-real-test-000004.tar")  # named as a test shard
    report = check_shard(alone / "hotel-real-test-000004.tar")
    assert report.note == "no manifest beside it lists it: its size, sha256 and counts are not checked"
    assert report.note in report.summary()
    assert len(report.problems) == 3 and all("but the shard is 'test'" in p.message for p in report.problems)
    shutil.copy(dataset / SHARD, alone / "x.tar")
    assert check_shard(alone / "x.tar").ok


def test_cli_takes_one_shard_and_says_what_it_expects(dataset: Path, tmp_path: Path) -> None:
    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "factory.check", *args], cwd=REPO_ROOT, capture_output=True,
                              text=True, timeout=120)

    shard = run(str(dataset / SHARD))
    assert shard.returncode == EXIT_OK and shard.stdout.startswith(f"OK: {dataset / SHARD} — full check of 1 shards")
    (tmp_path / "notes.txt").write_text("not a dataset\n")
    other = run(str(tmp_path / "notes.txt"))
    assert other.returncode == EXIT_USAGE
    assert other.stderr == (f"error: {tmp_path / 'notes.txt'}: a dataset directory, its manifest.json or one of its "
                            ".tar shards is expected\n")


# ---- sample schemas -------------------------------------------------------------------------------


def test_the_depth_chunk_must_agree_with_the_meta(dataset: Path) -> None:
    def plain_png(data: bytes) -> bytes:  # the same image without its socnav-depth chunk
        return cv2.imencode(".png", cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED))[1].tobytes()

    def other_range(data: bytes) -> bytes:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        n = depth_text(data)["n_frames"]
        return encode_depth_png(image.reshape(n, -1, image.shape[1]), 8.0, 3)

    replace_member(dataset, SHARD, DEPTH, other_range)
    assert_found(check_dataset(dataset), SHARD, KEY, "depth.png16 chunk socnav-depth says {'max_range_m': 8.0")
    replace_member(dataset, SHARD, DEPTH, plain_png)
    assert_found(check_dataset(dataset), SHARD, KEY, "depth.png16 has no socnav-depth chunk (its frame count and "
                 "range)")


def test_a_depth_member_of_the_other_schema_is_found(dataset: Path) -> None:
    rewrite_shard(dataset, SHARD, lambda ms: [(n.replace(".depth.png16", ".depth.png") if n == DEPTH else n, d)
                                              for n, d in ms])
    report = check_dataset(dataset)
    assert_found(report, SHARD, KEY, f"missing member {DEPTH}")
    assert_found(report, SHARD, KEY, f"member {KEY}.depth.png does not belong to a schema-2 sample (its depth is "
                 "depth.png16)")
