"""A remote ``out_dir`` (an fsspec URL): render in a local staging directory, then publish.

A run to ``out_dir=s3://bucket/datasets/hotel-real`` renders, resumes and assembles in a local
staging directory exactly like a local run (``staging_dir``; default
``outputs/staging/<sha256 of the URL>[:16]`` under the launch directory), so its bytes are a local
run's. :func:`publish` then commits it to the URL in an order that never shows a partial dataset as
complete:

1. ``.partial/run.json`` (this run's fingerprint) marks the remote directory as an unfinished dataset;
2. every shard is uploaded to ``<name>.tmp`` and moved to its final name (its size checked);
3. ``manifest.json`` the same way, last;
4. the remote ``.partial/`` and the staging directory are removed.

:func:`prepare_remote` applies :mod:`factory.dataset.outdir`'s rules to the URL before anything is rendered:
a manifest with this run's fingerprint = already complete, another one (or another run's
``.partial/run.json``) = refused naming what differs, foreign files = refused; ``overwrite=true``
first clears a remote socnav-factory dataset (manifest first, shards, then the marker).
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
from pathlib import Path
from typing import Any, Final, Optional

from common import storage
from common.errors import FactoryError
from common.storage import TMP_SUFFIX
from factory.dataset.manifest import MANIFEST_NAME, read_manifest
from factory.dataset.outdir import PARTIAL_DIR, RUN_STATE, OutDirState, compare_previous, crash_point, refuse_leftovers

log = logging.getLogger(__name__)
STAGING_ROOT: Final = Path("outputs") / "staging"  # under the launch directory, when staging_dir is null


def staging_dir(setting: Optional[str], url: str) -> Path:
    """The local directory a remote ``out_dir`` is rendered in: ``staging_dir``, or one per URL."""
    if setting:
        return Path(setting).expanduser().resolve()
    return (STAGING_ROOT / hashlib.sha256(url.encode()).hexdigest()[:16]).resolve()


def _state_url(url: str) -> str:
    return f"{url}/{PARTIAL_DIR}/{RUN_STATE}"


def _recorded(manifest: dict[str, Any]) -> dict[str, Any]:
    return {"config": manifest.get("config"), "code_version": manifest.get("code_version")}


def _is_dataset(url: str, names: set[str]) -> bool:
    if PARTIAL_DIR in names and storage.is_file(_state_url(url)):
        return True
    if MANIFEST_NAME not in names:
        return False
    try:
        read_manifest(url)
    except FactoryError:
        return False
    return True


def clear_remote_dataset(url: str) -> None:
    """Remove what a publish writes (shards, temporaries, manifest, marker) — nothing else.

    Same crash-safe order as :func:`factory.dataset.outdir.clear_dataset_files`: a finished dataset is first
    marked unfinished, then its manifest goes, then the shards, and the marker last.
    """
    names = set(storage.list_names(url))
    if MANIFEST_NAME in names and not storage.is_file(_state_url(url)):
        storage.put_bytes(json.dumps(_recorded(read_manifest(url)), sort_keys=True).encode(), _state_url(url))
    storage.remove(storage.join(url, MANIFEST_NAME))
    for name in sorted(names):
        if name.endswith(".tar") or name.endswith(TMP_SUFFIX):
            storage.remove(storage.join(url, name))
    storage.remove(storage.join(url, PARTIAL_DIR), recursive=True)


def prepare_remote(url: str, fingerprint: dict[str, Any], overwrite: bool) -> OutDirState:
    """Decide from the remote directory alone whether the run is complete, may go on, or is refused.

    Returns:
        COMPLETE (a manifest of this run), RESUME (a publish of this run was interrupted) or FRESH.

    Raises:
        ConfigError: the URL cannot be written.
        FactoryError: it holds another config's dataset or run, or files that are not a dataset.
    """
    storage.ensure_writable(url, "out_dir")
    names = set(storage.list_names(url))
    if overwrite and _is_dataset(url, names):
        log.info("overwrite=true: clearing the dataset at %s", url)
        clear_remote_dataset(url)
        names = set(storage.list_names(url))
    if MANIFEST_NAME in names:
        return compare_previous(url, _recorded(read_manifest(url)), fingerprint, finished=True)
    if PARTIAL_DIR in names and storage.is_file(_state_url(url)):
        previous = json.loads(storage.read_bytes(_state_url(url)))
        return compare_previous(url, previous, fingerprint, finished=False)
    refuse_leftovers(url, sorted(n for n in names if not n.endswith(TMP_SUFFIX) and n != PARTIAL_DIR))
    return OutDirState.FRESH


def finish_complete(url: str, staging: Path) -> None:
    """A complete remote dataset: drop what a run killed after its manifest left (marker, staging)."""
    storage.remove(storage.join(url, PARTIAL_DIR), recursive=True)
    if staging.exists():
        shutil.rmtree(staging)


def publish(staging: Path, url: str, fingerprint: dict[str, Any]) -> None:
    """Upload a finished staged dataset to ``url`` (order in the module docstring), then drop the staging dir.

    Raises:
        FactoryError: an uploaded shard's size differs from the manifest's.
    """
    manifest = read_manifest(staging)
    storage.put_bytes(json.dumps(fingerprint, sort_keys=True).encode(), _state_url(url))
    for name in storage.list_names(url):
        if name.endswith(TMP_SUFFIX):  # left by an interrupted publish
            storage.remove(storage.join(url, name))
    for entry in manifest["shards"]:
        target = str(storage.join(url, entry["name"]))
        storage.put_file(staging / entry["name"], target)
        size, _ = storage.stat(target)
        if size != entry["bytes"]:
            raise FactoryError(f"out_dir {url}: uploaded {entry['name']} has {size} bytes, "
                               f"not {entry['bytes']}; run the same command again to publish it again")
        crash_point("publish")  # test hook (factory.dataset.outdir): a shard is published, the manifest not yet
    storage.put_file(staging / MANIFEST_NAME, str(storage.join(url, MANIFEST_NAME)))
    finish_complete(url, staging)
    log.info("published %d shards and the manifest to %s", len(manifest["shards"]), url)
