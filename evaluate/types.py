"""The evaluator's records: what crosses its modules (episodes, replay, metrics, policies, workers, report).

Everything here is a record (the end rules of an episode are methods of its rules); this module
imports no other evaluator module, so every one of them may import it and none needs another to
name a type: ``episodes`` (the loop), ``metrics`` (the measures), ``policies`` (``act``) and the report
modules import this one, never each other for a type.

=================  ==================================================================
record             made by -> read by
=================  ==================================================================
EpisodeSpec        episodes.build_episodes -> loop, measures, policies, report
EpisodeRules       episodes.episode_rules (config) -> loop, measures
CrowdFrame         replay.CrowdReplay.at -> loop, measures, observations
StepState          the loop, every step -> measures
Observation        the loop, every step -> ``Policy.act``
EpisodeRecord      the loop, per (policy, episode) -> workers, report, plots, videos
PolicyEntry        evaluation.policy_entries (config) -> workers, report, plots
=================  ==================================================================
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from factory.render.world import HumanPose

_STEP_ROUNDING: Final = 1e-9  # time limit * rate within this of an integer counts as that integer


@dataclass(frozen=True)
class EpisodeSpec:
    """One evaluated pedestrian.

    Attributes:
        index: position in the run's episode list.
        scene: scene name.
        key: the pedestrian's sample key (its body key in the replay).
        ped_id, group_id: dataset id and group (``NO_GROUP`` = -1 when alone).
        first_frame: replay-grid frame of the first position.
        rate_hz: control and replay rate, Hz.
        gt_positions_m: (N, 2) ground-truth positions on the grid, metres.
        gt_velocities_mps: (N, 2) ground-truth velocities, m/s.
        gt_headings_rad: (N,) ground-truth body yaw.
        goal_m: (2,) the last observed position, metres.
        time_limit_s: episode time limit, seconds.
        preferred_speed_mps: cruising speed of the model baselines, m/s.
    """

    index: int
    scene: str
    key: str
    ped_id: int
    group_id: int
    first_frame: int
    rate_hz: float
    gt_positions_m: np.ndarray
    gt_velocities_mps: np.ndarray
    gt_headings_rad: np.ndarray
    goal_m: np.ndarray
    time_limit_s: float
    preferred_speed_mps: float

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def gt_duration_s(self) -> float:
        return (len(self.gt_positions_m) - 1) / self.rate_hz

    @property
    def max_steps(self) -> int:
        """Steps until the time limit (the episode times out at this step)."""
        return int(math.floor(self.time_limit_s * self.rate_hz + _STEP_ROUNDING))


@dataclass(frozen=True)
class EpisodeRules:
    """How an episode ends and how the agent moves (``episodes`` and ``humans`` config, no defaults here).

    Attributes:
        success_radius_m: the goal circle, metres.
        end_on_success: an episode ends on entering the goal circle.
        arrival_radius_m: otherwise it ends this close to the goal (or on passing it inside the circle).
        max_speed_mps: every capped policy's speed limit, m/s.
        standing_speed_mps: below this the agent stands (heading held, gait frozen), m/s.
        stride_length_m: distance of one full gait cycle, metres.
    """

    success_radius_m: float
    end_on_success: bool
    arrival_radius_m: float
    max_speed_mps: float
    standing_speed_mps: float
    stride_length_m: float

    def end_reason(
        self, spec: EpisodeSpec, step: int, position_m: np.ndarray, previous_m: np.ndarray | None = None
    ) -> str | None:
        """Why the episode ends at ``step``, or None (see :mod:`evaluate.episodes`).

        Args:
            spec: the episode.
            step: the current step; position_m: (2,) the agent's position now, metres.
            previous_m: (2,) its position at the previous step (None at step 0).

        Returns:
            ``success`` (entered the goal circle, with ``end_on_success``), ``arrived``, ``passed``,
            ``timeout`` or None.
        """
        distance = float(np.hypot(*(position_m - spec.goal_m)))
        if distance <= self.success_radius_m:
            if self.end_on_success:
                return "success"
            if distance <= self.arrival_radius_m:
                return "arrived"
            if previous_m is not None and distance > float(np.hypot(*(previous_m - spec.goal_m))):
                return "passed"
        if step >= spec.max_steps:
            return "timeout"
        return None

    def gt_end_step(self, spec: EpisodeSpec) -> int:
        """The step at which the ground truth itself would end the episode under these rules.

        Its last sample when no rule fires earlier (past it the replay stands still).
        """
        gt = spec.gt_positions_m
        for step in range(len(gt)):
            if self.end_reason(spec, step, gt[step], gt[step - 1] if step else None) is not None:
                return step
        return len(gt) - 1


@dataclass(frozen=True)
class CrowdFrame:
    """The replayed pedestrians present at one frame (the evaluated one excluded).

    Attributes:
        keys: (M,) body keys.
        positions_m: (M, 2) metres; velocities_mps: (M, 2) m/s; headings_rad: (M,).
        group_ids: (M,) int, -1 = alone.
        gait_phase_rad: (M,); walking: (M,) bool.
    """

    keys: tuple[str, ...]
    positions_m: np.ndarray
    velocities_mps: np.ndarray
    headings_rad: np.ndarray
    group_ids: np.ndarray
    gait_phase_rad: np.ndarray
    walking: np.ndarray

    def poses(self) -> dict[str, HumanPose]:
        """Body poses for :meth:`World.set_humans`."""
        return {
            key: HumanPose(float(x), float(y), float(h), float(g), bool(w))
            for key, (x, y), h, g, w in zip(
                self.keys, self.positions_m, self.headings_rad, self.gait_phase_rad, self.walking
            )
        }


@dataclass(frozen=True)
class StepState:
    """What the measures see at one step.

    Attributes:
        step: control step k (0 = start).
        t_s: time since the episode start, seconds.
        position_m: (2,) agent position, metres.
        crowd: the replayed pedestrians present.
        heading_rad: the agent's facing direction (its camera's), counter-clockwise from +x.
    """

    step: int
    t_s: float
    position_m: np.ndarray
    crowd: CrowdFrame
    heading_rad: float

    def pedestrians_within(self, distance_m: float) -> tuple[str, ...]:
        """Keys of the pedestrians present whose centre is strictly nearer than ``distance_m`` to the agent's."""
        crowd = self.crowd
        gaps = np.hypot(*(crowd.positions_m - self.position_m).T) if len(crowd.keys) else np.zeros(0)
        return tuple(k for k, gap in zip(crowd.keys, gaps) if gap < distance_m)


