"""``manifest.json``: the last file a factory run writes, describing every shard.

Layout (JSON object, keys sorted)::

    format: "socnav-factory-dataset", format_version: 1,
    code_version: "<git commit>[-dirty-<diff hash>]" or the package version,
    config: resolved content config (execution-only keys such as workers removed),
    inputs: {relative data path: sha256} of the raw files read,
    shards: [{name, scene, source, split, samples, frames, bytes, sha256}, ...]   (sorted by name)
    totals: {samples, frames, bytes, by_scene: {...}, by_source: {...}, by_split: {...}}
            (each group maps name -> {samples, frames})
    skipped: {reason: count} pedestrians not rendered (e.g. one_observation, too_short)
    warnings: {what: count} kept but worth knowing (e.g. trajectories_leaving_map)
    pedestrians: number of trajectories written

It has no timestamps, so the same config and code give the same manifest bytes.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path
from typing import Any, Final

from common.paths import REPO_ROOT
from common.storage import Location, base_name, is_remote, join, read_bytes

MANIFEST_NAME: Final = "manifest.json"
# What rebuilding a dataset's world from its manifest reads of the recorded factory config (besides ``scene``):
# factory.run.pipeline.build_population's keys, and the camera.
RECORDED_KEYS: Final = ("agents", "seed", "test_fraction", "rate_hz", "camera", "humans", "select")
FORMAT: Final = "socnav-factory-dataset"
FORMAT_VERSION: Final = 1


@lru_cache(maxsize=1)
def code_version() -> str:
    """Git commit of the checkout, plus ``-dirty-<hash of the uncommitted diff>`` if it has changes
    (so two different uncommitted states never look alike), else the package version.

    Only a checkout of this project is asked (``REPO_ROOT/.git``: a directory, or a worktree's
    file): an installed package's ``REPO_ROOT`` is site-packages, which may sit inside some other
    git repository whose commit says nothing about this code.
    """
    if not (REPO_ROOT / ".git").exists():
        return _package_version()
    try:
        git = ["git", "-C", str(REPO_ROOT)]
        commit = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        diff = subprocess.run([*git, "diff", "HEAD", "--binary"], capture_output=True, check=True).stdout
        if not diff:
            return commit
        return f"{commit}-dirty-{hashlib.sha256(diff).hexdigest()[:12]}"
    except (OSError, subprocess.CalledProcessError):
        return _package_version()


def _package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("socnav-factory")
    except PackageNotFoundError:
        return "unknown"


def totals(shards: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Totals over shard entries, overall and grouped by scene, source and split."""
    out: dict[str, Any] = {"samples": 0, "frames": 0, "bytes": 0, "by_scene": {}, "by_source": {}, "by_split": {}}
    for shard in shards:
        out["samples"] += shard["samples"]
        out["frames"] += shard["frames"]
        out["bytes"] += shard["bytes"]
        for group, field in (("by_scene", "scene"), ("by_source", "source"), ("by_split", "split")):
            entry = out[group].setdefault(shard[field], {"samples": 0, "frames": 0})
            entry["samples"] += shard["samples"]
            entry["frames"] += shard["frames"]
    return out


def build_manifest(
    config: dict[str, Any],
    inputs: dict[str, str],
    shards: list[dict[str, Any]],
    skipped: dict[str, int],
    warnings: dict[str, int] | None = None,
) -> dict[str, Any]:
    """Assemble the manifest dict (see module docstring)."""
    shards = sorted(shards, key=lambda s: s["name"])
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "code_version": code_version(),
        "config": config,
        "inputs": dict(sorted(inputs.items())),
        "shards": shards,
        "totals": totals(shards),
        "skipped": dict(sorted(skipped.items())),
        "warnings": dict(sorted((warnings or {}).items())),
        "pedestrians": sum(s["samples"] for s in shards),
    }


def manifest_bytes(manifest: dict[str, Any]) -> bytes:
    """Canonical serialisation (sorted keys, 1-space indent, trailing newline)."""
    return (json.dumps(manifest, sort_keys=True, indent=1, allow_nan=False) + "\n").encode()


def manifest_location(path: Location) -> Location:
    """The manifest file of a dataset given as its directory or its ``manifest.json`` (path or URL)."""
    if is_remote(path):
        return path if base_name(path) == MANIFEST_NAME else join(path, MANIFEST_NAME)
    path = Path(path)
    return path / MANIFEST_NAME if path.is_dir() else path


def read_manifest(path: Location) -> dict[str, Any]:
    """Load a manifest from a dataset directory or a manifest file (local path or fsspec URL).

    Raises:
        FactoryError: missing, not JSON, or not a socnav-factory manifest.
    """
    from common.errors import InputFileError

    path = manifest_location(path)
    try:
        data = read_bytes(path) if is_remote(path) or path.is_file() else None
    except FileNotFoundError:
        data = None
    if data is None:
        raise InputFileError(path, "no manifest.json (not a finished socnav-factory dataset)")
    try:
        manifest = json.loads(data.decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputFileError(path, f"manifest is not valid JSON ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise InputFileError(path, f"not a {FORMAT} manifest")
    return manifest


def recorded_config(manifest: dict[str, Any], where: Location, purpose: str = "read") -> Any:
    """The factory run's recorded config (a DictConfig), its ``scene`` typed by the factory's schema.

    Args:
        manifest: a :func:`read_manifest` result.
        where: its location, for the error.
        purpose: what the caller does with it, for the error ("this code can <purpose>").

    Raises:
        InputFileError: the config lacks one of :data:`RECORDED_KEYS` or ``scene``, or its scene does not
            type (a key this code does not know).
    """
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from common.errors import InputFileError
    from factory.config import SceneConfig

    try:
        recorded = OmegaConf.create(manifest["config"])
        missing = [key for key in RECORDED_KEYS if key not in recorded]
        if missing:
            raise KeyError(f"no config.{missing[0]}")
        recorded.scene = OmegaConf.merge(OmegaConf.structured(SceneConfig), manifest["config"]["scene"])
    except (KeyError, TypeError, OmegaConfBaseException) as exc:
        problem = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputFileError(where, f"config does not describe a dataset this code can {purpose} ({problem}); "
                                    "re-render it with python -m factory.run") from None
    return recorded
