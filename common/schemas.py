"""Config schemas that are also the typed objects code receives: frozen dataclasses through Hydra.

A config group's schema is a dataclass holding the group's defaults (``conf/README.md``); where
the values cross a boundary (into a worker, a simulator) it is frozen, so the code on the other
side gets the same class Hydra checked, with its ``__post_init__`` checks run, and never a dict
read with ``.get(key, default)``.

OmegaConf marks the node of a frozen dataclass read-only, which would refuse every YAML value and
command-line override of it. :func:`schema_node` is the node to store in Hydra's ConfigStore
instead: the same typed, closed node (a misspelt key still fails at compose time) without that
flag. :func:`to_typed` turns a composed node back into the dataclass.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Mapping
from typing import Any, TypeVar

from omegaconf import Container, DictConfig, ListConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from common.errors import ConfigError

T = TypeVar("T")


def _editable(node: Container) -> None:
    node._set_flag("readonly", None)
    children = node.keys() if isinstance(node, DictConfig) else range(len(node)) if isinstance(node, ListConfig) else ()
    for key in children:
        child = node._get_node(key)
        if isinstance(child, Container):
            _editable(child)


def schema_node(schema: type) -> DictConfig:
    """The structured config of ``schema`` (a dataclass), editable even where it is frozen.

    Store this in the ConfigStore in place of the class: ``store(group=..., name="schema",
    node=schema_node(HumansConfig))``.
    """
    node = OmegaConf.structured(schema)
    _editable(node)
    return node


def to_typed(schema: type[T], node: Any, key: str) -> T:
    """``node`` (a composed config node, a plain mapping, or already a ``schema``) as a ``schema`` object.

    Interpolations are resolved where ``node`` sits in its config; the values are checked against
    ``schema`` (unknown keys, types, missing values) and then by the dataclass's own checks.

    Args:
        schema: the dataclass.
        node: its values.
        key: where ``node`` sits in the config (``"synthetic"``), for error messages.

    Raises:
        ConfigError: naming the first bad key (``synthetic.orca.radius_m``).
    """
    if isinstance(node, schema):
        return node
    try:
        values = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node
        if not isinstance(values, Mapping):
            raise ConfigError(key, f"must be a mapping of {schema.__name__} fields, got {type(values).__name__}")
        return OmegaConf.to_object(OmegaConf.merge(schema_node(schema), values))
    except OmegaConfBaseException as exc:
        where = f"{key}.{exc.full_key}" if getattr(exc, "full_key", None) else key
        raise ConfigError(where, str(exc).splitlines()[0]) from None
    except ConfigError as exc:
        if exc.key == key or exc.key.startswith(f"{key}."):
            raise
        raise ConfigError(f"{key}.{exc.key}", exc.problem) from None



def _schema_fields(node: DictConfig) -> tuple[str, ...] | None:
    """The keys ``node``'s schema declares (a dataclass node's fields), or None for a free mapping."""
    schema = node._metadata.object_type
    return tuple(f.name for f in dataclasses.fields(schema)) if dataclasses.is_dataclass(schema) else None


def _walk_keys(node: Any, path: str, found: tuple[list[str], list[str]], skip: tuple[str, ...] = ()) -> None:
    """Collect the dotted keys under ``node`` into ``found``: (those its schemas declare, those they do not)."""
    valid, unknown = found
    if isinstance(node, ListConfig):
        for index in range(len(node)):
            _walk_keys(node._get_node(index), f"{path}[{index}]", found)
        return
    if not isinstance(node, DictConfig) or node._is_none() or node._is_missing():
        return
    fields = _schema_fields(node)
    for key in (k for k in node.keys() if k not in skip):
        full = f"{path}.{key}" if path else str(key)
        if fields is not None and key not in fields:
            unknown.append(full)
            continue
        valid.append(full)
        _walk_keys(node._get_node(key), full, found)


def _similarity(a: str, b: str) -> float:
    """How alike two dotted keys are: the whole key and its last part (``widht_px`` ~ ``camera.width_px``)."""
    whole = difflib.SequenceMatcher(None, a, b).ratio()
    return whole + difflib.SequenceMatcher(None, a.rsplit(".", 1)[-1], b.rsplit(".", 1)[-1]).ratio()


def check_known_keys(cfg: DictConfig, skip: tuple[str, ...] = ("hydra",)) -> None:
    """Refuse a composed config that holds a key its schemas do not declare.

    Hydra applies a ``+key=value`` override with ``force_add``, which lifts the struct flag that
    closes a structured config, so ``+camera.widht_px=10`` composes without a word. Every node
    composed from a schema keeps its dataclass as ``object_type``, so the keys it does not declare
    are found here. Mappings typed ``dict[str, ...]`` (``ray.runtime_env``, ``policies``) take any key.

    Args:
        cfg: the composed config.
        skip: top-level keys not checked (Hydra's own node).

    Raises:
        ConfigError: naming the first unknown key and the closest valid one.
    """
    valid: list[str] = []
    unknown: list[str] = []
    _walk_keys(cfg, "", (valid, unknown), skip)
    if unknown:
        bad = unknown[0]
        closest = max(valid, key=lambda k: _similarity(bad, k), default=None)
        hint = f"; the closest valid key is {closest}" if closest else ""
        raise ConfigError(bad, f"unknown key (no schema declares it, and a '+' override cannot add one){hint}")
