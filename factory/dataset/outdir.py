"""The output directory's life cycle: fresh, resumable, complete — or refused.

A run records its content config in ``.partial/run.json`` before rendering. Re-running the same
command resumes (completed units are kept); a different config is refused with the keys that
differ, unless ``overwrite=true``. Once ``manifest.json`` exists the dataset is complete.
``overwrite=true`` only ever clears a directory that holds a socnav-factory dataset (finished or
not), in an order that keeps it recognisable as one and never leaves a manifest beside missing
shards (:func:`clear_dataset_files`). A ``.partial/`` holding only temporaries (a run killed
before it recorded its config) counts as empty. One run at a time: a run holds an exclusive lock on
its directory (:func:`exclusive_out_dir`) from before its first write to its last, and a second run
into the same directory is refused with one line.

Test hook: :func:`crash_point` SIGKILLs the process at a named point of a run when
``$SOCNAV_FACTORY_KILL_AT`` says so (``tests/factory/run/test_resume.py`` uses it to kill a run
exactly there and resume it).
"""

from __future__ import annotations

import contextlib
import enum
import fcntl
import json
import logging
import os
import shutil
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Final

from common.errors import ConfigError, FactoryError
from factory.dataset.manifest import MANIFEST_NAME, read_manifest
from factory.dataset.shards import TMP_SUFFIX, write_atomic

log = logging.getLogger(__name__)
PARTIAL_DIR: Final = ".partial"
RUN_STATE: Final = "run.json"
KILL_AT_ENV: Final = "SOCNAV_FACTORY_KILL_AT"  # test hook, "<stage>:<n>" (see crash_point)
_stage_counts: dict[str, int] = {}


def crash_point(stage: str) -> None:
    """Test hook: SIGKILL this process the n-th time it reaches ``stage`` if ``$SOCNAV_FACTORY_KILL_AT`` is
    ``"<stage>:<n>"`` (n defaults to 1); does nothing otherwise.

    Stages: ``overwrite`` (the old dataset marked unfinished and its manifest removed, its shards not yet),
    ``unit`` (a unit's tar and record committed in ``.partial/``), ``shard_tmp`` (a final shard's
    ``.tmp`` written, before its commit and rename), ``shard`` (a final shard renamed into place),
    ``manifest`` (every shard final, no manifest yet), ``cleanup`` (manifest written, ``.partial/``
    not yet removed), ``publish`` (a remote out_dir: a shard uploaded, the manifest not yet;
    :mod:`factory.dataset.publish`).
    """
    wanted = os.environ.get(KILL_AT_ENV)
    if not wanted:
        return
    name, _, nth = wanted.partition(":")
    if name != stage:
        return
    _stage_counts[stage] = _stage_counts.get(stage, 0) + 1
    if _stage_counts[stage] == int(nth or 1):
        log.warning("%s=%s: killing this run (test hook)", KILL_AT_ENV, wanted)
        os.kill(os.getpid(), signal.SIGKILL)


class OutDirState(enum.Enum):
    FRESH = "fresh"
    RESUME = "resume"
    COMPLETE = "complete"


def flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}`` (lists kept as values)."""
    if not isinstance(tree, dict):
        return {prefix: tree}
    out: dict[str, Any] = {}
    for key, value in tree.items():
        out.update(flatten(value, f"{prefix}.{key}" if prefix else str(key)))
    return out


def describe_difference(old: dict[str, Any], new: dict[str, Any], limit: int = 6) -> str:
    """Human-readable list of keys whose values differ between two configs."""
    a, b = flatten(old), flatten(new)
    keys = sorted(k for k in a.keys() | b.keys() if a.get(k, "<unset>") != b.get(k, "<unset>"))
    parts = [f"{k}: {a.get(k, '<unset>')!r} -> {b.get(k, '<unset>')!r}" for k in keys[:limit]]
    more = f" (+{len(keys) - limit} more)" if len(keys) > limit else ""
    return "; ".join(parts) + more


def _ensure_writable(out_dir: Path) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError("out_dir", f"{out_dir} is a file, not a directory")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / (".write-probe" + TMP_SUFFIX)
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError("out_dir", f"cannot write to {out_dir}: {exc.strerror or exc}") from None


@contextlib.contextmanager
def exclusive_out_dir(out_dir: Path, where: str | None = None) -> Iterator[None]:
    """Hold an exclusive lock on ``out_dir`` (created if missing) for a run's life.

    The lock is ``flock`` on the directory itself: nothing is added to the dataset, and the kernel
    releases it when the holder exits, however it exits (a killed run never leaves a stale lock).
    A directory this created and left empty (a refused run) is removed again.

    Raises:
        ConfigError: ``out_dir`` cannot be created or written.
        FactoryError: another run holds it.
    """
    where = where or str(out_dir)
    created = not out_dir.exists()
    _ensure_writable(out_dir)
    handle = os.open(out_dir, os.O_RDONLY | os.O_DIRECTORY)
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FactoryError(f"out_dir {where} is being written by another factory run right now; wait for it "
                               "to finish (then run this command again) or use another out_dir") from None
        except OSError as exc:  # a filesystem without flock on directories (some network mounts)
            log.warning("cannot lock out_dir %s (%s): a second run into it at the same time is not refused",
                        where, exc.strerror or exc)
        yield
    finally:
        os.close(handle)
        if created and out_dir.is_dir() and not any(out_dir.iterdir()):
            out_dir.rmdir()


def is_dataset_dir(out_dir: Path) -> bool:
    """Whether ``out_dir`` holds a socnav-factory dataset: a finished one or a run's partial state."""
    if (out_dir / PARTIAL_DIR / RUN_STATE).is_file():
        return True
    try:
        read_manifest(out_dir)
    except FactoryError:
        return False
    return True


