"""Social Force Model baseline (the shared :mod:`crowd.social_force`), seeing only its visual range.

The agent is the model's only reactive agent; replayed pedestrians push it (they do not react).
It relaxes towards the preferred velocity to the next waypoint of the global grid path and feels
only the pedestrians and obstacle points within its field of view and range
(``params.fov_deg``, ``params.view_range_m``: the YAML sets the camera's, ``camera.hfov_deg`` and
``camera.max_range_m``, the paper's 135 deg and 7 m). Settings (``policies.sfm``,
``conf/policies/sfm.yaml``): ``params`` are :class:`crowd.social_force.SocialForceParams` (values
and sources in its docstring).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from crowd.social_force import SocialForceModel, SocialForceParams
from evaluate.policies.base import PathTracker, Policy, PolicyContext
from evaluate.policies.registry import PolicyConfig, params_schema, register_policy_schema
from evaluate.types import EpisodeSpec, Observation

SocialForceParamsNode = params_schema(SocialForceParams, __name__)


@register_policy_schema("sfm")
@dataclass
class SfmPolicyConfig(PolicyConfig):
    """``policies.sfm``: ``params`` are :class:`crowd.social_force.SocialForceParams` (fields and defaults)."""

    params: SocialForceParamsNode = field(default_factory=SocialForceParamsNode)


class SocialForcePolicy(Policy):
    """SFM among the replayed crowd.

    Args:
        label, context: see :class:`~evaluate.policies.base.Policy`.
        params: the model's parameters.
    """

    def __init__(self, label: str, context: PolicyContext, params: SocialForceParams) -> None:
        super().__init__(label, context)
        self._model = SocialForceModel(params, context.obstacles)
        self.path = PathTracker(context)

    def reset(self, episode: EpisodeSpec) -> None:
        super().reset(episode)
        self.path.reset(episode.gt_positions_m[0], episode.goal_m)

    def act(self, obs: Observation) -> np.ndarray:
        pref = self.path.preferred_velocity(obs.position_m, self.episode.preferred_speed_mps, obs.dt_s)
        positions = np.vstack([obs.position_m[None], obs.others_xy_m])
        velocities = np.vstack([obs.velocity_mps[None], obs.others_velocity_mps])
        prefs = np.vstack([pref[None], obs.others_velocity_mps])
        headings = np.zeros(len(positions))
        headings[0] = obs.heading_rad
        reactive = np.zeros(len(positions), bool)
        reactive[0] = True
        out = self._model.step_velocities(
            positions, velocities, headings, prefs, self.context.max_speed_mps, obs.dt_s, reactive
        )
        return out[0]
