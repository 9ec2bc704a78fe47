"""Crash safety and resume: real ``python -m factory.run`` processes SIGKILLed at chosen points.

Each kill point is hit exactly through the ``$SOCNAV_FACTORY_KILL_AT`` test hook
(:func:`factory.dataset.outdir.crash_point`), one more from outside while workers are rendering. After a
kill nothing may look complete that is not; re-running the same command must give a dataset whose
every file is byte-identical to an uninterrupted run's, and that ``factory.check`` finds clean.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import pytest

from common.errors import FactoryError
from common.paths import REPO_ROOT
from factory.check.dataset import check_dataset
from factory.dataset.manifest import MANIFEST_NAME, read_manifest
from factory.dataset.outdir import KILL_AT_ENV, PARTIAL_DIR, RUN_STATE, OutDirState, prepare_out_dir
from factory.dataset.shards import TMP_SUFFIX
from factory.dataset.tar_reader import TarStream, iter_tar_members
from factory.run.pipeline import FactoryReport, run_factory
from tests.factory.conftest import compose_factory

# 6 Hotel pedestrians in 3 units of 2; at most 2 samples per shard, so assembly writes several shards.
SLICE = ["+scene=hotel", "select.max_pedestrians=6", "unit_size=2", "writer.maxcount=2",
         "camera.width_px=48", "camera.height_px=32", "progress=false"]
CLI_TIMEOUT_S = 120


def run_cli(out_dir: Path, *overrides: str, kill_at: str | None = None, args: Sequence[str] = SLICE
            ) -> subprocess.CompletedProcess:
    """``python -m factory.run <args> out_dir=... <overrides>`` in the repo, Hydra's logs kept out of it."""
    env = {k: v for k, v in os.environ.items() if k != KILL_AT_ENV}
    if kill_at:
        env[KILL_AT_ENV] = kill_at
    command = [sys.executable, "-m", "factory.run", *args, f"out_dir={out_dir}", *overrides,
               f"hydra.run.dir={out_dir.parent / 'hydra'}"]
    return subprocess.run(command, cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=CLI_TIMEOUT_S)


