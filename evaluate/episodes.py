"""Episodes from the factory's split, the replayed crowd, and the 10 Hz closed loop.

One episode per pedestrian of the chosen split (default ``test``, as the dataset's factory run drew
it: :mod:`evaluate.datasets`): the evaluated agent replaces that pedestrian. It starts at the pedestrian's first position, heading
and velocity, at its first frame on the replay grid (``frames / rate_hz``); its goal is the last
observed position. Everyone else replays ground truth (non-reactive), exactly as the factory
poses them. At every step ``k`` (time ``(first_frame + k) / rate_hz``):

1. the crowd present at that frame is posed in the PyBullet world together with the agent's own
   animated body (when a world is used), and the agent's depth view is rendered with its own
   body hidden (for depth policies, and for the steps of a recorded video);
2. every measure sees the state (agent position, crowd);
3. the episode ends (:meth:`~evaluate.types.EpisodeRules.end_reason`): on entering the goal
   circle (``success_radius_m``) when ``end_on_success``; otherwise on coming within ``arrival_radius_m`` of the goal
   (``arrived``) or, inside the goal circle, on moving away from the goal again (``passed``: the
   closest approach is behind, so the FDE measures how precisely the goal was reached); at the
   latest at the time limit ``time_limit_factor x GT duration + time_limit_extra_s``;
4. otherwise the policy returns a velocity, capped at ``max_speed_mps`` (the ground-truth replay
   is not capped: BIWI has annotation jumps up to 5.5 m/s), and the agent moves ``v dt``; its
   heading follows its velocity (held while slower than ``humans.standing_speed_mps``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from omegaconf import DictConfig

from common.geometry import walking_pace_mps
from evaluate.driver_noise import DriverNoise
from evaluate.metrics import Measure
from evaluate.policies.base import Policy
from evaluate.replay import CrowdReplay
from evaluate.types import CrowdFrame, EpisodeRecord, EpisodeRules, EpisodeSpec, Observation, StepState
from factory.render.camera import depth_to_mm
from factory.render.humans import gait_phase_rad
from factory.render.world import HumanPose, World
from factory.sources.population import PosedTrack, gait_offset_rad

AGENT_KEY: Final = "__evaluated_agent__"  # the agent's body key in the World (no sample key has "__")


def episode_rules(cfg: DictConfig) -> EpisodeRules:
    """The rules of a composed evaluate config (``episodes`` and ``humans``)."""
    ep = cfg.episodes
    return EpisodeRules(
        success_radius_m=ep.success_radius_m, end_on_success=ep.end_on_success, arrival_radius_m=ep.arrival_radius_m,
        max_speed_mps=ep.max_speed_mps, standing_speed_mps=cfg.humans.standing_speed_mps,
        stride_length_m=cfg.humans.stride_length_m,
    )


def build_episodes(
    scene: str, population: Sequence[PosedTrack], ep_cfg: DictConfig, first_index: int = 0
) -> tuple[list[EpisodeSpec], dict[str, int]]:
    """Episodes of one scene: its pedestrians of ``ep_cfg.split``, by ped id.

    Args:
        scene: scene name.
        population: everyone in the scene (the dataset's real posed tracks, :mod:`evaluate.datasets`).
        ep_cfg: the ``episodes`` config node.
        first_index: index of the first episode (episodes of several scenes are numbered on).

    Returns:
        (episodes, skipped reason -> count); ``near_goal``: the start is within
        ``min_start_goal_m`` of the goal.
    """
    chosen = sorted((p for p in population if p.split == ep_cfg.split), key=lambda p: p.track.ped_id)
    if ep_cfg.ped_ids is not None:
        wanted = set(ep_cfg.ped_ids)
        chosen = [p for p in chosen if p.track.ped_id in wanted]
    episodes: list[EpisodeSpec] = []
    skipped = {"near_goal": 0}
    for posed in chosen:
        track = posed.track
        if np.hypot(*(track.goal_m - track.positions_m[0])) < ep_cfg.min_start_goal_m:
            skipped["near_goal"] += 1
            continue
        if ep_cfg.max_episodes is not None and len(episodes) >= ep_cfg.max_episodes:
            break
        duration_s = (len(track) - 1) / ep_cfg.rate_hz
        mean_speed = walking_pace_mps(track.positions_m, ep_cfg.rate_hz)
        speed = ep_cfg.preferred_speed_mps or mean_speed
        episodes.append(
            EpisodeSpec(
                index=first_index + len(episodes), scene=scene, key=posed.key, ped_id=int(track.ped_id),
                group_id=int(track.group_id), first_frame=posed.first_frame, rate_hz=float(ep_cfg.rate_hz),
                gt_positions_m=track.positions_m, gt_velocities_mps=track.velocities_mps,
                gt_headings_rad=posed.headings_rad, goal_m=np.asarray(track.goal_m, float),
                time_limit_s=ep_cfg.time_limit_factor * duration_s + ep_cfg.time_limit_extra_s,
                preferred_speed_mps=min(float(speed), float(ep_cfg.max_speed_mps)),
            )
        )
    return episodes, skipped


@dataclass
class _Agent:
    """The evaluated agent's kinematic state."""

    position_m: np.ndarray
    velocity_mps: np.ndarray
    heading_rad: float
    walked_m: float = 0.0

    def pose(self, rules: EpisodeRules, gait_offset: float) -> HumanPose:
        speed = float(np.hypot(*self.velocity_mps))
        phase = float(np.mod(gait_offset + gait_phase_rad(self.walked_m, rules.stride_length_m), 2 * math.pi))
        return HumanPose(float(self.position_m[0]), float(self.position_m[1]), self.heading_rad, phase,
                         speed >= rules.standing_speed_mps)

    def advance(self, velocity_mps: np.ndarray, dt_s: float, rules: EpisodeRules) -> None:
        self.velocity_mps = velocity_mps
        self.position_m = self.position_m + velocity_mps * dt_s
        speed = float(np.hypot(*velocity_mps))
        self.walked_m += speed * dt_s
        if speed >= rules.standing_speed_mps:
            self.heading_rad = math.atan2(float(velocity_mps[1]), float(velocity_mps[0]))


def cap_speed(velocity_mps: np.ndarray, max_speed_mps: float) -> np.ndarray:
    """(2,) velocity scaled down to at most ``max_speed_mps`` (direction kept); NaN -> 0."""
    v = np.nan_to_num(np.asarray(velocity_mps, float).reshape(2))
    speed = float(np.hypot(*v))
    return v * (max_speed_mps / speed) if speed > max_speed_mps else v


def run_episode(
    spec: EpisodeSpec,
    policy: Policy,
    replay: CrowdReplay,
    rules: EpisodeRules,
    measures: Mapping[str, Measure],
    world: World | None = None,
    video_every: int = 0,
    keep_depth: bool = False,
    label_policy: Policy | None = None,
    driver_noise: DriverNoise | None = None,
) -> EpisodeRecord:
    """Run one policy on one episode (see the module docstring).

    Args:
        spec: the episode.
        policy: the policy (reset here).
        replay: the scene's ground-truth crowd.
        rules: ending and motion rules.
        measures: name -> measure (reset and updated here).
        world: the scene's PyBullet world; required when the policy needs depth or a video is
            recorded; the agent's body is placed in it at every step.
        video_every: record the depth view every this many steps (0 = no video).
        keep_depth: render the depth view at every step and keep it (``EpisodeRecord.depth_mm``,
            :mod:`evaluate.rollouts`), whatever the policy needs.
        label_policy: a second policy (reset here) asked at every step what it would do in the agent's state,
            capped as the agent's; its answers are ``EpisodeRecord.label_velocities_mps`` (DAgger-style labels).
        driver_noise: noise added to the policy's velocity before the agent moves (the sum capped at
            ``rules.max_speed_mps``; :mod:`evaluate.driver_noise`); without a ``label_policy`` the policy's
            clean velocity at each step is the label (DART).

    Returns:
        The record, with every measure's result merged into ``metrics``.
    """
    if (policy.needs_depth or video_every or keep_depth) and world is None:
        raise ValueError(f"policy {policy.label}: depth views need a World")
    cpu0, wall0 = time.process_time(), time.perf_counter()
    policy.reset(spec)
    if label_policy is not None:
        label_policy.reset(spec)
    for measure in measures.values():
        measure.reset(spec)
    agent = _Agent(spec.gt_positions_m[0].copy(), spec.gt_velocities_mps[0].copy(), float(spec.gt_headings_rad[0]))
    trace = _Trace(gait_offset_rad(spec.key), world.camera.max_range_m if world is not None else 0.0)
    noise = driver_noise.process(spec.key, spec.dt_s) if driver_noise is not None else None
    step = 0
    while True:
        crowd = replay.at(spec.first_frame + step, exclude=spec.key)
        recording = video_every > 0 and step % video_every == 0
        depth = _depth_view(world, crowd, agent, rules, trace.gait_offset, policy.needs_depth or recording or keep_depth)
        state = StepState(step, step * spec.dt_s, agent.position_m.copy(), crowd, agent.heading_rad)
        for measure in measures.values():
            measure.update(state)
        trace.add(step, agent, depth if recording else None, depth if keep_depth else None)
        command = None
        if label_policy is not None:
            trace.labels.append(_act(label_policy, spec, step, agent, crowd, depth, rules))
        elif noise is not None:  # DART: the driver's own clean choice is the label, the last step's too
            command = _act(policy, spec, step, agent, crowd, depth, rules)
            trace.labels.append(command)
        reason = rules.end_reason(spec, step, agent.position_m, trace.positions[-2] if step else None)
        if reason is not None:
            break
        if command is None:
            command = _act(policy, spec, step, agent, crowd, depth, rules)
        if noise is not None:
            command = cap_speed(command + noise.sample(), rules.max_speed_mps)
        agent.advance(command, spec.dt_s, rules)
        step += 1
    metrics: dict[str, float] = {}
    for measure in measures.values():
        metrics.update(measure.result())
    return trace.record(policy.label, spec.index, reason, metrics, time.process_time() - cpu0,
                        time.perf_counter() - wall0)


@dataclass
class _Trace:
    """What an episode leaves behind: positions, headings and the recorded depth frames."""

    gait_offset: float
    max_range_m: float  # the camera's (0 without a world)
    positions: list[np.ndarray] = field(default_factory=list)
    headings: list[float] = field(default_factory=list)
    video_steps: list[int] = field(default_factory=list)
    video_depth: list[np.ndarray] = field(default_factory=list)
    depth_mm: list[np.ndarray] = field(default_factory=list)
    labels: list[np.ndarray] = field(default_factory=list)  # the label policy's velocity at each step

    def add(self, step: int, agent: _Agent, video_m: np.ndarray | None, kept_m: np.ndarray | None) -> None:
        """Record step ``step``; ``video_m`` / ``kept_m``: its (H, W) depth, metres, for the video / kept."""
        self.positions.append(agent.position_m.copy())
        self.headings.append(agent.heading_rad)
        if video_m is not None:
            self.video_steps.append(step)
            self.video_depth.append(_depth_to_uint8(video_m, self.max_range_m))
        if kept_m is not None:
            self.depth_mm.append(depth_to_mm(kept_m, self.max_range_m))

    def record(self, label: str, index: int, end: str, metrics: dict[str, float], cpu_s: float,
               wall_s: float) -> EpisodeRecord:
        return EpisodeRecord(
            policy=label, episode=index, positions_m=np.array(self.positions), headings_rad=np.array(self.headings),
            end=end, metrics=metrics, video_steps=np.array(self.video_steps, np.int64),
            video_depth=np.stack(self.video_depth) if self.video_depth else np.zeros((0, 0, 0), np.uint8),
            cpu_s=cpu_s, wall_s=wall_s,
            depth_mm=np.stack(self.depth_mm) if self.depth_mm else np.zeros((0, 0, 0), np.uint16),
            label_velocities_mps=np.array(self.labels).reshape(-1, 2),
        )


def _act(policy: Policy, spec: EpisodeSpec, step: int, agent: _Agent, crowd: CrowdFrame, depth_m: np.ndarray | None,
         rules: EpisodeRules) -> np.ndarray:
    """The (2,) velocity ``policy`` chooses in the agent's state, capped when the policy is."""
    velocity = np.asarray(policy.act(_observation(spec, step, agent, crowd, depth_m, policy)), float).reshape(2)
    return cap_speed(velocity, rules.max_speed_mps) if policy.capped else velocity


def _observation(
    spec: EpisodeSpec, step: int, agent: _Agent, crowd: CrowdFrame, depth_m: np.ndarray | None, policy: Policy
) -> Observation:
    return Observation(
        step=step, t_s=step * spec.dt_s, dt_s=spec.dt_s, position_m=agent.position_m.copy(),
        velocity_mps=agent.velocity_mps.copy(), heading_rad=agent.heading_rad, goal_m=spec.goal_m,
        others_xy_m=crowd.positions_m, others_velocity_mps=crowd.velocities_mps, others_group=crowd.group_ids,
        group_id=spec.group_id, depth_m=depth_m if policy.needs_depth else None,
    )


def _depth_view(
    world: World | None, crowd: CrowdFrame, agent: _Agent, rules: EpisodeRules, gait_offset: float, render: bool
) -> np.ndarray | None:
    """Pose everyone (agent included) and, if asked, render the agent's (H, W) depth, metres."""
    if world is None:
        return None
    poses = crowd.poses()
    poses[AGENT_KEY] = agent.pose(rules, gait_offset)
    world.set_humans(poses)
    if not render:
        return None
    x, y = agent.position_m
    return world.render_depth_m_at(float(x), float(y), agent.heading_rad, hide_key=AGENT_KEY)


def _depth_to_uint8(depth_m: np.ndarray, max_range_m: float) -> np.ndarray:
    """(H, W) uint8 for the videos: 0 = at the camera, 255 = at or beyond ``max_range_m``."""
    return np.clip(np.rint(depth_m / max_range_m * 255.0), 0, 255).astype(np.uint8)
