"""Synthetic random-goal agents of a scene, as posed tracks (``agents=synthetic | mixed``).

The paper pre-trains on virtual agents walking to random goals on the real maps (Unity NavMesh
path finding + RVO avoidance); this builds the same from the ``synthetic`` settings
(:class:`~factory.config.SyntheticConfig`, ORCA's :class:`crowd.OrcaParams` inside it):
:class:`crowd.GridPlanner` for free space and global paths, :class:`crowd.OrcaSimulator` for
local avoidance, :class:`factory.synthetic.simulation.CrowdSimulation` for spawning and stopping.

What blocks walking is the scene's obstacle polygons plus the footprints of its authored boxes
(:func:`~factory.scene.geometry.walking_footprints`), for the planner and for ORCA alike; ORCA
also keeps the agents inside the map bounds. With ``agents=mixed`` the real pedestrians replay
their tracks and are ORCA neighbours that do not react; agents appear only within the replay's
frame span. The simulation runs once, in the calling (main) process, seeded by the run's ``seed``
and the scene name, so every worker renders the same population.

The result is rendered and stored exactly like real tracks: ``source="synthetic"``, the same
splits (:func:`~factory.sources.population.split_of`), keys ``<scene>_synthetic_<ped_id:06d>``,
positions on the 10 Hz grid and velocities by ``np.gradient`` of them (as for resampled real
tracks), outcome ``"goal"`` or ``"timeout"``.
"""

from __future__ import annotations

import logging
import zlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Final

import numpy as np

from common.errors import ConfigError
from crowd import GridPlanner, PlanningError
from factory.dataset.samples import sample_key
from factory.scene.geometry import walking_footprints
from factory.scene.load import Scene
from factory.sources.population import PosedTrack, pose_track, split_of
from factory.sources.tracks import Track
from factory.synthetic.simulation import CrowdSimulation
from factory.synthetic.spec import (
    AgentRecord,
    PopulationSpec,
    ReplayedCrowd,
    SimulationSummary,
    SpeedDistribution,
    check_population_spec,
)

if TYPE_CHECKING:
    from factory.config import SyntheticConfig
    from factory.render.humans import HumansConfig

log = logging.getLogger(__name__)

SOURCE: Final = "synthetic"  # Track.source of the generated agents (factory.dataset.samples schema)


def population_spec(syn: SyntheticConfig, rate_hz: float) -> PopulationSpec:
    """:class:`PopulationSpec` from the ``synthetic`` settings (checked, ConfigError naming the key)."""
    spec = PopulationSpec(
        trajectories=syn.trajectories,
        target_agents=syn.target_agents,
        min_start_goal_m=syn.min_start_goal_m,
        goal_radius_m=syn.goal_radius_m,
        timeout_s=syn.timeout_s,
        spawn_separation_m=syn.spawn_separation_m,
        spawn_tries=syn.spawn_tries,
        waypoint_reach_m=syn.waypoint_reach_m,
        max_speed_mps=syn.orca.max_speed_mps,
        speeds=SpeedDistribution(syn.speed_mean_mps, syn.speed_std_mps, syn.speed_min_mps, syn.speed_max_mps),
        dt_s=1.0 / rate_hz,
        lanes=syn.lanes,
        replan_after_s=syn.replan_after_s,
        replan_progress_m=syn.replan_progress_m,
        contact_tolerance_m=syn.contact_tolerance_m,
        radius_m=syn.orca.radius_m,
        push_every_s=syn.push_every_s,
        push_duration_s=syn.push_duration_s,
        push_angle_deg=syn.push_angle_deg,
    )
    check_population_spec(spec)
    return spec


def walking_obstacles(scene: Scene) -> list[np.ndarray]:
    """Everything that blocks walking: obstacle polygons and box footprints, (K, 2) metres each."""
    return list(scene.obstacles.polygons) + list(walking_footprints(scene.boxes))


