"""Fixtures for the evaluator: the real composed ``conf/evaluate.yaml`` (shrunk), hand-made episodes."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest
from omegaconf import DictConfig

from common.paths import compose_config
from evaluate.config import register_configs
from evaluate.episodes import EpisodeRules, EpisodeSpec, build_episodes
from factory.config import HumansConfig
from factory.sources.population import PosedTrack, pose_track
from factory.sources.tracks import Track

TINY_CAMERA = ["camera.width_px=64", "camera.height_px=48"]
RATE_HZ = 10.0


def compose_evaluate(overrides: Sequence[str]) -> DictConfig:
    """The real ``conf/evaluate.yaml`` with command-line style overrides."""
    register_configs()
    return compose_config("evaluate", overrides)


@pytest.fixture
def evaluate_cfg():
    """``evaluate_cfg("policies=[gt]", ...)``: composed config, tiny camera, no progress bar."""

    def make(*overrides: str) -> DictConfig:
        return compose_evaluate([*TINY_CAMERA, "progress=false", *overrides])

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


class EpisodeOptions:
    """The ``episodes`` config fields :func:`build_episodes` reads, with the defaults."""

    split = "test"
    ped_ids = None
    min_start_goal_m = 1.5
    max_episodes = None
    rate_hz = RATE_HZ
    preferred_speed_mps = None
    time_limit_factor = 2.0
    time_limit_extra_s = 5.0
    max_speed_mps = 2.0


def episodes_of(population: Sequence[PosedTrack]) -> list[EpisodeSpec]:
    return build_episodes("tiny", population, EpisodeOptions())[0]


@pytest.fixture
def rules() -> EpisodeRules:
    return EpisodeRules()
