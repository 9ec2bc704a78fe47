"""Dataset-level checks: the manifest on its own, and the dataset directory against it.

:func:`manifest_entries` checks the manifest's shard entries (fields, names, per-group
numbering, totals equal to the sum of its entries) and returns those safe to open;
:func:`directory_problems` finds unlisted ``*.tar`` and leftovers of interrupted runs
(``*.tmp``, ``.partial/``); :func:`expectation` says what a shard's samples must contain.
:func:`locate` and :func:`load_manifest` tell a usage error (not a dataset) from a damaged one;
:func:`listed_entry` and :func:`shard_name_entry` give one shard what to be checked against.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Final

from common import storage
from common.errors import InputFileError
from common.storage import TMP_SUFFIX, Location
from factory.check.report import CheckReport, short_repr
from factory.check.sample import Expectation, is_num
from factory.dataset.manifest import FORMAT, FORMAT_VERSION, MANIFEST_NAME, totals
from factory.dataset.outdir import PARTIAL_DIR, flatten
from factory.dataset.reader import dataset_dir
from factory.dataset.samples import SOURCES, SPLITS
from factory.dataset.tar_reader import unsafe_name_reason

# factory.dataset.assemble: <scene>-<source>-<split>-<k:06d>.tar
_SHARD_RE: Final = re.compile(
    rf"(?P<scene>[A-Za-z0-9_]+)-(?P<source>{'|'.join(SOURCES)})-(?P<split>{'|'.join(SPLITS)})-(?P<k>\d{{6}})\.tar"
)
_SHA_RE: Final = re.compile(r"[0-9a-f]{64}")
_ENTRY_FIELDS: Final = {"name": str, "scene": str, "source": str, "split": str,
                        "samples": int, "frames": int, "bytes": int, "sha256": str}
_CONFIG_CAMERA: Final = ("width_px", "height_px", "hfov_deg", "max_range_m", "eye_height_m")


def _entry_problems(entry: Any, config_scene: str | None) -> list[str]:
    if not isinstance(entry, dict):
        return ["shard entry is not a JSON object"]
    out = [f"shard entry field {name!r} is missing or not {kind.__name__}" for name, kind in _ENTRY_FIELDS.items()
           if type(entry.get(name)) is not kind]
    out += [f"shard entry field {name!r} must be >= 0" for name in ("samples", "frames", "bytes")
            if type(entry.get(name)) is int and entry[name] < 0]
    if type(entry.get("sha256")) is str and not _SHA_RE.fullmatch(entry["sha256"]):
        out.append("shard entry sha256 is not 64 lowercase hex digits")
    extra = sorted(set(entry) - set(_ENTRY_FIELDS))
    if extra:
        out.append(f"shard entry has undocumented field(s) {', '.join(extra)}")
    parts = _SHARD_RE.fullmatch(entry["name"]) if type(entry.get("name")) is str else None
    if parts is None:
        return out + ["shard name is not <scene>-<real|synthetic>-<train|test>-<k:06d>.tar"]
    for field_name in ("scene", "source", "split"):
        if entry.get(field_name) != parts[field_name]:
            out.append(f"shard entry {field_name} {short_repr(entry.get(field_name))} disagrees with the shard name")
    if config_scene is not None and parts["scene"] != config_scene:
        out.append(f"shard scene {parts['scene']!r} but the manifest config's scene is {config_scene!r}")
    return out


def manifest_entries(manifest: dict[str, Any], report: CheckReport) -> list[dict[str, Any]]:
    """Check the manifest on its own; returns the shard entries whose name is safe to open."""
    if manifest.get("format_version") != FORMAT_VERSION:
        report.add(MANIFEST_NAME, None, f"format_version {short_repr(manifest.get('format_version'))}, this checker "
                   f"reads {FORMAT_VERSION}")
    shards = manifest.get("shards")
    if not isinstance(shards, list):
        report.add(MANIFEST_NAME, None, "manifest has no 'shards' list")
        return []
    config_scene = _config(manifest, "scene", "name")
    entries, names = [], set()
    for i, entry in enumerate(shards):
        name = entry.get("name") if isinstance(entry, dict) else None
        label = name if type(name) is str and unsafe_name_reason(name) is None and "/" not in name else None
        for message in _entry_problems(entry, config_scene if isinstance(config_scene, str) else None):
            report.add(label or MANIFEST_NAME, None if label else f"shards[{i}]", message)
        if label is None:
            continue
        if label in names:
            report.add(label, None, "listed twice in the manifest")
            continue
        names.add(label)
        entries.append(entry)
    _numbering_problems(entries, report)
    if all(isinstance(e, dict) and all(type(e.get(n)) is t for n, t in _ENTRY_FIELDS.items()) for e in shards):
        _totals_problems(manifest, shards, report)  # else totals cannot be summed (entries reported)
    return entries


def _numbering_problems(entries: list[dict[str, Any]], report: CheckReport) -> None:
    groups: dict[str, list[int]] = {}
    for entry in entries:
        if parts := _SHARD_RE.fullmatch(entry["name"]):
            groups.setdefault(entry["name"][: parts.start("k") - 1], []).append(int(parts["k"]))
    for prefix, numbers in sorted(groups.items()):
        missing = sorted(set(range(max(numbers) + 1)) - set(numbers))
        if missing:
            names = ", ".join(f"{prefix}-{k:06d}.tar" for k in missing[:5])
            report.add(MANIFEST_NAME, None, f"shard numbering of {prefix} has gaps: {names} not listed")


def _totals_problems(manifest: dict[str, Any], entries: list[dict[str, Any]], report: CheckReport) -> None:
    expected = flatten(totals(entries))
    claimed = flatten(manifest.get("totals")) if isinstance(manifest.get("totals"), dict) else {}
    for path in sorted(expected.keys() | claimed.keys()):
        found, wanted = short_repr(claimed.get(path)), short_repr(expected.get(path))
        if claimed.get(path) != expected.get(path):
            report.add(MANIFEST_NAME, None, f"totals.{path} is {found}, its shard entries sum to {wanted}")
    if manifest.get("pedestrians") != expected["samples"]:
        report.add(MANIFEST_NAME, None, f"pedestrians is {short_repr(manifest.get('pedestrians'))}, the shards hold "
                   f"{expected['samples']} samples")


def _config(manifest: dict[str, Any], *path: str) -> Any:
    node: Any = manifest.get("config")
    for name in path:
        node = node.get(name) if isinstance(node, dict) else None
    return node


def expectation(manifest: dict[str, Any], entry: dict[str, Any]) -> Expectation:
    """What the samples of a shard must say, from its entry and the manifest's config."""
    config = {name: _config(manifest, "camera", name) for name in _CONFIG_CAMERA}
    config["rate_hz"] = _config(manifest, "rate_hz")
    known = {name: float(v) for name, v in config.items() if is_num(v)}
    return Expectation(scene=entry.get("scene"), source=entry.get("source"), split=entry.get("split"), config=known)


