"""The registry of track sources: ``scene.source.type`` -> the reader of that format.

A reader is one function in a module of :mod:`factory.sources.formats`, registered by name with
:func:`register_source`; every module there is imported on first use, so adding a format is adding
one module (and naming it in a scene config)::

    @register_source("my_format")
    def read_my_format(scene_cfg, data_root: Path) -> TrackSet: ...

Registered readers: ``biwi_obsmat`` (:mod:`.formats.biwi`), ``ucy_vsp`` (:mod:`.formats.ucy`) and
``plain_txt`` (:mod:`.formats.plain_txt`). Paths in the scene config are relative to ``data_root``.
"""

from __future__ import annotations

import importlib
import logging
import pkgutil
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from common.errors import ConfigError
from factory.sources.tracks import TrackSet

if TYPE_CHECKING:
    from factory.config import SceneConfig

log = logging.getLogger(__name__)


SourceReader = Callable[[Any, Path], TrackSet]
_READERS: dict[str, SourceReader] = {}


def register_source(name: str) -> Callable[[SourceReader], SourceReader]:
    """Decorator registering ``reader(scene_cfg, data_root) -> TrackSet`` under ``name``."""

    def decorate(reader: SourceReader) -> SourceReader:
        if name in _READERS and _READERS[name] is not reader:
            raise ValueError(f"track source {name!r} is already registered")
        _READERS[name] = reader
        return reader

    return decorate


def _import_formats() -> None:
    """Import every module of :mod:`factory.sources.formats` (each registers its readers)."""
    from factory.sources import formats

    for module in pkgutil.iter_modules(formats.__path__):
        importlib.import_module(f"{formats.__name__}.{module.name}")


def registered_sources() -> tuple[str, ...]:
    """Names accepted by ``scene.source.type``, sorted."""
    _import_formats()
    return tuple(sorted(_READERS))


def load_scene_tracks(scene_cfg: SceneConfig, data_root: Path) -> TrackSet:
    """Read a scene's tracks with the reader named by ``scene_cfg.source.type``.

    Args:
        scene_cfg: a ``SceneConfig`` or the equivalent OmegaConf node (attribute access only).
        data_root: dataset root; the config's paths are relative to it.

    Raises:
        ConfigError: unknown ``scene.source.type``.
        InputFileError: the annotation (or homography, groups) file is missing or malformed.
    """
    _import_formats()
    kind = scene_cfg.source.type
    reader = _READERS.get(kind)
    if reader is None:
        raise ConfigError(
            "scene.source.type", f"unknown track source {kind!r}; registered: {', '.join(registered_sources())}"
        )
    track_set = reader(scene_cfg, Path(data_root))
    log.info(
        "scene %s: %d tracks from %s (skipped: %s)",
        scene_cfg.name,
        len(track_set.tracks),
        scene_cfg.source.path,
        track_set.skipped or "none",
    )
    return track_set
