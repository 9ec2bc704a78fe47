"""Where a dataset lives: a local path, or an fsspec URL (``s3://``, ``gs://``, ``memory://``, ``file://``...).

A :class:`~pathlib.Path`, or a string without a ``<protocol>://`` prefix, is a local path and goes
through plain ``open`` / ``os`` (the default and fast path: fsspec is not even imported for it). A
URL goes through fsspec: ``fsspec.open(url, "rb")`` to read; to write, :func:`put_file` and
:func:`put_bytes` upload to ``<name>.tmp`` and then move it to its final name (a rename on
``file://``, a server-side copy + delete on object stores), so a file is only ever visible under its
final name once it is complete.

Protocols need their fsspec package: ``s3://`` ``pip install s3fs``, ``gs://`` ``pip install gcsfs``,
``az://`` ``pip install adlfs``; ``file://`` and ``memory://`` are built in (``memory://`` lives in
one process only). :func:`check_url` turns a bad URL into a one-line
:class:`~common.errors.ConfigError` naming the setting.
"""

from __future__ import annotations

import os
import posixpath
import re
import stat as stat_mode
from pathlib import Path
from typing import Any, BinaryIO, Final, Union

from common.errors import ConfigError

Location = Union[str, Path]  # a local path (Path or plain str) or an fsspec URL (str)
TMP_SUFFIX: Final = ".tmp"  # an unfinished file (factory.dataset.shards re-exports it)
_URL_RE: Final = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]*://")


def is_remote(location: Location) -> bool:
    """Whether ``location`` is an fsspec URL (``<protocol>://...``) rather than a local path."""
    return isinstance(location, str) and _URL_RE.match(location) is not None


def protocol_of(url: str) -> str:
    """``"s3://bucket/x"`` -> ``"s3"``."""
    return url.split("://", 1)[0].lower()


def url_problem(url: str) -> str | None:
    """Why fsspec cannot open ``url``'s protocol here (checked without connecting), or None.

    The reason is one line: an unknown protocol, or a missing package with the ``pip install`` that
    adds it.
    """
    import fsspec
    from fsspec.registry import known_implementations

    protocol = protocol_of(url)
    try:
        fsspec.get_filesystem_class(protocol)
    except ValueError:
        return (f"unknown storage protocol {protocol!r} (use a local path or an fsspec URL such as "
                "file://, memory://, s3://, gs://)")
    except ImportError as exc:
        package = known_implementations.get(protocol, {}).get("class", protocol).split(".")[0]
        return f"protocol {protocol!r} needs the {package} package, which is not installed ({exc}): pip install {package}"
    return None


def check_url(url: str, key: str) -> None:
    """Raise :class:`~common.errors.ConfigError` naming setting ``key`` if :func:`url_problem` finds one."""
    problem = url_problem(url)
    if problem:
        raise ConfigError(key, f"{url}: {problem}")


def _fs(url: str) -> tuple[Any, str]:
    """(fsspec filesystem, path inside it) of a URL."""
    from fsspec.core import url_to_fs

    return url_to_fs(url)


def join(root: Location, name: str) -> Location:
    """``root / name``: a URL stays a string URL, a local path becomes a Path."""
    if is_remote(root):
        return f"{str(root).rstrip('/')}/{name}"
    return Path(root) / name


def base_name(location: Location) -> str:
    """The last component of a path or URL."""
    return str(location).rstrip("/").rsplit("/", 1)[-1]


def parent(location: Location) -> Location:
    """The directory that holds a path or URL."""
    if is_remote(location):
        return str(location).rstrip("/").rsplit("/", 1)[0]
    return Path(location).parent


def open_binary(location: Location, buffering: int = -1) -> BinaryIO:
    """Open a file for reading bytes (``fsspec.open(url, "rb")`` for a URL). The caller closes it."""
    if is_remote(location):
        import fsspec

        return fsspec.open(location, "rb").open()
    return open(location, "rb", buffering=buffering)


def read_bytes(location: Location) -> bytes:
    """A whole file's bytes. Raises FileNotFoundError (or another OSError)."""
    if is_remote(location):
        fs, path = _fs(location)
        return fs.cat_file(path)
    return Path(location).read_bytes()


def stat(location: Location) -> tuple[int, bool]:
    """(size in bytes, is a regular file) without following a local symlink. Raises FileNotFoundError."""
    if is_remote(location):
        fs, path = _fs(location)
        info = fs.info(path)
        return int(info.get("size") or 0), info.get("type") == "file"
    info = os.lstat(location)
    return info.st_size, stat_mode.S_ISREG(info.st_mode)


def is_file(location: Location) -> bool:
    """Whether a regular file exists there (a local symlink to one counts, as for Path.is_file)."""
    if is_remote(location):
        fs, path = _fs(location)
        return fs.isfile(path)
    return Path(location).is_file()


def exists(location: Location) -> bool:
    """Whether anything (file or directory / prefix) exists there."""
    if is_remote(location):
        fs, path = _fs(location)
        return fs.exists(path)
    return Path(location).exists()


def list_names(location: Location) -> list[str]:
    """Sorted names directly inside a directory (for a URL: files and sub-prefixes); [] if it is missing."""
    if is_remote(location):
        fs, path = _fs(location)
        try:
            entries = fs.ls(path, detail=False)
        except FileNotFoundError:
            return []
        own = path.rstrip("/")  # some stores list a prefix's own marker object
        return sorted({base_name(entry) for entry in entries if entry.rstrip("/") != own})
    root = Path(location)
    return sorted(p.name for p in root.iterdir()) if root.is_dir() else []


# ---- writing to a URL (a remote out_dir is published through these) --------------------------------


def put_file(local: Path, url: str) -> None:
    """Upload a local file to ``url``: to ``<url>.tmp`` first, then moved to its final name."""
    fs, path = _fs(url)
    fs.makedirs(posixpath.dirname(path), exist_ok=True)
    fs.put_file(str(local), path + TMP_SUFFIX)
    fs.mv(path + TMP_SUFFIX, path)


def put_bytes(data: bytes, url: str) -> None:
    """Write ``data`` to ``url``: to ``<url>.tmp`` first, then moved to its final name."""
    fs, path = _fs(url)
    fs.makedirs(posixpath.dirname(path), exist_ok=True)
    fs.pipe_file(path + TMP_SUFFIX, data)
    fs.mv(path + TMP_SUFFIX, path)


def remove(url: str, recursive: bool = False) -> None:
    """Delete a file (or, ``recursive``, a directory / prefix); nothing if it is missing."""
    fs, path = _fs(url)
    try:
        fs.rm(path, recursive=recursive)
    except FileNotFoundError:
        pass


def ensure_writable(url: str, key: str) -> None:
    """Create ``url`` as a directory if needed and prove it writable (a probe file written, removed).

    Raises:
        ConfigError: naming ``key``, with the store's own reason.
    """
    try:
        fs, path = _fs(url)
        if fs.isfile(path):
            raise ConfigError(key, f"{url} is a file, not a directory")
        fs.makedirs(path, exist_ok=True)
        probe = f"{path.rstrip('/')}/.write-probe{TMP_SUFFIX}"
        fs.pipe_file(probe, b"")
        fs.rm(probe)
    except ConfigError:
        raise
    except Exception as exc:  # any store's failure (permissions, no such bucket...) is one line
        raise ConfigError(key, f"cannot write to {url}: {getattr(exc, 'strerror', None) or exc}") from None
