"""Synthetic-agent simulation alone (planning + ORCA stepping, no rendering), per scene.

What ``agents=synthetic`` runs in the factory's main process before rendering
(:func:`factory.synthetic.agents.simulate_scene`, default ``conf/synthetic/default.yaml``), timed from
the loaded scene (the planner's grid is built inside the timing), with the synthetic-agents
issue's quality numbers computed as ``python -m factory.stats`` does, from the records.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from omegaconf import open_dict

from bench.report import Section, table
from bench.workloads import compose_config
from common.paths import resolve_data_root
from factory.stats import TrajectorySet, TrajectoryStats, compute_stats, quality_failures
from factory.synthetic.agents import record_track, simulate_scene, walking_obstacles
from factory.synthetic.spec import AgentRecord, SimulationSummary


@dataclass(frozen=True)
class SceneRun:
    """One scene's simulation: CPU and wall seconds (this process), what it did, its quality."""

    scene: str
    cpu_s: float
    wall_s: float
    summary: SimulationSummary
    stats: TrajectoryStats
    failures: tuple[str, ...]


def simulate(scene_name: str, trajectories: int) -> SceneRun:
    """Simulate ``trajectories`` agents on a scene with the default synthetic config."""
    from factory.scene.load import load_scene

    cfg = compose_config([f"+scene={scene_name}", f"synthetic.trajectories={trajectories}"])
    with open_dict(cfg):
        cfg.agents = "synthetic"
    scene = load_scene(cfg.scene, resolve_data_root(cfg.data_root))
    cpu0, wall0 = time.process_time(), time.perf_counter()
    records, summary = simulate_scene(cfg, scene)
    cpu_s, wall_s = time.process_time() - cpu0, time.perf_counter() - wall0
    blocked = shapely.union_all([shapely.Polygon(p) if len(p) >= 3 else shapely.LineString(p)
                                 for p in walking_obstacles(scene)])  # fmt: skip
    stats = compute_stats(_trajectory_set(scene_name, records, blocked, cfg))
    return SceneRun(scene_name, cpu_s, wall_s, summary, stats, tuple(quality_failures(scene_name, stats)))


def _trajectory_set(label: str, records: Sequence[AgentRecord], blocked: shapely.Geometry, cfg) -> TrajectorySet:
    tracks = [record_track(r, cfg.rate_hz) for r in records]
    return TrajectorySet(
        label=label, source="synthetic",
        frames=np.concatenate([t.frames for t in tracks]).astype(np.int64),
        xy_m=np.vstack([t.positions_m for t in tracks]), vel_mps=np.vstack([t.velocities_mps for t in tracks]),
        starts=np.concatenate([[0], np.cumsum([len(t.frames) for t in tracks])]).astype(np.int64),
        outcomes=tuple(r.outcome for r in records), blocked=blocked, radius_m=float(cfg.humans.body_radius_m),
        standing_speed_mps=float(cfg.humans.standing_speed_mps), rate_hz=float(cfg.rate_hz),
    )  # fmt: skip


def synthetic_section(scenes: Sequence[str], trajectories: int) -> Section:
    """One row per scene and a total row."""
    runs = [simulate(name, trajectories) for name in scenes]
    rows = [_row(r.scene, [r]) for r in runs] + ([_row("total", runs)] if len(runs) > 1 else [])
    body = [f"`simulate_scene` of {trajectories} trajectories per scene (default `conf/synthetic/default.yaml`, "
            "seed 0, one process, no rendering); CPU s = `time.process_time`; planning and ORCA are the "
            "simulation's own wall-clock split (sampling + global paths + replans, ORCA velocity calls).", ""]
    body += table(["scene", "trajectories", "frames", "agent-frames", "CPU s", "wall s", "planning s", "ORCA s",
                   "goal reached %", "frames in obstacles", "min pair distance m"], rows)  # fmt: skip
    failures = [f for r in runs for f in r.failures]
    body += ["", "Quality bar (>= 99 % at the goal, no frame inside an obstacle, no pair closer than 2 radius - 1 cm): "
             + ("met." if not failures else "MISSED: " + "; ".join(failures))]
    return Section("synthetic", "Synthetic agents: simulation alone (planning + ORCA)", tuple(body))


def _row(label: str, runs: Sequence[SceneRun]) -> list[object]:
    s = [r.summary for r in runs]
    goals = sum(x.reached_goal for x in s)
    closest = [r.stats.min_pair_distance_m for r in runs if r.stats.min_pair_distance_m is not None]
    return [label, sum(x.agents for x in s), sum(x.frames for x in s), sum(x.agent_frames for x in s),
            sum(r.cpu_s for r in runs), sum(r.wall_s for r in runs), sum(x.plan_s for x in s),
            sum(x.orca_s for x in s), f"{100.0 * goals / max(1, sum(x.agents for x in s)):.2f}",
            sum(r.stats.inside_obstacle_frames for r in runs), f"{min(closest, default=float('nan')):.4f}"]  # fmt: skip
