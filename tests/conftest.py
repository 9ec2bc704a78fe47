"""Fixtures shared by every test package: the real dataset root and real scene configs."""

from __future__ import annotations

import copy
import functools
from collections.abc import Callable
from pathlib import Path

import pytest
from omegaconf import DictConfig

from common.paths import CACHE_DIR_ENV, compose_config, resolve_data_root
from factory.config import register_configs


@pytest.fixture(scope="session", autouse=True)
def isolated_cache_dir(tmp_path_factory: pytest.TempPathFactory):
    """Every test (and every process it starts) writes generated URDFs and the trainer's frame cache to a
    fresh session directory, never to the checkout's ``.cache/``."""
    patch = pytest.MonkeyPatch()
    patch.setenv(CACHE_DIR_ENV, str(tmp_path_factory.mktemp("socnav-cache")))
    yield
    patch.undo()


@pytest.fixture(scope="session")
def data_root() -> Path:
    """The raw datasets (read-only): ``$SOCNAV_DATA_ROOT`` or ../shared/data. Always present."""
    return resolve_data_root(None)


@functools.lru_cache(maxsize=None)
def _composed_scene(name: str) -> DictConfig:
    register_configs()
    return compose_config("factory", [f"+scene={name}"]).scene


@pytest.fixture(scope="session")
def scene_cfg() -> Callable[[str], DictConfig]:
    """``scene_cfg("hotel")``: the ``scene`` node of the real composed config (a fresh copy)."""

    def make(name: str) -> DictConfig:
        return copy.deepcopy(_composed_scene(name))

    return make