@dataclass(frozen=True)
class Observation:
    """What the agent knows at one control step.

    Attributes:
        step: control step k; t_s: time since the start, seconds; dt_s: step length, seconds.
        position_m: (2,) agent position, metres; velocity_mps: (2,) its current velocity, m/s.
        heading_rad: facing direction (the camera's), counter-clockwise from +x.
        goal_m: (2,) goal position, metres.
        others_xy_m: (M, 2) positions of the pedestrians present, metres (full knowledge).
        others_velocity_mps: (M, 2) their velocities, m/s.
        others_group: (M,) their group ids (-1 = alone); group_id: the agent's own group.
        depth_m: (H, W) float32 planar depth from the agent's eyes, metres (depth policies only).
    """

    step: int
    t_s: float
    dt_s: float
    position_m: np.ndarray
    velocity_mps: np.ndarray
    heading_rad: float
    goal_m: np.ndarray
    others_xy_m: np.ndarray
    others_velocity_mps: np.ndarray
    others_group: np.ndarray
    group_id: int
    depth_m: np.ndarray | None = None


@dataclass
class EpisodeRecord:
    """One policy's run of one episode.

    Attributes:
        policy: policy label.
        episode: the episode's index.
        positions_m: (K + 1, 2) agent positions at steps 0..K, metres.
        headings_rad: (K + 1,) agent headings.
        end: why it ended: ``success``, ``arrived``, ``passed`` or ``timeout`` (:meth:`EpisodeRules.end_reason`).
        metrics: measure results (see :mod:`evaluate.metrics`).
        video_steps: (F,) steps of the recorded depth frames.
        video_depth: (F, H, W) uint8 depth frames, 255 = ``max_range_m`` (empty if not recorded).
        cpu_s, wall_s: process CPU and wall time of the episode, seconds.
        depth_mm: (K + 1, H, W) uint16 depth millimetres of every step (``keep_depth``; else empty), as
            the factory writes them (:func:`factory.render.camera.depth_to_mm`).
        label_velocities_mps: (K + 1, 2) what a label policy would have done at each step, m/s (empty without one).
    """

    policy: str
    episode: int
    positions_m: np.ndarray
    headings_rad: np.ndarray
    end: str
    metrics: dict[str, float]
    video_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    video_depth: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0), np.uint8))
    cpu_s: float = 0.0
    wall_s: float = 0.0
    depth_mm: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0), np.uint16))
    label_velocities_mps: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


@dataclass(frozen=True)
class PolicyEntry:
    """One row of the report: a configured policy (``policies.<name>``), and for checkpoint policies one
    of the ``checkpoint`` paths.

    Attributes:
        label: the row's name (``orca``; ``deepsocnav[noAux]`` with several checkpoints).
        name: the policy's key under ``policies`` (its config file ``conf/policies/<name>.yaml``).
        order: rows are sorted by it (the policy config's ``order``).
        paper: the paper's row it compares with (``evaluate.paper`` keys), or None.
        checkpoint: the checkpoint file of this row (checkpoint policies), else None.
        make: builds the policy: ``make(label=..., context=...[, checkpoint=...])`` — the policy
            config instantiated with ``_partial_: true`` (typed arguments filled in, picklable).
    """

    label: str
    name: str
    order: int
    paper: str | None
    checkpoint: str | None = None
    make: Callable[..., Any] | None = None  # returns an evaluate.policies.base.Policy