def listed_entry(root: Location, name: str) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The readable socnav-factory manifest in ``root`` and shard ``name``'s entry in it; ``({}, None)``
    when there is no such manifest or it does not list the shard."""
    try:
        manifest = json.loads(storage.read_bytes(storage.join(root, MANIFEST_NAME)))
    except (OSError, ValueError, RecursionError):
        return {}, None
    readable = isinstance(manifest, dict) and manifest.get("format") == FORMAT
    if not readable or not isinstance(manifest.get("shards"), list):
        return {}, None
    entry = next((e for e in manifest["shards"] if isinstance(e, dict) and e.get("name") == name), None)
    return (manifest, entry) if entry is not None else ({}, None)


def shard_name_entry(name: str, report: CheckReport) -> dict[str, Any]:
    """What a shard no manifest lists is checked against: the scene, source and split of its name (when
    it follows ``<scene>-<source>-<split>-<k:06d>.tar``; otherwise a note in ``report`` says so)."""
    parts = _SHARD_RE.fullmatch(name)
    if parts is None:
        report.note += "; its name is not <scene>-<source>-<split>-<k:06d>.tar: scene, source and split not checked"
        return {"name": name}
    return {"name": name, "scene": parts["scene"], "source": parts["source"], "split": parts["split"]}


def directory_problems(root: Location, listed: set[str] | None, report: CheckReport) -> None:
    """Unlisted shards (unless ``listed`` is None: no readable manifest) and leftovers of interrupted runs."""
    for name in storage.list_names(root):
        if name.endswith(TMP_SUFFIX):
            report.add(name, None, "leftover temporary file of an interrupted write")
        elif name == PARTIAL_DIR:
            report.add(name, None, "leftover partial-run state (a run stopped after writing the manifest?)")
        elif name.endswith(".tar") and listed is not None and name not in listed:
            report.add(name, None, "unlisted shard: a .tar file that the manifest does not list")


def locate(path: str | Path) -> tuple[Location, Location]:
    """(dataset directory, manifest path) from either; a URL (``s3://...``, ``memory://...``) stays a URL.

    Raises:
        InputFileError: the path does not exist or holds no manifest (a usage error).
    """
    if storage.is_remote(path):
        url = str(path).rstrip("/")
        if problem := storage.url_problem(url):
            raise InputFileError(url, problem)
        root = dataset_dir(url)
        manifest_url = str(storage.join(root, MANIFEST_NAME))
        if not storage.is_file(manifest_url):
            problem = "no such file or directory" if not storage.exists(url) else (
                f"no {MANIFEST_NAME}: not a finished socnav-factory dataset")
            raise InputFileError(url, problem)
        return root, manifest_url
    path = Path(path)
    if not path.exists():
        raise InputFileError(path, "no such file or directory")
    if path.is_file() and path.name != MANIFEST_NAME:
        raise InputFileError(path, f"a dataset directory, its {MANIFEST_NAME} or one of its .tar shards is expected")
    manifest_path = path / MANIFEST_NAME if path.is_dir() else path
    if not manifest_path.is_file():
        raise InputFileError(path, f"no {MANIFEST_NAME}: not a finished socnav-factory dataset")
    return manifest_path.parent, manifest_path


def load_manifest(manifest_path: Location, report: CheckReport) -> dict[str, Any] | None:
    """The manifest dict, or None (problem reported) if it is not valid JSON.

    Raises:
        InputFileError: valid JSON but not a socnav-factory manifest (a usage error).
    """

    def reject(constant: str) -> None:
        raise ValueError(f"{constant} is not valid JSON")

    try:
        manifest = json.loads(storage.read_bytes(manifest_path), parse_constant=reject)
    except OSError as exc:
        report.add(MANIFEST_NAME, None, f"cannot be read ({exc.strerror or exc})")
        return None
    except (ValueError, RecursionError) as exc:
        report.add(MANIFEST_NAME, None, f"not valid JSON ({exc})")
        return None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise InputFileError(manifest_path, f"not a {FORMAT} manifest")
    return manifest
