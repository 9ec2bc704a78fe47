"""Inputs and outputs of the synthetic crowd simulation (:mod:`factory.synthetic.simulation`).

:class:`PopulationSpec` (with its :class:`SpeedDistribution`) says how many agents walk, where
to and for how long; :class:`ReplayedCrowd` holds the real pedestrians replayed among them;
:class:`AgentRecord` is one simulated agent and :class:`SimulationSummary` what a run did.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from scipy.special import ndtr, ndtri

from common.errors import ConfigError
from factory.sources.tracks import Track

GOAL: Final = "goal"
TIMEOUT: Final = "timeout"


@dataclass(frozen=True)
class SpeedDistribution:
    """Normal distribution of preferred walking speeds truncated to ``[min_mps, max_mps]``."""

    mean_mps: float
    std_mps: float
    min_mps: float
    max_mps: float

    def sample(self, rng: np.random.Generator, n: int = 1) -> np.ndarray:
        """(n,) float64 speeds, m/s, by inverse CDF (one uniform draw per speed, no rejection)."""
        u = rng.uniform(size=n)
        if self.std_mps == 0:
            return np.full(n, min(max(self.mean_mps, self.min_mps), self.max_mps))
        lo = ndtr((self.min_mps - self.mean_mps) / self.std_mps)
        hi = ndtr((self.max_mps - self.mean_mps) / self.std_mps)
        speeds = self.mean_mps + self.std_mps * ndtri(lo + u * (hi - lo))
        return np.clip(speeds, self.min_mps, self.max_mps)  # round-off at the tails only


@dataclass(frozen=True)
class PopulationSpec:
    """How many agents, where they go and when they stop (see the module docstring).

    Built from the ``synthetic`` settings by :func:`factory.synthetic.agents.population_spec` (the
    defaults are :class:`factory.config.SyntheticConfig`'s).

    Attributes:
        trajectories: agents to spawn in total.
        target_agents: agents kept walking at once (while more are to be spawned).
        min_start_goal_m: smallest straight distance from start to goal, metres.
        goal_radius_m: an agent this close to its goal has arrived, metres.
        timeout_s: an agent still walking this long after it appeared stops, seconds.
        spawn_separation_m: smallest centre distance from a new start to anyone present, metres.
        spawn_tries: start/goal draws per free slot and frame before waiting for the next frame.
        waypoint_reach_m: an intermediate waypoint counts as passed within this distance, metres.
        max_speed_mps: ORCA speed limit of every agent, m/s.
        speeds: preferred-speed distribution.
        dt_s: frame length, seconds.
        lanes: at most this many independent crowds simulated side by side and laid end to end in
            time (speed; see :mod:`factory.synthetic.simulation` for how many are used).
        replan_after_s: an agent that moved less than ``replan_progress_m`` in this long gets a new
            global path from where it is (pushed off its path behind an obstacle, say).
        replan_progress_m: see ``replan_after_s``, metres.
        contact_tolerance_m: a step that would bring an agent closer than 2 radius minus this to
            another agent or a replayed pedestrian, and closer than before, is cancelled for it
            (ORCA's infeasible fallback can let agents overlap), metres.
        radius_m: body radius of agents and replayed pedestrians, metres.
        push_every_s: mean time between two pushes of one agent, seconds (0: never pushed). A push turns
            the agent's preferred velocity by ``U(1/2, 1) * push_angle_deg`` to the left or right for
            ``push_duration_s``; ORCA then steers as always, so a push never walks anyone into an obstacle
            or another agent (DART-style noise: the recorded tracks show walkers leaving their line and
            coming back to it).
        push_duration_s: how long a push lasts, seconds.
        push_angle_deg: the largest turn of a push, degrees.
    """

    trajectories: int
    target_agents: int
    min_start_goal_m: float
    goal_radius_m: float
    timeout_s: float
    spawn_separation_m: float
    spawn_tries: int
    waypoint_reach_m: float
    max_speed_mps: float
    speeds: SpeedDistribution
    dt_s: float
    lanes: int
    replan_after_s: float
    replan_progress_m: float
    contact_tolerance_m: float
    radius_m: float
    push_every_s: float = 0.0
    push_duration_s: float = 0.5
    push_angle_deg: float = 60.0

    @property
    def push_probability(self) -> float:
        """Chance that an agent not being pushed starts a push at a frame (0 without pushes)."""
        return 0.0 if self.push_every_s == 0 else -math.expm1(-self.dt_s / self.push_every_s)

    @property
    def push_frames(self) -> int:
        return max(1, round(self.push_duration_s / self.dt_s))

    @property
    def timeout_frames(self) -> int:
        return max(1, round(self.timeout_s / self.dt_s))

    @property
    def replan_frames(self) -> int:
        return max(1, round(self.replan_after_s / self.dt_s))


@dataclass(frozen=True)
class ReplayedCrowd:
    """Replayed (real) pedestrians by frame: seen and avoided by the agents, never steered.

    Attributes:
        frames: (M,) int64 frame of each sample, ascending.
        positions_m: (M, 2) float64 world metres.
        velocities_mps: (M, 2) float64 world m/s.
    """

    frames: np.ndarray
    positions_m: np.ndarray
    velocities_mps: np.ndarray

    @classmethod
    def from_tracks(cls, tracks: Sequence[Track]) -> ReplayedCrowd:
        """Stack resampled tracks (``frames`` set) into one frame-sorted table."""
        if not tracks:
            return cls(np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2)))
        frames = np.concatenate([t.frames for t in tracks]).astype(np.int64)
        order = np.argsort(frames, kind="stable")
        pos = np.concatenate([t.positions_m for t in tracks])[order]
        vel = np.concatenate([t.velocities_mps for t in tracks])[order]
        return cls(frames[order], pos, vel)

    @property
    def first_frame(self) -> int | None:
        return int(self.frames[0]) if len(self.frames) else None

    @property
    def last_frame(self) -> int | None:
        return int(self.frames[-1]) if len(self.frames) else None

    def at(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """(R, 2) positions (metres) and (R, 2) velocities (m/s) of everyone present at ``frame``."""
        lo, hi = np.searchsorted(self.frames, [frame, frame + 1])
        return self.positions_m[lo:hi], self.velocities_mps[lo:hi]


@dataclass(frozen=True)
class AgentRecord:
    """One simulated agent, from its appearance to its goal or timeout.

    Attributes:
        ped_id: from 0, in order of appearance (over the laid-out timeline).
        frames: (N,) int64 consecutive frames, N >= 2.
        positions_m: (N, 2) float64 world metres at those frames.
        goal_m: (2,) float64 the goal it walked to.
        waypoints_m: (K, 2) float64 its global path (start first, goal last).
        preferred_speed_mps: its preferred walking speed.
        outcome: ``"goal"`` or ``"timeout"``.
    """

    ped_id: int
    frames: np.ndarray
    positions_m: np.ndarray
    goal_m: np.ndarray
    waypoints_m: np.ndarray
    preferred_speed_mps: float
    outcome: str


@dataclass
class SimulationSummary:
    """What a simulation did (logged; the tests check the distances).

    Attributes:
        agents, reached_goal, timed_out: agents spawned, arrived and timed out.
        frames: frames of the laid-out timeline; agent_frames: sum over frames of agents walking;
            orca_steps: ORCA calls (one per frame of the simulation, all lanes at once).
        min_agent_distance_m: smallest centre distance between two agents at any frame (inf if
            never two at once).
        min_replayed_distance_m: smallest centre distance between an agent and a replayed
            pedestrian at any frame (inf without replay).
        replans: global paths planned again for stuck agents.
        held: agent-steps cancelled by the contact guard.
        pushes: pushes started (``PopulationSpec.push_every_s``).
        plan_s, orca_s, wall_s: seconds spent sampling and planning, in ORCA, and in total.

    Distances are centre to centre, over every recorded frame, between agents of one lane.
    """

    agents: int = 0
    reached_goal: int = 0
    timed_out: int = 0
    frames: int = 0
    agent_frames: int = 0
    orca_steps: int = 0
    replans: int = 0
    held: int = 0
    pushes: int = 0
    min_agent_distance_m: float = math.inf
    min_replayed_distance_m: float = math.inf
    plan_s: float = 0.0
    orca_s: float = 0.0
    wall_s: float = 0.0

    def text(self) -> str:
        return (
            f"{self.agents} agents ({self.reached_goal} reached the goal, {self.timed_out} timed out), "
            f"{self.frames} frames, {self.agent_frames} agent-frames, {self.orca_steps} ORCA steps, "
            f"{self.replans} replans, {self.held} held steps, {self.pushes} pushes in {self.wall_s:.1f} s "
            f"(planning {self.plan_s:.1f} s, ORCA {self.orca_s:.1f} s); min distance between agents "
            f"{self.min_agent_distance_m:.3f} m, to replayed pedestrians {self.min_replayed_distance_m:.3f} m"
        )


def check_population_spec(spec: PopulationSpec, key_prefix: str = "synthetic") -> None:
    """Raise :class:`ConfigError` naming the first bad value of ``spec``."""
    s, speeds = spec, spec.speeds
    checks = (
        (s.trajectories >= 1, "trajectories", ">= 1", s.trajectories),
        (s.target_agents >= 1, "target_agents", ">= 1", s.target_agents),
        (s.min_start_goal_m >= 0, "min_start_goal_m", ">= 0", s.min_start_goal_m),
        (s.goal_radius_m > 0, "goal_radius_m", "> 0", s.goal_radius_m),
        (s.timeout_s > 0, "timeout_s", "> 0", s.timeout_s),
        (s.spawn_separation_m >= 0, "spawn_separation_m", ">= 0", s.spawn_separation_m),
        (s.spawn_tries >= 1, "spawn_tries", ">= 1", s.spawn_tries),
        (s.waypoint_reach_m > 0, "waypoint_reach_m", "> 0", s.waypoint_reach_m),
        (s.lanes >= 1, "lanes", ">= 1", s.lanes),
        (s.replan_after_s > 0, "replan_after_s", "> 0", s.replan_after_s),
        (s.replan_progress_m >= 0, "replan_progress_m", ">= 0", s.replan_progress_m),
        (0 <= s.contact_tolerance_m < 2 * s.radius_m, "contact_tolerance_m", "in [0, 2 * orca.radius_m)",
         s.contact_tolerance_m),
        (s.push_every_s >= 0, "push_every_s", ">= 0 (0 = no pushes)", s.push_every_s),
        (s.push_duration_s > 0, "push_duration_s", "> 0", s.push_duration_s),
        (0 <= s.push_angle_deg <= 180, "push_angle_deg", "in [0, 180]", s.push_angle_deg),
        (speeds.std_mps >= 0, "speed_std_mps", ">= 0", speeds.std_mps),
        (0 < speeds.min_mps <= speeds.max_mps, "speed_min_mps", f"in (0, speed_max_mps = {speeds.max_mps}]",
         speeds.min_mps),
        (speeds.max_mps <= s.max_speed_mps, "speed_max_mps", f"<= orca.max_speed_mps ({s.max_speed_mps})",
         speeds.max_mps),
    )
    for ok, key, wanted, value in checks:
        if not ok:
            raise ConfigError(f"{key_prefix}.{key}", f"must be {wanted}, got {value}")
