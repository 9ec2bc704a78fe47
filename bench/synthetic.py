"""Synthetic-agent simulation alone (planning + ORCA stepping, no rendering), per scene.

What ``agents=synthetic`` runs in the factory's main process before rendering
(:func:`factory.synthetic.agents.simulate_scene`, default settings: ``factory.config.SyntheticConfig``),
timed from the loaded scene (the planner's grid is built inside the timing), with the
synthetic-agents issue's quality numbers computed as ``python -m factory.stats`` does, from the records.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import shapely

from bench.report import Section, table
from bench.workloads import compose_config
from common.paths import resolve_data_root
from common.schemas import to_typed
from factory.config import SyntheticConfig
from factory.render.humans import HumansConfig
from factory.stats import TrajectoryStats, compute_stats, quality_failures, trajectory_set
from factory.synthetic.agents import record_track, simulate_scene, walking_obstacles
from factory.synthetic.spec import SimulationSummary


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

    cfg = compose_config([f"+scene={scene_name}", "agents=synthetic", f"synthetic.trajectories={trajectories}"])
    scene = load_scene(cfg.scene, resolve_data_root(cfg.data_root))
    syn, rate_hz = to_typed(SyntheticConfig, cfg.synthetic, "synthetic"), float(cfg.rate_hz)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    records, summary = simulate_scene(syn, scene, rate_hz, int(cfg.seed))
    cpu_s, wall_s = time.process_time() - cpu0, time.perf_counter() - wall0
    blocked = shapely.union_all([shapely.Polygon(p) if len(p) >= 3 else shapely.LineString(p)
                                 for p in walking_obstacles(scene)])  # fmt: skip
    tracks = [record_track(r, rate_hz) for r in records]
    parts = [(t.frames, t.positions_m, t.velocities_mps, r.outcome) for t, r in zip(tracks, records)]
    humans = to_typed(HumansConfig, cfg.humans, "humans")
    stats = compute_stats(trajectory_set(scene_name, "synthetic", parts, blocked, humans, rate_hz))
    return SceneRun(scene_name, cpu_s, wall_s, summary, stats, tuple(quality_failures(scene_name, stats)))


def synthetic_section(scenes: Sequence[str], trajectories: int) -> Section:
    """One row per scene and a total row."""
    runs = [simulate(name, trajectories) for name in scenes]
    rows = [_row(r.scene, [r]) for r in runs] + ([_row("total", runs)] if len(runs) > 1 else [])
    body = [f"`simulate_scene` of {trajectories} trajectories per scene (default settings "
            "`factory.config.SyntheticConfig`, "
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
