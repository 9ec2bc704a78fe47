"""The policy registry: a policy is one module of :mod:`evaluate.policies` and one ``conf/policies/<name>.yaml``.

- The module holds the policy class (a :class:`~evaluate.policies.base.Policy`, built as
  ``cls(label, context, **settings)``) and, if it has settings, their schema: a dataclass extending
  :class:`PolicyConfig`, registered with ``@register_policy_schema("<name>")``. A policy without
  settings uses the ``base`` schema. Every module of the package is imported when the schemas are
  registered (:func:`policy_schemas`), so nothing else names it.
- The config file (``# @package policies.<name>``) extends its schema
  (``defaults: [/policy_schema/<name>@_here_, _self_]``) and says ``_target_`` (the class),
  ``_partial_: true`` (each worker fills in ``label`` and the scene ``context``), the report row's
  ``order`` and ``paper`` key, and the policy's own values.

``policies=[orca,sfm,gt,cv]`` selects config files of the ``policies`` group (several options of
one group); :func:`policy_factory` turns a selected node into ``make(label=..., context=...)``.
"""

from __future__ import annotations

import dataclasses
import importlib
import pkgutil
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import MISSING, DictConfig, OmegaConf

from common.errors import ConfigError, FactoryError

ROW_KEYS: Final = ("order", "paper", "per_checkpoint")  # the report row's keys, not the policy's arguments


@dataclass
class PolicyConfig:
    """Schema of every ``policies.<name>`` node (values in its YAML file).

    Attributes:
        _target_: the policy class, ``module.Class``.
        _partial_: true: the node is instantiated into ``make(label=..., context=...)``.
        order: report rows are sorted by it.
        paper: key of the paper's published numbers (:mod:`evaluate.paper`), or null.
        per_checkpoint: one row per ``checkpoint`` path, each built with ``checkpoint=<path>``.
    """

    _target_: str = MISSING
    _partial_: bool = MISSING
    order: int = MISSING
    paper: str | None = MISSING
    per_checkpoint: bool = False


_SCHEMAS: dict[str, type[PolicyConfig]] = {"base": PolicyConfig}


def register_policy_schema(name: str) -> Callable[[type[PolicyConfig]], type[PolicyConfig]]:
    """Class decorator: ``schema`` becomes ``policy_schema/<name>`` in Hydra's ConfigStore."""

    def decorate(schema: type[PolicyConfig]) -> type[PolicyConfig]:
        if name in _SCHEMAS and _SCHEMAS[name] is not schema:
            raise ValueError(f"policy schema {name!r} is already registered")
        _SCHEMAS[name] = schema
        return schema

    return decorate


def policy_schemas() -> dict[str, type[PolicyConfig]]:
    """Every registered policy schema by name (imports every module of :mod:`evaluate.policies`)."""
    for module in pkgutil.iter_modules([str(Path(__file__).parent)]):
        importlib.import_module(f"{__package__}.{module.name}")
    return dict(_SCHEMAS)


def params_schema(cls: type, module: str) -> type:
    """A structured-config twin of a frozen parameter dataclass (``crowd.orca.OrcaParams``...).

    Same fields, types and defaults — read from ``cls``, never restated — but mutable, so the YAML
    and the command line can set them (a frozen dataclass is a read-only config node), and with a
    ``_target_`` naming ``cls``, so :func:`policy_factory` builds ``cls`` itself (its checks run).

    Args:
        cls: the parameter dataclass.
        module: the module that binds the twin to the name ``<cls name>Node`` (so a composed config
            pickles, as Hydra's process launchers need): ``FooNode = params_schema(Foo, __name__)``.
    """
    hints = typing.get_type_hints(cls)
    fields: list[tuple[str, Any, Any]] = [("_target_", str, dataclasses.field(default=f"{cls.__module__}.{cls.__qualname__}"))]
    for f in dataclasses.fields(cls):
        default = (dataclasses.field(default=f.default) if f.default is not dataclasses.MISSING
                   else dataclasses.field(default_factory=f.default_factory))
        fields.append((f.name, hints[f.name], default))
    node = dataclasses.make_dataclass(f"{cls.__name__}Node", fields)
    node.__module__ = module
    return node


def policy_factory(name: str, node: DictConfig) -> Callable[..., Any]:
    """``make(label=..., context=...)`` of one ``policies.<name>`` node (its row keys left out).

    Nested nodes with a ``_target_`` (the parameter sets) are built here, in the main process, so a
    bad value fails before any episode runs, and the workers receive typed objects.

    Raises:
        ConfigError: naming ``policies.<name>``: the node cannot be instantiated, or a parameter set's
            own checks refuse a value (their message kept).
    """
    values = OmegaConf.to_container(node, resolve=True)
    for key in ROW_KEYS:
        values.pop(key, None)
    try:
        return instantiate(values)
    except InstantiationException as exc:
        cause = exc.__cause__ if isinstance(exc.__cause__, FactoryError) else exc
        raise ConfigError(f"policies.{name}", str(cause).splitlines()[0]) from None
