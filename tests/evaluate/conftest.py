"""Fixtures for the evaluator: tiny real factory datasets, the real composed ``conf/evaluate.yaml``
(shrunk and pointed at them), hand-made episodes and policies built from their configs."""

from __future__ import annotations

import copy
import functools
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from omegaconf import DictConfig, OmegaConf

from common.paths import compose_config
from evaluate.config import register_configs
from evaluate.episodes import build_episodes, episode_rules
from evaluate.policies import Policy, PolicyContext
from evaluate.policies.registry import policy_factory
from evaluate.types import EpisodeRules, EpisodeSpec
from factory.config import HumansConfig
from factory.render.camera import CameraSpec
from factory.sources.population import PosedTrack, pose_track
from factory.sources.tracks import Track

TINY_CAMERA = ["camera.width_px=64", "camera.height_px=48"]
RATE_HZ = 10.0
# Recorded pedestrians of the tiny datasets: one test-split pedestrian each (an episode) and train ones.
DATASET_PEDS = {"hotel": [1, 4, 15], "eth": [1, 17]}


def render_dataset(out_dir: Path, scene: str, *overrides: str) -> Path:
    """A real factory dataset of ``scene`` (tiny camera, a few recorded pedestrians) in ``out_dir``."""
    from factory.config import register_configs as register_factory_configs
    from factory.run.pipeline import run_factory

    register_factory_configs()
    ids = ",".join(map(str, DATASET_PEDS[scene]))
    run_factory(compose_config("factory", [f"+scene={scene}", *TINY_CAMERA, f"select.ped_ids=[{ids}]",
                                           f"out_dir={out_dir}", "progress=false", *overrides]))
    return out_dir


@pytest.fixture(scope="session")
def datasets_root(tmp_path_factory) -> Path:
    """``hotel-real`` and ``eth-real`` rendered by the factory at 64x48 (the evaluator's tests' camera)."""
    root = tmp_path_factory.mktemp("datasets")
    for scene in DATASET_PEDS:
        render_dataset(root / f"{scene}-real", scene)
    return root


def compose_evaluate(overrides: Sequence[str], root: Path | None = None) -> DictConfig:
    """The real ``conf/evaluate.yaml`` with command-line style overrides (datasets under ``root``); a
    fresh copy of a cached composition (composing is the slow part of many small tests)."""
    where = (f"datasets.root={root}",) if root is not None else ()
    return copy.deepcopy(_composed((*where, *overrides)))


@functools.lru_cache(maxsize=None)
def _composed(overrides: tuple[str, ...]) -> DictConfig:
    register_configs()
    return compose_config("evaluate", list(overrides))


@pytest.fixture
def evaluate_cfg(datasets_root):
    """``evaluate_cfg("policies=[gt]", ...)``: composed config on the tiny datasets, tiny camera, no bar."""

    def make(*overrides: str) -> DictConfig:
        return compose_evaluate([*TINY_CAMERA, "progress=false", *overrides], datasets_root)

    return make


def straight_track(ped_id: int, start_m: Sequence[float], end_m: Sequence[float], speed_mps: float,
                   first_frame: int = 0) -> Track:
    """A resampled-style track walking a straight line at constant speed on the 10 Hz grid."""
    start, end = np.asarray(start_m, float), np.asarray(end_m, float)
    steps = int(round(np.hypot(*(end - start)) / speed_mps * RATE_HZ))
    frac = np.linspace(0.0, 1.0, steps + 1)[:, None]
    positions = start + frac * (end - start)
    frames = np.arange(first_frame, first_frame + steps + 1)
    return Track(ped_id=ped_id, times_s=frames / RATE_HZ, positions_m=positions,
                 velocities_mps=np.gradient(positions, 1.0 / RATE_HZ, axis=0), goal_m=end.copy(), frames=frames)


def posed(track: Track, split: str = "test") -> PosedTrack:
    return pose_track(f"tiny_real_{track.ped_id:06d}", track, HumansConfig(), split)


def episodes_of(population: Sequence[PosedTrack]) -> list[EpisodeSpec]:
    """Episodes under the real config's ``episodes`` rules."""
    return build_episodes("tiny", population, compose_evaluate([]).episodes)[0]


def tiny_context(*overrides: str, bounds_m: Sequence[float] = (-10.0, 10.0, -10.0, 10.0),
                 obstacles: Sequence[np.ndarray] = ()) -> PolicyContext:
    """A scene context from the real config (planner, camera, bodies, speed cap), with ``overrides``."""
    cfg = compose_evaluate([*TINY_CAMERA, *overrides])
    return PolicyContext("tiny", tuple(obstacles), tuple(bounds_m), cfg.humans.body_radius_m,
                         cfg.episodes.max_speed_mps, OmegaConf.to_object(cfg.planner), CameraSpec.from_config(cfg.camera))


def make_policy(name: str, context: PolicyContext, *overrides: str) -> Policy:
    """Policy ``name`` built from its config file (``conf/policies/<name>.yaml``), as a worker does."""
    cfg = compose_evaluate([f"policies=[{name}]", *overrides])
    return policy_factory(name, cfg.policies[name])(label=name, context=context)


@pytest.fixture
def rules() -> EpisodeRules:
    """The rules of the real config."""
    return episode_rules(compose_evaluate([]))
