"""Where things are: the configs, the scene files, the raw datasets and the cache.

In a checkout (or an editable install) ``conf/`` and ``scenes/`` are the repository's own folders;
in a regular install (``pip install .``, a wheel) they are installed data of this package, found
wherever it is imported from, so the entry points run from any working directory.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Final, Optional

from common.errors import ConfigError

if TYPE_CHECKING:
    from omegaconf import DictConfig

_PACKAGE_DIR: Final = Path(__file__).resolve().parent
REPO_ROOT: Final = _PACKAGE_DIR.parent  # the checkout (in a regular install: site-packages)
IN_CHECKOUT: Final = (REPO_ROOT / "pyproject.toml").is_file()
_INSTALLED_DATA: Final = _PACKAGE_DIR / "data"  # conf/ and scenes/ as a wheel installs them (pyproject.toml)


def _data_dir(name: str) -> Path:
    checkout = REPO_ROOT / name
    return checkout if checkout.is_dir() else _INSTALLED_DATA / name


CONF_DIR: Final = _data_dir("conf")
SCENES_DIR: Final = _data_dir("scenes")
DATA_ROOT_ENV: Final = "SOCNAV_DATA_ROOT"  # default of ``data_root`` (conf/*.yaml interpolate it)
DEFAULT_DATA_ROOT: Final = REPO_ROOT.parent / "shared" / "data"  # ../shared/data next to the checkout
CACHE_DIR_ENV: Final = "SOCNAV_CACHE_DIR"  # where generated URDFs go (default .cache/ in the checkout)


def group_options(group: str) -> list[str]:
    """The options of a config group: the names of ``conf/<group>/*.yaml``, sorted (``scene``: eth, hotel, ...)."""
    return sorted(path.stem for path in (CONF_DIR / group).glob("*.yaml"))


def compose_config(config_name: str, overrides: Sequence[str] = ()) -> DictConfig:
    """``conf/<config_name>.yaml`` composed with command-line style overrides, outside ``@hydra.main``
    (benchmarks, ``factory.stats``, the trainer's and evaluator's bench hooks). The caller registers its
    schemas first (``factory.config``'s, ``train.config``'s or ``evaluate.config``'s ``register_configs``)."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        return compose(config_name, overrides=list(overrides))


def resolve_data_root(setting: Optional[str]) -> Path:
    """The dataset root: ``data_root`` if set (its YAML default is ``$SOCNAV_DATA_ROOT``), else
    ``$SOCNAV_DATA_ROOT`` (for callers without a composed config, e.g. ``factory.stats``), else
    ../shared/data next to the checkout.

    Raises:
        ConfigError: the directory does not exist.
    """
    root = Path(setting or os.environ.get(DATA_ROOT_ENV) or DEFAULT_DATA_ROOT).expanduser().resolve()
    if not root.is_dir():
        hint = f" (set data_root=... or ${DATA_ROOT_ENV})" if not setting else ""
        raise ConfigError("data_root", f"dataset root {root} does not exist{hint}")
    return root


def cache_dir() -> Path:
    """Directory for generated artefacts (URDFs), created on demand: ``$SOCNAV_CACHE_DIR``, else
    ``.cache/`` in the checkout, else (a regular install) ``~/.cache/socnav-factory``."""
    if os.environ.get(CACHE_DIR_ENV):
        path = Path(os.environ[CACHE_DIR_ENV])
    elif IN_CHECKOUT:
        path = REPO_ROOT / ".cache"
    else:
        path = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "socnav-factory"
    path.mkdir(parents=True, exist_ok=True)
    return path
