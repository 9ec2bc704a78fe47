"""The one policy interface (``act(observation) -> velocity``) and what a policy may know.

Every policy is built once per scene and worker from a :class:`PolicyContext` (the scene's static
obstacles, planner and camera) and its own typed settings (see :mod:`.registry`), is reset at the
start of each episode with the :class:`EpisodeSpec`, and is asked for a velocity at every control
step with an :class:`Observation`. Policies that need the depth view say so (``needs_depth``); the
loop renders it only for them.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from omegaconf import MISSING

from crowd.orca import preferred_velocities
from crowd.planner import GridPlanner, PathFollower, PlanningError
from evaluate.types import EpisodeSpec, Observation
from factory.render.camera import CameraSpec

log = logging.getLogger(__name__)


@dataclass
class PlannerConfig:
    """``planner``: the scene's global grid path that ORCA and SFM follow (values: ``conf/evaluate.yaml``).

    Attributes:
        enabled: false = head straight for the goal.
        clearance_margin_m: what the path keeps from obstacles beyond the body radius, metres (as the
            factory's ``synthetic.planner_clearance_margin_m``).
        resolution_m: grid cell, metres.
        waypoint_reach_m: head for the next waypoint within this distance of the current one, metres.
    """

    enabled: bool = MISSING
    clearance_margin_m: float = MISSING
    resolution_m: float = MISSING
    waypoint_reach_m: float = MISSING


@dataclass
class PolicyContext:
    """A scene as the policies see it (built once per scene in each worker).

    Attributes:
        scene: scene name.
        obstacles: polygons that block walking, each (K, 2) world metres (map + authored boxes).
        bounds_m: (xmin, xmax, ymin, ymax) of the scene, metres.
        body_radius_m: radius of every body, metres.
        max_speed_mps: the speed cap, m/s.
        planner_cfg: the global path's settings (one grid per scene, shared by the policies).
        camera: the depth camera (what depth policies see).
    """

    scene: str
    obstacles: tuple[np.ndarray, ...]
    bounds_m: tuple[float, float, float, float]
    body_radius_m: float
    max_speed_mps: float
    planner_cfg: PlannerConfig
    camera: CameraSpec

    @cached_property
    def planner(self) -> GridPlanner | None:
        """The scene's grid planner (built on first use), or None when planning is disabled."""
        cfg = self.planner_cfg
        if not cfg.enabled:
            return None
        clearance_m = self.body_radius_m + cfg.clearance_margin_m
        return GridPlanner(self.obstacles, self.bounds_m, clearance_m=clearance_m, resolution_m=cfg.resolution_m)

    def plan(self, start_m: np.ndarray, goal_m: np.ndarray) -> np.ndarray:
        """(K, 2) waypoints from start to goal; the straight segment when there is no plan."""
        planner = self.planner
        if planner is not None:
            try:
                return planner.plan(start_m, goal_m)
            except PlanningError as exc:
                log.debug("scene %s: no global path (%s); heading straight for the goal", self.scene, exc)
        return np.stack([np.asarray(start_m, float), np.asarray(goal_m, float)])


class Policy(ABC):
    """``act(observation) -> velocity``, reset per episode.

    Attributes:
        label: name in the report (e.g. ``orca``, ``deepsocnav[full]``).
        needs_depth: the loop renders ``Observation.depth_m`` for it.
        capped: its velocity is capped at the max speed (only the ground-truth replay is not).
    """

    needs_depth: bool = False
    capped: bool = True

    def __init__(self, label: str, context: PolicyContext) -> None:
        self.label = label
        self.context = context
        self.episode: EpisodeSpec | None = None

    def reset(self, episode: EpisodeSpec) -> None:
        """Start a new episode."""
        self.episode = episode

    @abstractmethod
    def act(self, obs: Observation) -> np.ndarray:
        """(2,) velocity for the next step, m/s."""


class PathTracker:
    """Heads for the next waypoint of a global path (ORCA and SFM share it).

    Args:
        context: the scene (its planner; an intermediate waypoint counts as reached within
            ``planner_cfg.waypoint_reach_m``).
    """

    def __init__(self, context: PolicyContext) -> None:
        self.context = context
        self.reach_m = context.planner_cfg.waypoint_reach_m
        self._follower: PathFollower | None = None
        self._index = 1

    def reset(self, start_m: np.ndarray, goal_m: np.ndarray) -> None:
        self._follower = PathFollower(self.context.plan(start_m, goal_m), self.reach_m)
        self._index = 1

    @property
    def waypoints_m(self) -> np.ndarray:
        if self._follower is None:
            raise RuntimeError("PathTracker used before reset")
        return self._follower.waypoints_m

    def preferred_velocity(self, position_m: np.ndarray, speed_mps: float, dt_s: float) -> np.ndarray:
        """(2,) velocity towards the current waypoint; slows to land on the final goal."""
        if self._follower is None:
            raise RuntimeError("PathTracker used before reset")
        self._index = self._follower.next_index(position_m, self._index)
        target = self._follower.waypoints_m[self._index]
        final = self._index == len(self._follower.waypoints_m) - 1
        pref = preferred_velocities(position_m[None], target[None], speed_mps, dt_s if final else None)
        return pref[0]
