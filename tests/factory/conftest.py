"""Fixtures composing the real Hydra factory config, shrunk for tests."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import pybullet as pb
import pytest
from omegaconf import DictConfig, OmegaConf, open_dict

from common.paths import compose_config
from common.quiet import quiet_fds
from factory.config import register_configs

TINY_CAMERA = ["camera.width_px=64", "camera.height_px=48"]


def compose_factory(overrides: Sequence[str]) -> DictConfig:
    """The real ``conf/factory.yaml`` with overrides (as on the command line)."""
    register_configs()
    return compose_config("factory", overrides)


@pytest.fixture()
def client() -> Iterator[int]:
    """A private PyBullet client (DIRECT, its C output silenced), disconnected afterwards."""
    with quiet_fds(stdout=True, stderr=True):
        cid = pb.connect(pb.DIRECT)
    yield cid
    pb.disconnect(physicsClientId=cid)


@pytest.fixture
def factory_cfg(tmp_path: Path) -> Callable[..., DictConfig]:
    """``factory_cfg("+scene=hotel", ...)``: composed config, tiny camera, output in tmp_path, no bar."""

    def make(*overrides: str, out: str = "dataset") -> DictConfig:
        cfg = compose_factory([*TINY_CAMERA, f"out_dir={tmp_path / out}", "progress=false", *overrides])
        return cfg

    return make


def write_plain_scene(root: Path, tracks: dict[int, list[tuple[float, float, float]]], fps: float = 10.0) -> DictConfig:
    """A tiny ``plain_txt`` scene in ``root``: {ped_id: [(t_s, x_m, y_m), ...]} -> scene config."""
    lines = []
    for ped_id, points in tracks.items():
        for t_s, x, y in points:
            lines.append(f"{round(t_s * fps)} {ped_id} {x} {y}")
    (root / "tracks.txt").write_text("\n".join(sorted(lines, key=lambda s: int(s.split()[0]))) + "\n")
    scene = OmegaConf.structured(
        {"name": "tiny", "source": {"type": "plain_txt", "path": "tracks.txt", "video_fps": fps},
         "bounds_m": [-10.0, 10.0, -10.0, 10.0], "geometry": None}
    )
    return scene


def with_scene(cfg: DictConfig, scene: DictConfig, data_root: Path) -> DictConfig:
    """Put an ad-hoc scene (and its data root) into a composed config."""
    with open_dict(cfg):
        cfg.scene = OmegaConf.merge(OmegaConf.structured(_scene_schema()), scene)
        cfg.data_root = str(data_root)
    return cfg


def _scene_schema():
    from factory.config import SceneConfig

    return SceneConfig
