"""A remote ``out_dir`` through fsspec (``memory://`` and ``file://``): real runs, real shards, no mocks.

A 3-pedestrian Hotel slice (64x48, 2 samples per shard) is rendered once to a local directory, once
to ``memory://`` and once to ``file://``; the published files must be the local run's bytes, with
nothing left in the staging directory. Then: already complete / refused / overwrite on the remote,
a run killed while publishing and resumed, reading back (reader), ``factory.check`` on a remote
dataset, and bad URLs.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path

import fsspec
import numpy as np
import pytest

from common import storage
from common.errors import ConfigError, FactoryError
from common.paths import REPO_ROOT
from factory.check.dataset import check_dataset
from factory.dataset.manifest import MANIFEST_NAME, read_manifest
from factory.dataset.outdir import KILL_AT_ENV, PARTIAL_DIR
from factory.dataset.reader import iter_trajectories, shard_urls
from factory.run.pipeline import FactoryReport, run_factory
from tests.factory.conftest import TINY_CAMERA, compose_factory
from tests.factory.test_bad_input import error_lines, run_cli

SLICE = [*TINY_CAMERA, "+scene=hotel", "select.max_pedestrians=3", "unit_size=2", "writer.maxcount=2",
         "progress=false"]


def run(out: str | Path, *overrides: str) -> FactoryReport:
    return run_factory(compose_factory([*SLICE, f"out_dir={out}", *overrides]))


def local_files(root: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(root.iterdir())}


def remote_files(url: str) -> dict[str, bytes]:
    """Every file directly under ``url`` (a sub-directory such as ``.partial/`` fails the comparison)."""
    return {name: storage.read_bytes(storage.join(url, name)) if storage.is_file(storage.join(url, name)) else b"<dir>"
            for name in storage.list_names(url)}


def memory_url(name: str) -> str:
    return f"memory://socnav-test-{uuid.uuid4().hex[:12]}/{name}"


def copy_memory(url: str) -> str:
    """A copy of a memory:// dataset under a fresh URL (tests that change it keep the shared one)."""
    target = memory_url("copy")
    for name in storage.list_names(url):
        storage.put_bytes(storage.read_bytes(f"{url}/{name}"), f"{target}/{name}")
    return target


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("local") / "ds"
    assert run(out).state == "written"
    assert len(read_manifest(out)["shards"]) >= 2
    return out


@pytest.fixture(scope="module")
def published(tmp_path_factory: pytest.TempPathFactory, local: Path) -> Iterator[dict[str, str]]:
    """{"memory": url, "file": url, "<kind>_staging": the staging dir used}, both rendered by real runs.

    The memory run uses the default staging dir (under the launch directory, here a tmp dir); the file
    run an explicit ``staging_dir``.
    """
    work = tmp_path_factory.mktemp("remote")
    urls = {"memory": memory_url("hotel"), "file": f"file://{work / 'bucket' / 'hotel'}"}
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(work)
        assert run(urls["memory"]).state == "written"
    urls["memory_staging"] = str(work / "outputs" / "staging")
    urls["file_staging"] = str(work / "staging")
    assert run(urls["file"], f"staging_dir={urls['file_staging']}").state == "written"
    yield urls
    memory = fsspec.filesystem("memory")
    for path in memory.ls("/", detail=False):
        if storage.base_name(path).startswith("socnav-test-"):
            memory.rm(path, recursive=True)


# ---- writing ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["memory", "file"])
def test_remote_run_publishes_the_local_bytes_and_leaves_no_staging(
    published: dict[str, str], local: Path, kind: str
) -> None:
    files = remote_files(published[kind])
    assert files == local_files(local)  # shards and manifest, byte for byte; no .partial, no .tmp
    assert sorted(files)[-1] == MANIFEST_NAME
    staging = Path(published[f"{kind}_staging"])
    assert not staging.exists() or not any(staging.iterdir())


def test_remote_out_dir_complete_refused_and_overwritten(published: dict[str, str], tmp_path: Path) -> None:
    url = copy_memory(published["memory"])
    before = remote_files(url)
    again = run(url, f"staging_dir={tmp_path / 'staging'}")
    assert again.state == "already complete" and again.rendered_frames == 0 and again.out_dir == url
    with pytest.raises(FactoryError, match=rf"out_dir {url} holds a dataset made with a different config.*"
                                           r"camera\.width_px: 64 -> 32"):
        run(url, "camera.width_px=32", f"staging_dir={tmp_path / 'staging'}")
    assert remote_files(url) == before and not (tmp_path / "staging").exists()
    replaced = run(url, "camera.width_px=32", "overwrite=true", f"staging_dir={tmp_path / 'staging'}")
    assert replaced.state == "written"
    assert read_manifest(url)["config"]["camera"]["width_px"] == 32
    assert set(remote_files(url)) == {s["name"] for s in read_manifest(url)["shards"]} | {MANIFEST_NAME}
    assert check_dataset(url).ok and not (tmp_path / "staging").exists()