def _leftovers(out_dir: Path) -> list[str]:
    """Names in ``out_dir`` other than temporaries and a ``.partial/`` holding only temporaries (what a
    run killed before recording its config leaves)."""
    names = []
    for path in sorted(out_dir.iterdir()):
        if path.name.endswith(TMP_SUFFIX):
            continue
        if path.name == PARTIAL_DIR and path.is_dir() and all(p.name.endswith(TMP_SUFFIX) for p in path.iterdir()):
            continue
        names.append(path.name)
    return names


def clear_dataset_files(out_dir: Path) -> None:
    """Remove what a factory run writes (shards, temporaries, manifest, partial state) — nothing else.

    Crash-safe order: a finished dataset is first marked unfinished (``.partial/run.json`` with its
    own config), then its manifest goes, then the shards, and the partial state last; killed at any
    point, the directory is still recognised as a dataset and nothing in it looks complete.
    """
    manifest_path, state_path = out_dir / MANIFEST_NAME, out_dir / PARTIAL_DIR / RUN_STATE
    if manifest_path.exists() and not state_path.exists():
        manifest = read_manifest(out_dir)
        state_path.parent.mkdir(exist_ok=True)
        previous = {"config": manifest.get("config"), "code_version": manifest.get("code_version")}
        write_atomic(state_path, json.dumps(previous, sort_keys=True).encode())
    manifest_path.unlink(missing_ok=True)
    crash_point("overwrite")
    for path in out_dir.iterdir():
        if path.name != PARTIAL_DIR and (path.suffix == ".tar" or path.name.endswith(TMP_SUFFIX)):
            path.unlink()
    if state_path.parent.exists():
        shutil.rmtree(state_path.parent)


def prepare_out_dir(out_dir: Path, fingerprint: dict[str, Any], overwrite: bool, where: str | None = None
                    ) -> OutDirState:
    """Decide whether a run starts, resumes or has nothing to do; refuse a conflicting directory.

    Args:
        out_dir: dataset directory (created if missing).
        fingerprint: ``{"config": ..., "code_version": ...}`` of this run.
        overwrite: clear an existing dataset of another config instead of refusing (a directory that
            is not a dataset is refused all the same: its files are never deleted).
        where: how messages name the directory (default ``out_dir`` itself; a remote out_dir's
            staging directory is named with its URL).
    """
    where = where or str(out_dir)
    _ensure_writable(out_dir)
    if overwrite and is_dataset_dir(out_dir):
        clear_dataset_files(out_dir)
    state_path = out_dir / PARTIAL_DIR / RUN_STATE
    if (out_dir / MANIFEST_NAME).exists():
        manifest = read_manifest(out_dir)
        previous = {"config": manifest.get("config"), "code_version": manifest.get("code_version")}
        return compare_previous(where, previous, fingerprint, finished=True)
    if state_path.exists():
        return compare_previous(where, json.loads(state_path.read_text()), fingerprint, finished=False)
    refuse_leftovers(where, _leftovers(out_dir))
    (out_dir / PARTIAL_DIR).mkdir(exist_ok=True)
    write_atomic(state_path, json.dumps(fingerprint, sort_keys=True).encode())
    return OutDirState.FRESH


def compare_previous(where: str, previous: Any, fingerprint: dict[str, Any], finished: bool) -> OutDirState:
    """COMPLETE (``finished``) or RESUME when a directory's recorded run is this one; else refused.

    Args:
        where: the out_dir as the user gave it (for the message).
        previous: the recorded ``{"config", "code_version"}`` (manifest, or ``.partial/run.json``).
        fingerprint: this run's.
        finished: ``previous`` comes from a manifest.

    Raises:
        FactoryError: a different config or code, naming the keys that differ.
    """
    if previous == fingerprint:
        return OutDirState.COMPLETE if finished else OutDirState.RESUME
    what = "a dataset made with" if finished else "an unfinished run of"
    raise FactoryError(
        f"out_dir {where} holds {what} a different config or code "
        f"({describe_difference(previous, fingerprint)}); use another out_dir or overwrite=true"
    )


def refuse_leftovers(where: str, leftovers: list[str]) -> None:
    """Refuse a directory that holds files but no socnav-factory dataset (they are never deleted)."""
    if leftovers:
        raise FactoryError(
            f"out_dir {where} is not empty and is not a socnav-factory dataset "
            f"(found {', '.join(leftovers[:5])}); use an empty directory"
        )


def remove_stale_temporaries(out_dir: Path) -> int:
    """Delete ``*.tmp`` files a killed run left behind; returns how many."""
    stale = [p for p in out_dir.rglob("*" + TMP_SUFFIX) if p.is_file()]
    for path in stale:
        path.unlink()
    return len(stale)
