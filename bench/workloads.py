"""The frames the benchmarks render: a slice of the Hotel replay and a dense synthetic crowd.

A :class:`Workload` is what a factory worker gets (a :class:`~factory.run.render_unit.WorldSpec`
and work units), so every benchmark mode renders exactly the same views.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Final

import numpy as np
from omegaconf import DictConfig

from common import paths
from common.paths import resolve_data_root
from common.schemas import to_typed
from factory.config import register_configs
from factory.dataset.samples import sample_key
from factory.render.humans import HumansConfig
from factory.run.render_unit import WorldSpec
from factory.run.units import WorkUnit, plan_units
from factory.scene.map_urdf import build_map_urdf, ground_plane_urdf
from factory.scene.obstacles import ObstacleMap
from factory.sources.population import pose_track
from factory.sources.tracks import Track

CROWD_SEED: Final = 20240607  # any fixed seed: the crowd must be the same in every run
CROWD_SPEED_MPS: Final = (0.8, 1.6)  # walking speeds drawn uniformly (typical pedestrian range)


@dataclass(frozen=True)
class Workload:
    """Attributes:
    name: label in the report.
    spec: the world every mode renders.
    units: the work units rendered (their frames are "the same frames" of every mode).
    description: one line for the report.
    """

    name: str
    spec: WorldSpec
    units: tuple[WorkUnit, ...]
    description: str

    @property
    def frames(self) -> int:
        return sum(u.n_frames for u in self.units)


def compose_config(overrides: Sequence[str]) -> DictConfig:
    """The real ``conf/factory.yaml`` with command-line style overrides."""
    register_configs()
    return paths.compose_config("factory", overrides)


def scene_replay(scene_name: str, units: int | None, camera: Sequence[str] = (), shortest: bool = False) -> Workload:
    """``units`` work units spread evenly over a scene's replay (all of them if None).

    Args:
        scene_name: ``hotel``, ``eth``, ``zara01``.
        units: how many of the scene's units to render.
        camera: extra overrides, e.g. ``["camera.width_px=64", "camera.height_px=48"]``.
        shortest: one pedestrian per unit, the ``units`` shortest tracks (smoke tests).
    """
    from factory.run.pipeline import build_population
    from factory.scene.load import load_scene

    cfg = compose_config([f"+scene={scene_name}", *camera, *(["unit_size=1"] if shortest else [])])
    scene = load_scene(cfg.scene, resolve_data_root(cfg.data_root))
    population, recorded, _ = build_population(cfg, scene)
    planned = plan_units(recorded, cfg.unit_size)
    if shortest:
        planned = sorted(planned, key=lambda u: (u.n_frames, u.index))[: units or 1]
    elif units is not None and units < len(planned):
        planned = [planned[i] for i in np.unique(np.linspace(0, len(planned) - 1, units).round().astype(int))]
    planned = [replace(u, index=k) for k, u in enumerate(planned)]
    spec = WorldSpec.from_config(cfg, scene.name, scene.map_urdf, scene.ground_urdf, population)
    share = "all units" if units is None else f"{len(planned)} of its units"
    text = f"{scene.name} replay, {share} ({cfg.unit_size} pedestrians each), everyone present in the world"
    return Workload(f"{scene.name} replay", spec, tuple(planned), text)


def dense_crowd(agents: int, frames: int, viewers: int, side_m: float, camera: Sequence[str] = ()) -> Workload:
    """Straight-line walkers bouncing inside an open square (ground only, no obstacles).

    Args:
        agents: walkers in the square, all present at every frame.
        frames: frames at the config's ``rate_hz``.
        viewers: walkers whose eyes are rendered (the first ones), in units of ``unit_size``.
        side_m: side of the square, metres.
        camera: extra config overrides.
    """
    cfg = compose_config(["+scene=hotel", *camera])  # any scene: only the camera/humans/writer nodes are used
    rng, humans = np.random.default_rng(CROWD_SEED), to_typed(HumansConfig, cfg.humans, "humans")
    times_s = np.arange(frames) / cfg.rate_hz
    population = []
    for i in range(agents):
        start = rng.uniform(0.0, side_m, 2)
        heading = rng.uniform(-math.pi, math.pi)
        velocity = rng.uniform(*CROWD_SPEED_MPS) * np.array([math.cos(heading), math.sin(heading)])
        positions, velocities = _bounce(start + times_s[:, None] * velocity, velocity, side_m)
        track = Track(i, times_s, positions, velocities, positions[-1], source="synthetic", frames=np.arange(frames))
        population.append(pose_track(sample_key("crowd", "synthetic", i), track, humans, "train", outcome="timeout"))
    cache = _crowd_cache()
    bounds = (0.0, side_m, 0.0, side_m)
    map_urdf = build_map_urdf(ObstacleMap(polygons=(), bounds_m=bounds), (), 1.0, cache)
    spec = WorldSpec.from_config(cfg, "crowd", map_urdf, ground_plane_urdf(bounds, cache), population)
    units = plan_units(population[:viewers], cfg.unit_size)
    text = f"{agents} straight-line walkers in an open {side_m:g} m square, {frames} frames, {viewers} viewers"
    return Workload("dense crowd", spec, tuple(units), text)


def mean_in_view(workload: Workload, samples: int = 200) -> float:
    """Mean number of other pedestrians inside a viewer's frustum and range (sampled views)."""
    spec, cam = workload.spec, workload.spec.camera
    tan_half = math.tan(math.radians(cam.hfov_deg) / 2.0)
    first = np.array([t.first_frame for t in spec.population])
    last = np.array([t.last_frame for t in spec.population])
    counts = []
    rng = np.random.default_rng(0)
    viewers = [spec.by_key[k] for u in workload.units for k in u.keys]
    for posed in rng.choice(viewers, size=min(samples, len(viewers) * 4)):
        frame = int(rng.integers(posed.first_frame, posed.last_frame + 1))
        i = frame - posed.first_frame
        present = [t for t, a, b in zip(spec.population, first, last) if a <= frame <= b and t is not posed]
        if not present:
            counts.append(0)
            continue
        xy = np.array([t.track.positions_m[frame - t.first_frame] for t in present]) - posed.track.positions_m[i]
        h = posed.headings_rad[i]
        fwd = xy[:, 0] * math.cos(h) + xy[:, 1] * math.sin(h)
        left = xy[:, 1] * math.cos(h) - xy[:, 0] * math.sin(h)
        counts.append(int(((fwd > 0) & (fwd <= cam.max_range_m) & (np.abs(left) <= fwd * tan_half)).sum()))
    return float(np.mean(counts)) if counts else 0.0


def _bounce(unfolded_m: np.ndarray, velocity_mps: np.ndarray, side_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Fold free straight-line positions (N, 2) into [0, side] by mirror reflection; (positions, velocities)."""
    period = 2.0 * side_m
    phase = np.mod(unfolded_m, period)
    positions = np.where(phase <= side_m, phase, period - phase)
    velocities = np.where(phase <= side_m, 1.0, -1.0) * velocity_mps
    return positions, velocities


def _crowd_cache() -> Path:
    from common.paths import cache_dir

    return cache_dir() / "bench"
