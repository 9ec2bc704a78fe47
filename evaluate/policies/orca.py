"""RVO/ORCA baseline (the shared :mod:`crowd.orca`), with full knowledge of the other pedestrians.

The agent is ORCA's only reactive agent; the replayed pedestrians are non-reactive neighbours
(positions and velocities from the replay), so the agent takes the whole avoidance on itself. It
heads for the next waypoint of a global grid path (``planner``) at the preferred speed; the
static obstacles (map polygons and authored footprints) are ORCA obstacles.

Settings (``policies.orca``, ``conf/policies/orca.yaml``): ``params`` are
:class:`crowd.orca.OrcaParams` (its defaults; the YAML wires the radius and speed cap), plus the
radius margin and the noise seed below.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from omegaconf import MISSING

from crowd.obstacles import ObstacleSegments
from crowd.orca import OrcaParams, OrcaSimulator
from evaluate.policies.base import PathTracker, Policy, PolicyContext
from evaluate.policies.registry import PolicyConfig, params_schema, register_policy_schema
from evaluate.types import EpisodeSpec, Observation

OrcaParamsNode = params_schema(OrcaParams, __name__)


@register_policy_schema("orca")
@dataclass
class OrcaPolicyConfig(PolicyConfig):
    """``policies.orca``.

    Attributes:
        params: ORCA's parameters (:class:`crowd.orca.OrcaParams` fields and defaults).
        radius_margin_m: added to ``params.radius_m`` for every agent, metres.
        seed: seed of ORCA's symmetry noise (plus the episode index).
    """

    params: OrcaParamsNode = field(default_factory=OrcaParamsNode)
    radius_margin_m: float = MISSING
    seed: int = MISSING


class OrcaPolicy(Policy):
    """ORCA among the replayed crowd.

    Args:
        label, context: see :class:`~evaluate.policies.base.Policy`.
        params: ORCA's parameters; every agent's ORCA radius is ``params.radius_m + radius_margin_m``.
        radius_margin_m: extra planning radius, metres.
        seed: noise seed; episode ``i`` uses ``seed + i``.
    """

    def __init__(self, label: str, context: PolicyContext, params: OrcaParams, radius_margin_m: float,
                 seed: int) -> None:
        super().__init__(label, context)
        self._seed = seed
        self._params = replace(params, radius_m=params.radius_m + radius_margin_m)
        self._segments = ObstacleSegments.from_polygons(context.obstacles)
        self._sim = OrcaSimulator(self._params, self._segments, seed=self._seed)
        self.path = PathTracker(context)

    def reset(self, episode: EpisodeSpec) -> None:
        super().reset(episode)
        # Same noise sequence for every run of an episode: results do not depend on scheduling.
        self._sim = OrcaSimulator(self._params, self._segments, seed=self._seed + episode.index)
        self.path.reset(episode.gt_positions_m[0], episode.goal_m)

    def act(self, obs: Observation) -> np.ndarray:
        pref = self.path.preferred_velocity(obs.position_m, self.episode.preferred_speed_mps, obs.dt_s)
        positions = np.vstack([obs.position_m[None], obs.others_xy_m])
        velocities = np.vstack([obs.velocity_mps[None], obs.others_velocity_mps])
        prefs = np.vstack([pref[None], obs.others_velocity_mps])
        reactive = np.zeros(len(positions), bool)
        reactive[0] = True
        out = self._sim.step_velocities(
            positions, velocities, prefs, self.context.max_speed_mps, obs.dt_s, reactive
        )
        return out[0]