def digests(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root`` (hidden ones included), by relative path."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def tar_problems(path: Path) -> list[str]:
    """Structural problems of a tar file (truncation, bad header, no end marker), via the checker's reader."""
    found: list[str] = []
    with open(path, "rb") as handle:
        members = sum(1 for _ in iter_tar_members(TarStream(handle, path.stat().st_size, lambda n: None), found.append))
    return found + ([] if members else ["no members"])


def assert_nothing_looks_complete(out_dir: Path) -> None:
    """After a kill: no manifest; every ``.tar`` is a whole tar; anything else unfinished ends in ``.tmp``."""
    assert not (out_dir / MANIFEST_NAME).exists()
    for path in sorted(out_dir.rglob("*")):
        rel = path.relative_to(out_dir)
        if path.is_dir():
            assert str(rel) == PARTIAL_DIR, rel
        elif path.name.endswith(TMP_SUFFIX):
            continue
        elif path.suffix == ".tar":
            assert tar_problems(path) == [], rel
        elif rel.parent == Path(PARTIAL_DIR):
            assert path.name == RUN_STATE or re.fullmatch(r"unit-\d{5}\.json", path.name), rel
            json.loads(path.read_text())  # records are committed whole
            if path.name != RUN_STATE:
                assert path.with_suffix(".tar").is_file(), f"{rel} has no unit tar"
        else:
            raise AssertionError(f"unexpected file after a kill: {rel}")


def resume(out_dir: Path, *overrides: str, args: Sequence[str] = SLICE) -> FactoryReport:
    """The same command again, in this process (what it writes does not depend on that)."""
    return run_factory(compose_factory([*args, f"out_dir={out_dir}", *overrides]))


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted run of SLICE, by the command line."""
    out = tmp_path_factory.mktemp("reference") / "ds"
    result = run_cli(out)
    assert result.returncode == 0, result.stdout + result.stderr
    manifest = read_manifest(out)
    assert len(manifest["shards"]) >= 3 and manifest["totals"]["samples"] == 6
    return out


# ---- killed at a chosen point, then resumed --------------------------------------------------------


@pytest.mark.parametrize(
    ("kill_at", "units_done", "final_shards", "shard_tmps"),
    [("unit:1", 1, 0, 0), ("unit:2", 2, 0, 0), ("shard_tmp:2", 3, 1, 1), ("shard:1", 3, 1, 0),
     ("manifest:1", 3, None, 0)],
    ids=["after-first-unit", "after-second-unit", "before-shard-rename", "after-shard-rename", "before-manifest"],
)
def test_killed_run_resumes_to_identical_bytes(
    reference: Path, tmp_path: Path, kill_at: str, units_done: int, final_shards: int | None, shard_tmps: int
) -> None:
    out = tmp_path / "ds"
    killed = run_cli(out, kill_at=kill_at)
    assert killed.returncode == -signal.SIGKILL, killed.stdout + killed.stderr
    assert_nothing_looks_complete(out)
    assert len(list(out.glob(f"{PARTIAL_DIR}/unit-*.json"))) == units_done
    all_shards = len(read_manifest(reference)["shards"])
    assert len(list(out.glob("*.tar"))) == (all_shards if final_shards is None else final_shards)
    assert len(list(out.glob("*.tar" + TMP_SUFFIX))) == shard_tmps
    resumed = resume(out)
    assert resumed.state == "resumed" and resumed.resumed_units == units_done
    assert digests(out) == digests(reference)
    report = check_dataset(out)
    assert report.ok, report.text()


def test_killed_after_manifest_is_complete_and_rerun_cleans_up(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    killed = run_cli(out, kill_at="cleanup:1")
    assert killed.returncode == -signal.SIGKILL
    assert (out / PARTIAL_DIR).is_dir()  # the manifest is written, the partial state not yet removed
    assert {n: d for n, d in digests(out).items() if not n.startswith(PARTIAL_DIR)} == digests(reference)
    assert [str(p.shard) for p in check_dataset(out, fast=True).problems] == [PARTIAL_DIR]
    assert resume(out).state == "already complete"
    assert digests(out) == digests(reference)


def _children(pid: int) -> list[int]:
    found = []
    for stat_path in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat_path.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:  # fields after the command: state, ppid, ...
            found.append(int(stat_path.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


NEEDS_PROC = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to follow processes")


@NEEDS_PROC
def test_a_worker_dies_with_its_killed_parent() -> None:
    child = ("import os, sys, time; from factory.run.executors import die_with_parent; "
             "die_with_parent(int(sys.argv[1])); print(os.getpid(), flush=True); time.sleep(60)")
    parent = ("import os, subprocess, sys, time; "
              f"c = subprocess.Popen([sys.executable, '-c', {child!r}, str(os.getpid())], stdout=subprocess.PIPE); "
              "print(c.stdout.readline().decode().strip(), flush=True); time.sleep(60)")
    process = subprocess.Popen([sys.executable, "-c", parent], cwd=REPO_ROOT, stdout=subprocess.PIPE, text=True)
    try:
        worker = int(process.stdout.readline())
        assert _alive(worker)
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
    finally:
        process.kill()
    deadline = time.monotonic() + 5
    while _alive(worker) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(worker), "the worker outlived its SIGKILLed parent"


@pytest.mark.slow
@NEEDS_PROC
def test_kill_from_outside_while_workers_render(tmp_path: Path) -> None:
    args = [*SLICE, "select.max_pedestrians=16"]  # 8 units: the kill lands while units remain
    reference = tmp_path / "reference"
    resume(reference, args=args)
    out = tmp_path / "ds"
    env = {k: v for k, v in os.environ.items() if k != KILL_AT_ENV}
    command = [sys.executable, "-m", "factory.run", *args, "workers=2", f"out_dir={out}",
               f"hydra.run.dir={tmp_path / 'hydra'}"]
    process = subprocess.Popen(command, cwd=REPO_ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + CLI_TIMEOUT_S
        while not list(out.glob(f"{PARTIAL_DIR}/unit-*.json")):
            assert process.poll() is None and time.monotonic() < deadline, "the run ended before any unit"
            time.sleep(0.01)
        workers = _children(process.pid)
        process.send_signal(signal.SIGKILL)
        assert process.wait(timeout=10) == -signal.SIGKILL
    finally:
        process.kill()
    assert len(workers) >= 2  # the pool's workers (and multiprocessing's resource tracker)
    deadline = time.monotonic() + 15
    while any(map(_alive, workers)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(map(_alive, workers)), "worker processes outlived the killed run"
    assert_nothing_looks_complete(out)
    assert len(list(out.glob(f"{PARTIAL_DIR}/unit-*.json"))) < 8, "the kill came too late to test a resume"
    resumed = resume(out, args=args)  # workers=1 this time: the bytes do not depend on it
    assert resumed.state == "resumed" and resumed.resumed_units >= 1
    assert digests(out) == digests(reference)
    assert check_dataset(out).ok


# ---- resume semantics -------------------------------------------------------------------------------


@pytest.fixture
def unfinished(tmp_path: Path) -> Path:
    """SLICE killed after its first unit: an unfinished run in out_dir."""
    out = tmp_path / "unfinished"
    assert run_cli(out, kill_at="unit:1").returncode == -signal.SIGKILL
    return out


def test_other_config_on_unfinished_run_is_refused_and_leaves_it_untouched(unfinished: Path) -> None:
    before = digests(unfinished)
    with pytest.raises(FactoryError, match=r"unfinished run of a different config.*camera\.width_px: 48 -> 40"):
        resume(unfinished, "camera.width_px=40")
    assert digests(unfinished) == before


def test_other_config_on_finished_dataset_is_refused(reference: Path, tmp_path: Path) -> None:
    out = Path(shutil.copytree(reference, tmp_path / "ds"))
    with pytest.raises(FactoryError, match=r"dataset made with a different config.*writer\.maxcount: 2 -> 3"):
        resume(out, "writer.maxcount=3")
    assert digests(out) == digests(reference)


def test_overwrite_replaces_an_unfinished_run(unfinished: Path) -> None:
    report = resume(unfinished, "camera.width_px=40", "overwrite=true")
    assert report.state == "written" and report.resumed_units == 0
    manifest = read_manifest(unfinished)
    assert manifest["config"]["camera"]["width_px"] == 40
    listed = [MANIFEST_NAME, *(s["name"] for s in manifest["shards"])]
    assert sorted(p.name for p in unfinished.iterdir()) == sorted(listed)  # nothing of the old run is left
    assert check_dataset(unfinished).ok


def test_overwrite_killed_midway_leaves_a_recognisable_unfinished_dataset(reference: Path, tmp_path: Path) -> None:
    out = Path(shutil.copytree(reference, tmp_path / "ds"))
    killed = run_cli(out, "camera.width_px=40", "overwrite=true", kill_at="overwrite:1")
    assert killed.returncode == -signal.SIGKILL
    assert_nothing_looks_complete(out)  # the old manifest went first
    with pytest.raises(FactoryError, match=r"unfinished run of a different config.*camera\.width_px: 48 -> 40"):
        resume(out, "camera.width_px=40")
    report = resume(out, "camera.width_px=40", "overwrite=true")
    assert report.state == "written" and read_manifest(out)["config"]["camera"]["width_px"] == 40
    assert check_dataset(out).ok


@pytest.mark.parametrize("overwrite", [False, True])
def test_non_dataset_directory_is_refused_and_kept(tmp_path: Path, overwrite: bool) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("not a dataset")
    (out / "backup.tar").write_bytes(b"someone's archive")
    refused = r"is not empty and is not a socnav-factory dataset \(found backup\.tar, notes\.txt\)"
    with pytest.raises(FactoryError, match=refused):
        prepare_out_dir(out, {"config": {}, "code_version": "x"}, overwrite=overwrite)
    assert sorted(p.name for p in out.iterdir()) == ["backup.tar", "notes.txt"]


def test_directory_of_a_run_killed_before_recording_its_config_starts_afresh(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    (out / PARTIAL_DIR).mkdir(parents=True)
    (out / PARTIAL_DIR / (RUN_STATE + TMP_SUFFIX)).write_bytes(b'{"conf')  # killed inside write_atomic
    fingerprint = {"config": {"a": 1}, "code_version": "x"}
    assert prepare_out_dir(out, fingerprint, overwrite=False) is OutDirState.FRESH
    assert prepare_out_dir(out, fingerprint, overwrite=False) is OutDirState.RESUME