def test_remote_out_dir_with_foreign_files_is_refused(tmp_path: Path) -> None:
    url = memory_url("notes")
    storage.put_bytes(b"mine", f"{url}/notes.txt")
    with pytest.raises(FactoryError, match=r"is not empty and is not a socnav-factory dataset \(found notes.txt\)"):
        run(url, "overwrite=true", f"staging_dir={tmp_path / 'staging'}")
    assert storage.read_bytes(f"{url}/notes.txt") == b"mine"


def test_run_killed_while_publishing_resumes_to_identical_bytes(local: Path, tmp_path: Path) -> None:
    url, staging = f"file://{tmp_path / 'bucket' / 'ds'}", tmp_path / "staging"
    env = {**os.environ, KILL_AT_ENV: "publish:1"}
    command = [sys.executable, "-m", "factory.run", *SLICE, f"out_dir={url}", f"staging_dir={staging}",
               f"hydra.run.dir={tmp_path / 'hydra'}"]
    killed = subprocess.run(command, cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert killed.returncode < 0, killed.stdout + killed.stderr
    names = storage.list_names(url)
    assert MANIFEST_NAME not in names and PARTIAL_DIR in names  # marked unfinished, nothing looks complete
    assert sum(n.endswith(".tar") for n in names) == 1
    with pytest.raises(FactoryError, match="holds an unfinished run of a different config"):
        run(url, "camera.width_px=32", f"staging_dir={tmp_path / 'other'}")
    resumed = run(url, f"staging_dir={staging}")
    assert resumed.state == "resumed" and resumed.rendered_frames == 0  # the staged dataset was whole
    assert remote_files(url) == local_files(local) and not staging.exists()


# ---- reading ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["memory", "file"])
def test_reader_gives_the_local_trajectories(published: dict[str, str], local: Path, kind: str) -> None:
    url = published[kind]
    assert [u.rsplit("/", 1)[1] for u in shard_urls(url)] == [Path(u).name for u in shard_urls(local)]
    expected = list(iter_trajectories(local, split="train"))
    for where in (url, f"{url}/{MANIFEST_NAME}"):
        got = list(iter_trajectories(where, split="train"))
        assert [t.meta for t in got] == [t.meta for t in expected] and len(got) >= 2
        for a, b in zip(got, expected):
            np.testing.assert_array_equal(a.depth_mm, b.depth_mm)


# ---- checking -----------------------------------------------------------------------------------------


def test_check_passes_on_memory_and_finds_a_corrupted_shard(published: dict[str, str]) -> None:
    url = copy_memory(published["memory"])
    report = check_dataset(url, workers=2)
    assert report.ok and report.samples == 3, report.text()
    shard = read_manifest(url)["shards"][0]["name"]
    data = bytearray(storage.read_bytes(f"{url}/{shard}"))
    data[len(data) // 2] ^= 0xFF  # inside a depth PNG: the sha256 and the PNG CRC break
    storage.put_bytes(bytes(data), f"{url}/{shard}")
    storage.put_bytes(b"", f"{url}/stray.tar.tmp")
    for fast in (False, True):
        found = [(p.shard, p.message) for p in check_dataset(url, fast=fast).problems]
        assert any(s == shard and "sha256 mismatch" in m for s, m in found), found
        assert ("stray.tar.tmp", "leftover temporary file of an interrupted write") in found


def test_check_command_line_reads_a_file_url(published: dict[str, str]) -> None:
    result = subprocess.run([sys.executable, "-m", "factory.check", published["file"], "--workers", "1"],
                            cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.startswith("OK"), result.stdout


# ---- bad URLs -----------------------------------------------------------------------------------------


def test_unknown_protocol_is_one_error_line(tmp_path: Path) -> None:
    result = run_cli(tmp_path, "+scene=hotel", "out_dir=nosuch://bucket/hotel")
    assert result.returncode == 2, result.stdout + result.stderr
    (line,) = error_lines(result)
    assert "config 'out_dir': nosuch://bucket/hotel: unknown storage protocol 'nosuch'" in line, line
    check = subprocess.run([sys.executable, "-m", "factory.check", "nosuch://bucket/hotel"], cwd=REPO_ROOT,
                           capture_output=True, text=True, timeout=60)
    assert check.returncode == 2 and "Traceback" not in check.stderr
    assert check.stderr.strip().count("\n") == 0 and "unknown storage protocol 'nosuch'" in check.stderr


@pytest.mark.skipif(importlib.util.find_spec("s3fs") is not None, reason="s3fs is installed here")
def test_protocol_without_its_package_says_what_to_install(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"config 'out_dir': s3://bucket/hotel: .*pip install s3fs"):
        run("s3://bucket/hotel")