def scene_planner(scene: Scene, syn: SyntheticConfig) -> GridPlanner:
    """The scene's global planner, keeping ``orca.radius_m + planner_clearance_margin_m`` clearance.

    Raises:
        ConfigError: the clearance leaves no free space.
    """
    radius_m, margin, resolution = syn.orca.radius_m, syn.planner_clearance_margin_m, syn.planner_resolution_m
    if margin < 0:
        raise ConfigError("synthetic.planner_clearance_margin_m", f"must be >= 0, got {margin}")
    if resolution <= 0:
        raise ConfigError("synthetic.planner_resolution_m", f"must be > 0, got {resolution}")
    try:
        return GridPlanner(walking_obstacles(scene), scene.obstacles.bounds_m, radius_m + margin, resolution)
    except PlanningError as exc:
        raise ConfigError("synthetic.planner_clearance_margin_m", f"scene {scene.name}: {exc}") from None


def simulation_seeds(seed: int, scene_name: str) -> tuple[np.random.Generator, int]:
    """(spawn/speed generator, ORCA noise seed) from the run seed and the scene name."""
    spawn, noise = np.random.SeedSequence([seed, zlib.crc32(scene_name.encode())]).spawn(2)
    return np.random.default_rng(spawn), int(noise.generate_state(1)[0])


def simulate_scene(
    syn: SyntheticConfig, scene: Scene, rate_hz: float, seed: int, replayed: Sequence[PosedTrack] = ()
) -> tuple[list[AgentRecord], SimulationSummary]:
    """Run the scene's synthetic population (no rendering).

    Args:
        syn: the ``synthetic`` settings.
        scene: the loaded scene.
        rate_hz: the frame grid (the run's ``rate_hz``).
        seed: the run's ``seed``.
        replayed: real pedestrians to replay among the agents (``agents=mixed``), or none.

    Raises:
        ConfigError: bad ``synthetic`` values, or a scene too small for them.
    """
    spec = population_spec(syn, rate_hz)
    planner = scene_planner(scene, syn)
    rng, noise_seed = simulation_seeds(seed, scene.name)
    crowd = ReplayedCrowd.from_tracks([p.track for p in replayed])
    sim = CrowdSimulation(spec, planner, walking_obstacles(scene), syn.orca, rng, noise_seed, crowd)
    try:
        records = sim.run()
    except PlanningError as exc:
        raise ConfigError("synthetic.min_start_goal_m", f"scene {scene.name}: {exc}") from None
    log.info("scene %s synthetic agents: %s", scene.name, sim.summary.text())
    if sim.summary.timed_out:
        log.warning("scene %s: %d of %d synthetic agents timed out before their goal",
                    scene.name, sim.summary.timed_out, sim.summary.agents)
    return records, sim.summary


def record_track(record: AgentRecord, rate_hz: float) -> Track:
    """An agent's record as a grid track (``source="synthetic"``, velocities by ``np.gradient``)."""
    return Track(
        ped_id=record.ped_id,
        times_s=record.frames / rate_hz,
        positions_m=record.positions_m,
        velocities_mps=np.gradient(record.positions_m, 1.0 / rate_hz, axis=0),
        goal_m=record.goal_m,
        source=SOURCE,
        frames=record.frames,
    )


def synthetic_population(
    syn: SyntheticConfig, humans: HumansConfig, scene: Scene, rate_hz: float, seed: int, test_fraction: float,
    replayed: Sequence[PosedTrack] = (),
) -> list[PosedTrack]:
    """The scene's synthetic agents, posed for rendering, in ``ped_id`` (spawn) order.

    Args:
        syn: the ``synthetic`` settings.
        humans: the ``humans`` settings (posing: gait, standing).
        scene: the loaded scene.
        rate_hz, seed, test_fraction: the run's frame grid, seed and split (as for real tracks).
        replayed: the posed real pedestrians with ``agents=mixed`` (empty for ``synthetic``).
    """
    records, _ = simulate_scene(syn, scene, rate_hz, seed, replayed)
    posed = []
    for record in records:
        track = record_track(record, rate_hz)
        split = split_of(scene.name, SOURCE, record.ped_id, seed, test_fraction)
        key = sample_key(scene.name, SOURCE, record.ped_id)
        posed.append(pose_track(key, track, humans, split, record.outcome))
    return posed
