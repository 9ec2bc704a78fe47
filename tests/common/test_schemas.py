"""Frozen dataclasses as Hydra schemas: editable nodes, typed objects back, errors naming the key."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from common.errors import ConfigError
from common.schemas import schema_node, to_typed


@dataclass(frozen=True)
class Inner:
    radius_m: float = 0.2
    count: int = 3

    def __post_init__(self) -> None:
        if self.radius_m <= 0:
            raise ConfigError("inner.radius_m", f"must be > 0, got {self.radius_m}")


@dataclass(frozen=True)
class Outer:
    speed_mps: float = 1.5
    inner: Inner = field(default_factory=Inner)


@dataclass
class Top:
    body_m: float = 0.25
    outer: Outer = field(default_factory=Outer)


def test_a_frozen_schema_node_is_read_only_unless_made_editable() -> None:
    with pytest.raises(Exception, match="read-only"):
        OmegaConf.merge(OmegaConf.structured(Outer), {"inner": {"count": 4}})
    merged = OmegaConf.merge(schema_node(Outer), {"inner": {"count": 4}})
    assert merged.inner.count == 4 and OmegaConf.get_type(merged.inner) is Inner


def test_hydra_composes_overrides_and_interpolations_into_frozen_objects(tmp_path) -> None:
    (tmp_path / "outer").mkdir()
    (tmp_path / "top.yaml").write_text("defaults:\n  - top_schema\n  - outer: default\n  - _self_\n")
    (tmp_path / "outer" / "default.yaml").write_text("defaults:\n  - schema\ninner:\n  radius_m: ${body_m}\n")
    store = ConfigStore.instance()
    store.store(name="top_schema", node=schema_node(Top))
    store.store(group="outer", name="schema", node=schema_node(Outer))
    with initialize_config_dir(str(tmp_path), version_base="1.3"):
        cfg = compose("top", overrides=["outer.inner.count=7", "body_m=0.3"])
        with pytest.raises(Exception, match="outer.inner.colour"):  # the schema still closes the group
            compose("top", overrides=["outer.inner.colour=1"])
    outer = to_typed(Outer, cfg.outer, "outer")
    assert outer == Outer(speed_mps=1.5, inner=Inner(radius_m=0.3, count=7))  # the interpolation resolved in place
    cfg.outer.speed_mps = 2.0  # composed nodes stay editable, as tests and tools expect
    assert to_typed(Outer, cfg.outer, "outer").speed_mps == 2.0


def test_to_typed_takes_mappings_and_objects_and_names_bad_keys() -> None:
    assert to_typed(Outer, {}, "outer") == Outer()
    same = Outer(speed_mps=1.0)
    assert to_typed(Outer, same, "outer") is same
    assert to_typed(Outer, OmegaConf.create({"inner": {"count": 5}}), "outer").inner.count == 5
    cases = (
        ({"inner": {"radius_m": -1.0}}, "outer.inner.radius_m"),  # the dataclass's own check, prefixed
        ({"inner": {"colour": 1}}, "outer.inner.colour"),  # a misspelt key
        ({"speed_mps": "fast"}, "outer.speed_mps"),  # a wrong type
    )
    for values, key in cases:
        with pytest.raises(ConfigError) as err:
            to_typed(Outer, values, "outer")
        assert err.value.key == key, str(err.value)
    with pytest.raises(ConfigError, match="outer"):
        to_typed(Outer, [1, 2], "outer")
